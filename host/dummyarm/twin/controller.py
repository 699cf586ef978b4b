"""The robot's Cartesian impedance controller of eqs. 4-12, at 1 kHz, from MuJoCo's own functions.

The controller reads the robot's dynamics from the scene's MjData between `mj_step1` and
`mj_step2` of its refresh cycles, as a controller reads its model at the start of a cycle: M's
factor (mj_solveM), the grasp-frame J and J-dot (mj_jacSite, mj_jacDot), gravity (the robot's
bodies carry MuJoCo's `gravcomp`, applied through the motors within their torque limits), and
the Coriolis term from recursive Newton-Euler (mj_rne). The LBR is its own kinematic tree, so
these robot rows equal those of a robot-only model: the controller knows the robot and its
gripper, never the dummy (`tests/twin/test_physics.py` checks M, J and g against
`lbr.robot_only_mjcf()`). From them: the operational-space inertia of eq. 7, the Cartesian Coriolis
term of eq. 8 applied to the desired velocity, the pose-dependent damping of the
double-diagonalisation design (Albu-Schaeffer et al. 2003, ref. [47]), and the torque of eq. 12:

    tau = g + J^T (Lambda xdd_d + mu xd_d - D xd_e - sat(K x_e)) + tau_null

sat() is the controller's force/torque limit per axis (KUKA's setMaxControlForce), tau_null a
posture spring projected into the dynamically consistent null space so the redundant 7th DoF stays
put. The spring and the damper act along the impedance frame's axes: the robot application's
tool frame at the grasp (x along the forearm, y normal to S, as KUKA's stiffness is given in the
tool frame), which the hold sets (`set_stiffness_frame`); the world's axes until then, which are
S's for the twin's own motions. The rest of the wrench is in the world frame. The
feedback terms - the spring, the damper and the posture spring - are the robot's MuJoCo
actuators, evaluated by the physics every 1 ms step (`CartesianImpedance`).

The controller's inputs are `setpoint.py`'s, the actuators' layout, gains and damping design
`feedback.py`'s. What remains here (about 360 lines) is one class on purpose: the 1 kHz cycle,
the 100 Hz and 20 Hz refreshes and the set point's chord share some forty preallocated views
into MjData, and splitting them across modules would hand those views around every cycle.
"""

from __future__ import annotations

import mujoco
import numpy as np
from scipy.linalg import lapack

from dummyarm.twin import feedback, lbr
from dummyarm.twin.setpoint import ImpedanceConfig, Setpoint

N_JOINTS = len(lbr.JOINTS)
MODEL_REFRESH_CYCLES = 10  # J, M^-1, Lambda and the gains at 100 Hz; the feedback at 1 kHz
SEGMENT_CYCLES = 50  # a known motion's set point is given every 50 cycles; MuJoCo interpolates
SLOW_REFRESH_CYCLES = 50  # D and the small Coriolis feed-forward mu xd_d at 20 Hz


class CartesianImpedance:
    """Eq. 12 for the LBR iiwa 7 at its grasp frame, on the MjData it is bound to.

    The robot's joints are the model's first N_JOINTS dofs. Call `step(setpoint)` once per 1 ms
    cycle instead of `mj_step`: it moves the set point and steps the physics.

    The 1 kHz feedback is the model's own actuators (`lbr.actuators()`), computed by MuJoCo inside
    its step, so a cycle is one mj_step. A set point is written into the model when it changes; a
    known motion gives the set point SEGMENT_CYCLES on as well (`step(sp, ahead)`, then
    `step(None)` for the cycles between), and the springs' and dampers' activations, integrators
    of their controls, carry x_d and xd_d along the chord between the two, so that the physics
    steps without Python in between:

    - the spring sat(K (x_d - x)): six actuators between the gripper's `grasp_error` site and the
      `setpoint` site at x_d, turned to the impedance frame F (`set_stiffness_frame`; the world's
      axes until set), along its axes, each k (a - length) within the per-axis limit (KUKA's
      setMaxControlForce), a the set point's own advance since it was written. `grasp_error` is
      the grasp turned by conj(F R_d): its orientation measured against the set point site is
      F R R_d^T F^T, the rotation error in F; the moment arms are this step's J;
    - the damper J^T D (xd_d - J qd): with D = Q S Q^T (the double diagonalisation, `damping`), six
      actuators along Q's columns q_i, each s_i (a - velocity) with the activation a = q_i.xd_d;
    - the posture spring p = k_n (q_0 - q) - d_n qd: a position actuator per joint.

    The rest of eq. 12 follows the pose, which moves slowly (2.5 % of the joints' speed), and is the
    motors' torque refreshed every MODEL_REFRESH_CYCLES (100 Hz) at that state, as are J, M^-1 and
    Lambda: J^T (Lambda xdd_d + mu xd_d - h p) with h = J#^T = Lambda J M^-1, the null-space
    projection P^T p = p - J^T h p of the posture spring. D, Q and mu xd_d follow every
    SLOW_REFRESH_CYCLES (20 Hz). Each joint's total actuator torque with gravity is limited to its
    rated torque by the joint's actuatorfrcrange. MuJoCo's implicitfast integrator takes the
    dampers' velocity terms implicitly.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        config: ImpedanceConfig | None = None,
        posture_rad: np.ndarray | None = None,
    ) -> None:
        self.config = cfg = config or ImpedanceConfig()
        self.model, self.data = model, data
        feedback.check_robot_first(model)
        self.site = model.site("grasp").id
        self._body = int(model.site_bodyid[self.site])
        if not np.array_equal(model.site_quat[self.site], (1.0, 0.0, 0.0, 0.0)):
            raise ValueError("the grasp site must have its body's orientation")
        self.k_diag = np.asarray(cfg.stiffness, float)
        self._ws_min = tuple(float(v) for v in cfg.workspace_min_m)
        self._ws_max = tuple(float(v) for v in cfg.workspace_max_m)
        self._ws_frame: tuple[np.ndarray, np.ndarray] | None = None  # None: a world-aligned box
        self._frame = np.eye(3)  # rows: the impedance frame's axes in the world (set_stiffness_frame)
        self._world_frame = True  # the frame is the world's: a set point's own conj_quat serves
        n = N_JOINTS
        posture, springs, dampers = (
            feedback.actuator_ids(model, f"{kind}_{{}}", names) for kind, names in feedback.FEEDBACK
        )
        feedback.configure(model, cfg, posture, springs, dampers)
        self._damper_gear = model.actuator_gear[dampers[0] : dampers[-1] + 1]
        self._damper_gain = model.actuator_gainprm[dampers[0] : dampers[-1] + 1, 0]
        self._damper_bias = model.actuator_biasprm[dampers[0] : dampers[-1] + 1, 2]
        act = model.actuator_actadr[springs[0]]
        if list(model.actuator_actadr[springs + dampers]) != list(range(act, act + 12)):
            raise ValueError("the springs' and dampers' activations must be consecutive")
        self._advance = data.act[act : act + 6]  # the set point's advance since it was written
        self._feed = data.act[act + 6 : act + 12]  # q_i . xd_d
        self._advance_rate = data.ctrl[springs[0] : springs[-1] + 1]
        self._feed_rate = data.ctrl[dampers[0] : dampers[-1] + 1]
        self._posture_ctrl = data.ctrl[posture[0] : posture[-1] + 1]
        self._motors = data.ctrl[:n]
        ref, err = model.site("setpoint").id, model.site("grasp_error").id
        # the compiler marks sites at their body's frame to skip their pose: these two move
        model.site_sameframe[[ref, err]] = 0
        self._ref_pos, self._err_quat = model.site_pos[ref], model.site_quat[err]
        self._ref_quat = model.site_quat[ref]
        self._damping = np.zeros((6, 6))
        self._q_t = np.zeros((6, 6))  # rows q_i, D = Q S Q^T
        self._jac = np.zeros((6, model.nv))
        self._jacp, self._jacr = self._jac[:3], self._jac[3:]
        self._j = self._jac[:, :n]
        self._jminv = np.zeros((6, model.nv))  # rows of J M^-1 (M is symmetric)
        self._jminv_r = self._jminv[:, :n]
        self._jacdot = np.zeros((6, model.nv))
        self._lam_inv = np.zeros((6, 6))
        self._rne_plus = np.zeros(model.nv)
        self._rne_minus = np.zeros(model.nv)
        self._qvel = np.zeros(n)
        self._mu = np.zeros(6)
        self._h: np.ndarray | None = np.zeros((6, n))  # J#^T, on demand
        self._chol = np.eye(6)
        self._z = np.ones(2 * n + 1)
        self._z_head = self._z[:-1]
        self._posture_gain = np.zeros((2 * n + 1, n))  # -p = (q, qd, 1) G
        self._posture_gain[:n] = cfg.null_stiffness_nm_rad * np.eye(n)
        self._posture_gain[n : 2 * n] = cfg.null_damping_nms_rad * np.eye(n)
        self._minus_p = np.zeros(n)
        self._w = np.zeros(6)
        self._q = data.qpos[:n]
        self._qd = data.qvel[:n]
        self._setpoint: Setpoint | None = None
        self._segment_t0_s = 0.0  # when the set point was written
        self._velocity = np.zeros(6)  # xd_d then, and its rate along the segment
        self._accel = np.zeros(6)
        self._rates = False  # the activations' controls are not zero
        self._cycle = 0
        self.posture_rad = np.zeros(n) if posture_rad is None else posture_rad
        self._fk: tuple[mujoco.MjModel, mujoco.MjData] | None = None

    @property
    def posture_rad(self) -> np.ndarray:
        """The posture q_0 the null-space spring keeps; setting it refreshes the model terms next cycle."""
        return self._posture

    @posture_rad.setter
    def posture_rad(self, q_rad: np.ndarray) -> None:
        self._posture = np.array(q_rad, float)
        self._posture_ctrl[:] = self._posture
        self._posture_gain[-1] = -self.config.null_stiffness_nm_rad * self._posture
        self._cycle = 0
        self._setpoint = None  # after a reset of the data: written anew

    def set_stiffness_frame(self, rows: np.ndarray) -> None:
        """The impedance frame: `rows` its unit axes in the world (a rotation), along which the
        spring's stiffness and force limits and the damping design act from the next cycle."""
        rows = np.asarray(rows, float)
        if not np.allclose(rows @ rows.T, np.eye(3), atol=1e-9) or np.linalg.det(rows) < 0.0:
            raise ValueError("the impedance frame's rows must be a rotation")
        self._frame = rows.copy()
        self._world_frame = bool(np.array_equal(rows, np.eye(3)))
        mujoco.mju_mat2Quat(self._ref_quat, np.ascontiguousarray(rows.T).ravel())  # the spring's refsite
        self._cycle = 0
        self._setpoint = None  # its rotation error is measured in the new frame: written anew

    def _in_frame(self, v: np.ndarray) -> np.ndarray:
        """A world twist or wrench (6,) in the impedance frame."""
        return np.concatenate((self._frame @ v[:3], self._frame @ v[3:]))

    def _damping_design(self, lam_inv: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(Q, S of D = Q S Q^T in the impedance frame, D in the world) for the world's Lambda^-1."""
        t = np.kron(np.eye(2), self._frame)  # world -> impedance frame, for twists and wrenches
        chol, info = lapack.dpotrf(t @ lam_inv @ t.T, lower=1, clean=1)
        if info:
            raise ValueError("Lambda^-1 is not positive definite")
        q, s = feedback.damping_from(chol, self.k_diag, self.config.damping_ratio)
        return q, s, t.T @ ((q * s) @ q.T) @ t

    def damping(self, lam_inv: np.ndarray) -> np.ndarray:
        """Pose-dependent damping by double diagonalisation (ref. [47]): D = Q 2 zeta sqrt(K0) Q^T,
        in the world frame, K0 the stiffness along the impedance frame's axes.

        Solve K phi = w Lambda phi with Phi^T Lambda Phi = I; then Q = Phi^-T = Lambda Phi. With
        Lambda^-1 = L L^T and Phi = L Psi this is the symmetric problem L^T K L Psi = Psi diag(w),
        and Q = L^-T Psi.
        """
        return self._damping_design(lam_inv)[2]

    def step(self, sp: Setpoint | None, ahead: Setpoint | None = None) -> None:
        """One 1 ms cycle towards the set point `sp`: the physics step with the controller in it.

        `ahead`, if given, is the set point SEGMENT_CYCLES cycles on; the next SEGMENT_CYCLES - 1
        cycles may then pass `sp=None`: the set point moves along the chord.
        """
        m, d = self.model, self.data
        if sp is not None and sp is not self._setpoint:
            self._move_setpoint(sp, ahead)
        if self._cycle % MODEL_REFRESH_CYCLES:
            self._cycle += 1
            mujoco.mj_step(m, d)
            return
        mujoco.mj_step1(m, d)
        self._refresh_at_state()
        mujoco.mj_step2(m, d)

    def torque(self, sp: Setpoint) -> np.ndarray:
        """The robot's actuator torques of eq. 12 (Nm) at the data's current state, less g(q).

        For checks: it refreshes the model terms, as a refresh cycle does, without stepping
        (call after `mj_step1` or `mj_forward`).
        """
        m, d = self.model, self.data
        self._move_setpoint(sp, None)
        mujoco.mj_fwdPosition(m, d)
        self._refresh_at_state()
        mujoco.mj_fwdVelocity(m, d)
        mujoco.mj_fwdActuation(m, d)
        return d.qfrc_actuator[:N_JOINTS] - d.qfrc_gravcomp[:N_JOINTS]

    def _move_setpoint(self, sp: Setpoint, ahead: Setpoint | None) -> None:
        """The set point site to x_d, the grasp_error site to conj(R_d), the activations to the
        set point's advance (0) and q_i.xd_d, their controls to the chord's rates towards `ahead`."""
        self._setpoint = sp
        conj = self._conj(sp)
        self._ref_pos[:] = sp.position_m
        self._err_quat[:] = conj
        self._advance[:] = 0.0
        self._segment_t0_s = self.data.time
        self._velocity = sp.velocity
        if ahead is not None:
            rate = self._advance_rate
            span_s = SEGMENT_CYCLES * self.model.opt.timestep
            rate[:3] = self._frame @ (ahead.position_m - sp.position_m) / span_s
            turn = np.empty(4)  # R_ahead R_d^T, in the impedance frame
            mujoco.mju_mulQuat(turn, self._conj(ahead) * feedback.CONJ, conj)
            mujoco.mju_quat2Vel(rate[3:], turn, span_s)
            self._accel = (ahead.velocity - sp.velocity) / span_s
            self._rates = True
        else:
            self._accel = sp.acceleration
            if self._rates:
                self._advance_rate[:] = 0.0
                self._rates = False
        self._feed_now()

    def _conj(self, sp: Setpoint) -> np.ndarray:
        """The grasp_error site's quaternion for `sp`: conj(F R_d), F the impedance frame's rows, so
        that its orientation against the set point site (F^T) is the rotation error in that frame."""
        if not self._world_frame:
            return feedback.conj_quat(self._frame @ sp.rotation)
        if sp.conj_quat is None:
            sp.conj_quat = feedback.conj_quat(sp.rotation)
        return sp.conj_quat

    def applied_setpoint(self) -> Setpoint | None:
        """The set point of the last step: the one given, or along its chord towards `ahead`."""
        sp = self._setpoint
        if sp is None or not self._rates:
            return sp
        span_s = self.data.time - self.model.opt.timestep - self._segment_t0_s
        rate = self._advance_rate
        turn_quat, turn = np.array([1.0, 0.0, 0.0, 0.0]), np.empty(9)
        mujoco.mju_quatIntegrate(turn_quat, rate[3:], span_s)
        mujoco.mju_quat2Mat(turn, turn_quat)
        f = self._frame
        return Setpoint(
            sp.position_m + f.T @ rate[:3] * span_s,
            f.T @ turn.reshape(3, 3) @ f @ sp.rotation,
            sp.velocity + self._accel * span_s,
            self._accel,
        )

    def _velocity_now(self) -> np.ndarray:
        """xd_d now: the set point's, or along the chord's constant acceleration."""
        if not self._rates:
            return self._velocity
        return self._velocity + self._accel * (self.data.time - self._segment_t0_s)

    def _feed_now(self) -> None:
        """The dampers' activations and controls: q_i.xd_d now and its rate along the segment."""
        np.dot(self._q_t, self._in_frame(self._velocity_now()), out=self._feed)
        if self._rates:
            np.dot(self._q_t, self._in_frame(self._accel), out=self._feed_rate)
        else:
            self._feed_rate[:] = 0.0

    def _refresh_at_state(self) -> None:
        """The refresh cycle, after `mj_step1`: when the dampers turned, their transmission anew."""
        self._cycle += 1
        slow = (self._cycle - 1) % SLOW_REFRESH_CYCLES == 0
        self._refresh(slow)
        if slow:
            mujoco.mj_transmission(self.model, self.data)
            mujoco.mj_fwdVelocity(self.model, self.data)

    def _refresh(self, slow: bool) -> None:
        """The model terms of eq. 12 at the current state: J, M^-1, Lambda (eq. 7), D, mu (eq. 8)."""
        m, d = self.model, self.data
        jac, jminv, lam_inv = self._jac, self._jminv, self._lam_inv
        mujoco.mj_jacSite(m, d, self._jacp, self._jacr, self.site)
        mujoco.mj_solveM(m, d, jminv, jac)
        mujoco.mju_mulMatMatT(lam_inv, jminv, jac)
        j, jminv_r = self._j, self._jminv_r
        chol, _ = lapack.dpotrf(lam_inv, lower=1, clean=1)  # Lambda^-1 = L L^T
        if slow:
            q, s, self._damping = self._damping_design(lam_inv)
            self._q_t = q.T.copy()
            self._damper_gear[:] = self._q_t
            self._damper_gain[:] = s
            self._damper_bias[:] = -s
            self._feed_now()
        self._chol, self._h = chol, None
        accel = self._accel
        if slow:
            self._mu = np.zeros(6)
            velocity = self._velocity_now()
            if np.count_nonzero(velocity):  # mu xd_d of eq. 8
                lam_v, _ = lapack.dpotrs(chol, velocity, lower=1)
                qd_d = lam_v @ jminv
                mujoco.mj_jacDot(m, d, self._jacdot[:3], self._jacdot[3:], d.site_xpos[self.site], self._body)
                c_term = jminv_r @ self._coriolis_times(qd_d[:N_JOINTS]) - self._jacdot @ qd_d
                self._mu, _ = lapack.dpotrs(chol, c_term, lower=1)
        # J^T (Lambda xdd_d + mu - h p) = J^T (Lambda (xdd_d - J M^-1 p) + mu), and -p = z G with
        # z = (q, qd, 1)
        np.concatenate((self._q, self._qd), out=self._z_head)
        np.dot(jminv_r, np.dot(self._z, self._posture_gain, out=self._minus_p), out=self._w)
        self._w += accel
        y, _ = lapack.dpotrs(chol, self._w, lower=1)
        y += self._mu
        np.dot(j.T, y, out=self._motors)

    def _coriolis_times(self, v: np.ndarray) -> np.ndarray:
        """C(q, qd) v for the Christoffel-symbol C, by polarisation: (c(qd + v) - c(qd - v)) / 4.

        mj_rne reads the data's velocities; they are put back (and mj_comVel re-run) before the
        physics step uses them.
        """
        m, d, qvel = self.model, self.data, self._qd
        saved = self._qvel
        saved[:] = qvel
        np.add(saved, v, out=qvel)
        mujoco.mj_comVel(m, d)
        mujoco.mj_rne(m, d, 0, self._rne_plus)
        np.subtract(saved, v, out=qvel)
        mujoco.mj_comVel(m, d)
        mujoco.mj_rne(m, d, 0, self._rne_minus)
        qvel[:] = saved
        mujoco.mj_comVel(m, d)
        return (self._rne_plus[:N_JOINTS] - self._rne_minus[:N_JOINTS]) * 0.25

    def grasp_pose(self, q_rad: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The grasp frame's position (m) and rotation at joints q_rad, from the robot's own model.

        What the controller makes of a joint-position command in Cartesian impedance: the spring's
        set point is the commanded joints' pose (an FRI joint overlay in CartesianImpedanceControlMode).
        """
        if self._fk is None:
            model = mujoco.MjModel.from_xml_string(lbr.robot_only_mjcf())
            self._fk = (model, mujoco.MjData(model))
        model, data = self._fk
        data.qpos[:] = q_rad
        mujoco.mj_kinematics(model, data)
        site = model.site("grasp").id
        return data.site_xpos[site].copy(), data.site_xmat[site].reshape(3, 3).copy()

    @property
    def jacobian(self) -> np.ndarray:
        """The grasp-frame Jacobian at the last model refresh (6x7, world frame)."""
        return self._j.copy()

    def grasp_force_n(self, tau_ext_nm: np.ndarray) -> np.ndarray:
        """The wrench at the grasp that external joint torques amount to: J#^T tau_ext (eq. 6).

        As a KUKA controller estimates the force at its TCP from its joint torque sensors; the
        dynamically consistent inverse of the last model refresh. Returns (fx, fy, fz, tx, ty, tz).
        """
        if self._h is None:
            self._h, _ = lapack.dpotrs(self._chol, self._jminv_r, lower=1)
        return self._h @ tau_ext_nm

    def set_workspace(
        self, lo_m: np.ndarray, hi_m: np.ndarray, frame: tuple[np.ndarray, np.ndarray] | None = None
    ) -> None:
        """Replace the configured workspace box (m): the robot application's own. `frame` is
        (origin (3,), rows of its unit axes (3, 3)) in the world when the box is not world-aligned
        (an abducted arm's sagittal plane is turned); None: lo and hi are world coordinates."""
        self._ws_min = tuple(float(v) for v in lo_m)
        self._ws_max = tuple(float(v) for v in hi_m)
        self._ws_frame = None if frame is None else (np.asarray(frame[0], float), np.asarray(frame[1], float))

    def clamp_to_workspace(self, position_m: np.ndarray) -> np.ndarray:
        """The Cartesian workspace limit: the commanded position stays inside the configured box.

        Returns `position_m` itself when it is inside (the common case, checked without numpy).
        """
        frame = self._ws_frame
        local = position_m if frame is None else frame[1] @ (position_m - frame[0])
        x, y, z = local.tolist()
        lo, hi = self._ws_min, self._ws_max
        if lo[0] <= x <= hi[0] and lo[1] <= y <= hi[1] and lo[2] <= z <= hi[2]:
            return position_m
        clipped = np.clip(local, lo, hi)
        return clipped if frame is None else frame[0] + frame[1].T @ clipped
