"""The robot's Cartesian impedance controller of eqs. 4-12, at 1 kHz, from MuJoCo's own functions.

The controller reads the robot's dynamics from the scene's MjData between `mj_step1` and
`mj_step2`, as a controller reads its model at the start of a cycle: M's factor (mj_solveM), the
grasp-frame J and J-dot (mj_jacSite, mj_jacDot), gravity (the robot's bodies carry MuJoCo's
`gravcomp`, applied through the motors within their torque limits), and the Coriolis term from
recursive Newton-Euler (mj_rne). The LBR is its own kinematic tree, so these robot rows equal
those of a robot-only model: the controller knows the robot and its gripper, never the dummy
(`tests/twin/test_physics.py` checks M, J and g against `robot_only_mjcf()`). Per cycle: the
operational-space inertia of eq. 7, the Cartesian Coriolis term of eq. 8 applied to the desired
velocity, the pose-dependent damping of the double-diagonalisation design (Albu-Schaeffer et al.
2003, ref. [47]), and the torque of eq. 12:

    tau = g + J^T (Lambda xdd_d + mu xd_d - D xd_e - sat(K x_e)) + tau_null

sat() is the controller's force/torque limit per axis (KUKA's setMaxControlForce), tau_null a
posture spring projected into the dynamically consistent null space so the redundant 7th DoF stays
put. The wrench is expressed in the world frame, whose XZ plane is the sagittal plane S.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np
from scipy.linalg import lapack

from dummyarm.robot import lbr_application as app
from dummyarm.twin import lbr

N_JOINTS = len(lbr.JOINTS)
MODEL_REFRESH_CYCLES = 10  # J, M^-1, Lambda and the gains at 100 Hz; the feedback at 1 kHz
SLOW_REFRESH_CYCLES = 50  # D and the small Coriolis feed-forward mu xd_d at 20 Hz


@dataclass(frozen=True)
class ImpedanceConfig:
    """Stiffness, damping and safety limits of the impedance controller (world frame, SI).

    Defaults are the robot application's (`dummyarm.robot.lbr_application`, docs/twin.md explains
    the choice): compliant in the sagittal plane (x, z and rotation about y), stiff out of it.
    """

    stiffness: tuple[float, ...] = app.STIFFNESS_N_M + app.STIFFNESS_NM_RAD  # x y z, rx ry rz
    damping_ratio: float = app.DAMPING_RATIO
    max_force_n: tuple[float, float, float] = app.MAX_FORCE_N  # spring force limit per axis
    max_torque_nm: tuple[float, float, float] = app.MAX_TORQUE_NM
    null_stiffness_nm_rad: float = app.NULL_SPACE_STIFFNESS_NM_RAD
    null_damping_nms_rad: float = 2.0
    workspace_min_m: tuple[float, float, float] = (-0.6, -0.9, 0.02)  # bounds for the commanded pose
    workspace_max_m: tuple[float, float, float] = (0.9, 0.3, 1.0)


def robot_only_mjcf() -> str:
    """The LBR iiwa 7 with its gripper and motors, nothing else: what the controller may know."""
    return f"""<mujoco model="lbr_iiwa7_controller">
  <compiler angle="degree" autolimits="true"/>
  <option timestep="0.001"/>
  <default>{lbr.DEFAULT_CLASS}</default>
  <worldbody>{lbr.mjcf_body((0.0, 0.0, 0.0))}</worldbody>
  <actuator>{lbr.actuators()}</actuator>
</mujoco>"""


@dataclass
class Setpoint:
    """The virtual equilibrium pose x_d and its first two derivatives (world frame).

    `conj_quat` is conj(quat(rotation)), filled by whoever knows it cheaply (the path, in the same
    product as the pose) or else by the controller on first use: the pose error's rotation is then
    one quaternion product per cycle. A set point is a value: make a new one rather than change
    the arrays of one the controller has seen.
    """

    position_m: np.ndarray
    rotation: np.ndarray  # 3x3
    velocity: np.ndarray = field(default_factory=lambda: np.zeros(6))  # v (m/s), omega (rad/s)
    acceleration: np.ndarray = field(default_factory=lambda: np.zeros(6))
    conj_quat: np.ndarray | None = None  # (w, x, y, z) of rotation^T


class CartesianImpedance:
    """Eq. 12 for the LBR iiwa 7 at its grasp frame, on the MjData it is bound to.

    The robot's joints are the model's first N_JOINTS dofs. Call `torque(setpoint)` once per
    cycle after `mj_step1` (or `mj_forward`) and write the result to the robot's motors.

    Eq. 12 is affine in (q, qd) apart from the spring: with p = k_n (q_0 - q) - d_n qd the posture
    torque, P^T = I - J^T Lambda J M^-1 the null-space projector and mu xd_d the Coriolis term of
    eq. 8 (qd_d = J# xd_d, eq. 6),

        tau - g = P^T p + J^T (Lambda xdd_d + mu xd_d + D xd_d) - J^T D J qd - J^T sat(K x_e)
                = b - A q - B qd - J^T sat(K x_e) + J^T D xd_d.

    The model terms follow the pose, which moves slowly (2.5 % of the joints' speed): J, M^-1,
    Lambda and so b, A, B are refreshed every MODEL_REFRESH_CYCLES (100 Hz), D and mu xd_d every
    SLOW_REFRESH_CYCLES (20 Hz), each exactly at that state. The feedback - the pose error with
    its saturated spring through this cycle's J, q, qd and the desired velocity - is new every
    1 ms cycle. The cycle is nine calls into MuJoCo and numpy on preallocated arrays: the gains
    are kept as one transposed matrix, tau = (q, qd, xd_d, -sat(K x_e), 1) [-A^T; -B^T; D J; J; b^T],
    so that mj_jacSite writes this cycle's J straight into it and the torque is one product, written
    into the motors' controls. With h = J#^T = Lambda J M^-1 and P = I - h^T J the first three
    blocks are one product too: [k_n h^T; d_n h^T - J^T D; D] J - [k_n I; d_n I; 0].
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
        _check_robot_first(model)
        self.site = model.site("grasp").id
        self._body = int(model.site_bodyid[self.site])
        if not np.array_equal(model.site_quat[self.site], (1.0, 0.0, 0.0, 0.0)):
            raise ValueError("the grasp site must have its body's orientation")
        self.k_diag = np.asarray(cfg.stiffness, float)
        self._spring_limit = np.asarray(cfg.max_force_n + cfg.max_torque_nm, float)
        self._neg_spring_limit = -self._spring_limit
        self._ws_min = tuple(float(v) for v in cfg.workspace_min_m)
        self._ws_max = tuple(float(v) for v in cfg.workspace_max_m)
        self.posture_rad = np.zeros(N_JOINTS) if posture_rad is None else np.asarray(posture_rad, float)
        nv, n = model.nv, N_JOINTS
        # The gains, one row per entry of z = (q, qd, xd_d, -sat(K x_e), 1); the spring's rows are
        # J itself (all nv columns, as mj_jacSite writes them; the dummy's are zero, as the robot is
        # its own tree), and the product uses the robot's columns.
        self._gain_t = np.zeros((2 * n + 13, nv))
        self._gain_r = self._gain_t[:, :n]
        self._gain_model = self._gain_t[: 2 * n + 6, :n]  # -A^T, -B^T, D J
        self._gain_a = self._gain_t[:n, :n]
        self._jac = self._gain_t[2 * n + 6 : 2 * n + 12]
        self._jacp, self._jacr = self._jac[:3], self._jac[3:]
        self._j = self._jac[:, :n]
        self._bias = self._gain_t[2 * n + 12, :n]
        self._gain_lhs = np.zeros((2 * n + 6, 6))  # [k_n h^T; d_n h^T - J^T D; D]
        self._lhs_b = self._gain_lhs[n : 2 * n]
        self._damping = self._gain_lhs[2 * n :]
        self._gain_const = np.zeros((2 * n + 6, n))
        self._gain_const[:n] = -cfg.null_stiffness_nm_rad * np.eye(n)
        self._gain_const[n : 2 * n] = -cfg.null_damping_nms_rad * np.eye(n)
        self._h_t_d = np.zeros((n, 6))
        self._z = np.ones(2 * n + 13)
        self._z_head = self._z[:-1]
        self._tau = np.zeros(n)
        self._ctrl = data.ctrl[:n]
        self._jminv = np.zeros((6, nv))  # rows of J M^-1 (M is symmetric)
        self._jminv_r = self._jminv[:, :n]
        self._jacdot = np.zeros((6, nv))
        self._lam_inv = np.zeros((6, 6))
        self._lam_chol = np.zeros((6, 6))
        self._rne_plus = np.zeros(nv)
        self._rne_minus = np.zeros(nv)
        self._qvel = np.zeros(n)
        self._mu = np.zeros(6)
        self._h = np.zeros((6, n))
        self._minus_x_e = np.zeros(6)
        self._x_e_p, self._x_e_r = self._minus_x_e[:3], self._minus_x_e[3:]
        self._kx = np.zeros(6)
        self._quat = np.zeros(4)
        self._site_pos = data.site_xpos[self.site]  # views into the MjData: always current
        self._body_quat = data.xquat[self._body]
        self._q = data.qpos[:n]
        self._qd = data.qvel[:n]
        self._cycle = 0
        self._fk: tuple[mujoco.MjModel, mujoco.MjData] | None = None

    def damping(self, lam_inv: np.ndarray) -> np.ndarray:
        """Pose-dependent damping by double diagonalisation (ref. [47]): D = Q 2 zeta sqrt(K0) Q^T.

        Solve K phi = w Lambda phi with Phi^T Lambda Phi = I; then Q = Phi^-T = Lambda Phi. With
        Lambda^-1 = L L^T and Phi = L Psi this is the symmetric problem L^T K L Psi = Psi diag(w),
        and Q = L^-T Psi.
        """
        chol, info = lapack.dpotrf(lam_inv, lower=1, clean=1)
        if info:
            raise ValueError("Lambda^-1 is not positive definite")
        return self._damping_from(chol)

    def _damping_from(self, chol: np.ndarray) -> np.ndarray:
        """`damping` from Lambda^-1's lower Cholesky factor L (upper triangle zero)."""
        w, psi, _ = lapack.dsyevd((chol.T * self.k_diag) @ chol)
        q, _ = lapack.dpotrs(chol, chol @ psi, lower=1)  # (L L^T)^-1 L Psi = L^-T Psi
        return (q * (2.0 * self.config.damping_ratio * np.sqrt(np.maximum(w, 0.0)))) @ q.T

    def torque(self, sp: Setpoint) -> np.ndarray:
        """The robot's motor torques of eq. 12 (Nm) for the data's current state, less g(q).

        Gravity is the motors' gravcomp (MuJoCo's own g(q), added to these torques by mj_step2).
        The result is the controller's own buffer, overwritten by the next call.
        """
        return self._cycle_into(sp, self._tau)

    def apply(self, sp: Setpoint) -> None:
        """`torque(sp)` written straight into the robot's motors (the data's first N_JOINTS ctrl)."""
        self._cycle_into(sp, self._ctrl)

    def _cycle_into(self, sp: Setpoint, out: np.ndarray) -> np.ndarray:
        if self._cycle % MODEL_REFRESH_CYCLES == 0:
            self._refresh(sp, slow=self._cycle % SLOW_REFRESH_CYCLES == 0)
        self._cycle += 1
        conj = sp.conj_quat
        if conj is None:
            conj = sp.conj_quat = _conj_quat(sp.rotation)
        kx = self._kx
        # -x_e: x_d - x, and the rotation vector of R Rd^T (world frame) over a time step of -1
        np.subtract(sp.position_m, self._site_pos, out=self._x_e_p)
        mujoco.mju_mulQuat(self._quat, self._body_quat, conj)
        mujoco.mju_quat2Vel(self._x_e_r, self._quat, -1.0)
        np.multiply(self.k_diag, self._minus_x_e, out=kx)
        np.minimum(np.maximum(kx, self._neg_spring_limit, out=kx), self._spring_limit, out=kx)
        # the stiff spring goes through this cycle's J (written into the gains); the rest through
        # the refreshed gains
        mujoco.mj_jacSite(self.model, self.data, self._jacp, self._jacr, self.site)
        np.concatenate((self._q, self._qd, sp.velocity, kx), out=self._z_head)
        return np.dot(self._z, self._gain_r, out=out)

    def _refresh(self, sp: Setpoint, slow: bool) -> None:
        """The model terms of eq. 12 at the current state: J, M^-1, Lambda (eq. 7), D, mu (eq. 8)."""
        m, d, cfg = self.model, self.data, self.config
        jac, jminv, lam_inv = self._jac, self._jminv, self._lam_inv
        mujoco.mj_jacSite(m, d, self._jacp, self._jacr, self.site)
        mujoco.mj_solveM(m, d, jminv, jac)
        mujoco.mju_mulMatMatT(lam_inv, jminv, jac)
        j, jminv_r = self._j, self._jminv_r
        chol, _ = lapack.dpotrf(lam_inv, lower=1, clean=1)  # Lambda^-1 = L L^T
        if slow:
            self._damping[:] = self._damping_from(chol)
        h, _ = lapack.dpotrs(chol, jminv_r, lower=1)  # J#^T = Lambda J M^-1
        self._h = h
        lhs = self._gain_lhs
        np.multiply(h.T, cfg.null_stiffness_nm_rad, out=lhs[:N_JOINTS])
        np.matmul(j.T, self._damping, out=self._lhs_b)
        np.subtract(np.multiply(h.T, cfg.null_damping_nms_rad, out=self._h_t_d), self._lhs_b, out=self._lhs_b)
        np.add(np.matmul(lhs, j, out=self._gain_model), self._gain_const, out=self._gain_model)
        if slow:
            self._mu = np.zeros(6)
            if np.count_nonzero(sp.velocity):  # mu xd_d of eq. 8
                lam_v, _ = lapack.dpotrs(chol, sp.velocity, lower=1)
                qd_d = lam_v @ jminv
                mujoco.mj_jacDot(m, d, self._jacdot[:3], self._jacdot[3:], self._site_pos, self._body)
                c_term = jminv_r @ self._coriolis_times(qd_d[:N_JOINTS]) - self._jacdot @ qd_d
                self._mu, _ = lapack.dpotrs(chol, c_term, lower=1)
        wrench = self._mu
        if np.count_nonzero(sp.acceleration):
            lam_a, _ = lapack.dpotrs(chol, sp.acceleration, lower=1)
            wrench = lam_a + self._mu
        # b = A q_0 + J^T (Lambda xdd_d + mu xd_d)
        np.subtract(j.T @ wrench, self._gain_a.T @ self.posture_rad, out=self._bias)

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
            model = mujoco.MjModel.from_xml_string(robot_only_mjcf())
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
        return self._h @ tau_ext_nm

    def clamp_to_workspace(self, position_m: np.ndarray) -> np.ndarray:
        """The Cartesian workspace limit: the commanded position stays inside the configured box.

        Returns `position_m` itself when it is inside (the common case, checked without numpy).
        """
        x, y, z = position_m.tolist()
        lo, hi = self._ws_min, self._ws_max
        if lo[0] <= x <= hi[0] and lo[1] <= y <= hi[1] and lo[2] <= z <= hi[2]:
            return position_m
        return np.clip(position_m, lo, hi)


def _check_robot_first(model: mujoco.MjModel) -> None:
    """The controller's views assume the LBR's joints are dofs 0..6 of their own kinematic tree."""
    for i, joint in enumerate(lbr.JOINTS):
        jid = model.joint(f"lbr_{joint.name}").id
        if model.jnt_dofadr[jid] != i:
            raise ValueError(f"the LBR's joint {joint.name} must be dof {i} of the model")
    robot_root = model.body_rootid[model.dof_bodyid[0]]
    if np.any(model.body_rootid[model.dof_bodyid[N_JOINTS:]] == robot_root):
        raise ValueError("the LBR must be a kinematic tree of its own, separate from the dummy")


def _conj_quat(rotation: np.ndarray) -> np.ndarray:
    """conj(quat(R)) = quat(R^T), (w, x, y, z)."""
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(rotation).ravel())
    quat[1:] *= -1.0
    return quat
