"""The twin's simulation: scene, controller and identification motion stepped together at 1 kHz.

`Twin` owns the MuJoCo scene and the robot's controller. `reset()` lays the dummy on the table,
places the gripper on the ring (inverse kinematics) and closes the grasp weld; `start_motion()`
begins the eq. 3 path; `step()` advances one controller cycle. `scripted_lift()` runs the whole
experiment (settle, lift, hold) and returns the true trajectories at the streams' 100 Hz.

A little over 300 lines: `Twin` is one object on purpose, the scene, its controller and the
scripted lift stepped on one MjData; the bench, the hold application and the runs drive it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import mujoco
import numpy as np

from dummyarm.errors import DummyarmError
from dummyarm.params import HardwareParams
from dummyarm.robot.lbr_application import SPEED_FRACTION, check_speed_fraction
from dummyarm.twin import lbr, mjcf
from dummyarm.twin.controller import SEGMENT_CYCLES, CartesianImpedance
from dummyarm.twin.motion import IdentificationPath, plan
from dummyarm.twin.person import Person
from dummyarm.twin.setpoint import ImpedanceConfig, Setpoint

N_ROBOT = len(lbr.JOINTS)
REST_SETTLE_S = 1.0  # the released dummy comes to rest on the table before the grasp
SETTLE_S = 0.5  # the grasped dummy settles before the motion starts
HOLD_MAX_S = 6.0  # after the line, the robot keeps pulling at x_R until the arm comes to rest
# x_R is beyond the arm's reach, so the arm, not the line, ends the motion: after the line the
# experiment ends once the grasp moved less than STALL_MM in the last STALL_WINDOW_S.
STALL_WINDOW_S = 1.0
STALL_MM = 0.5
RECORD_PERIOD_S = 0.01  # 100 Hz, as all the paper's streams
PATH_CHUNK_CYCLES = 1000  # the path's set points are evaluated a second of cycles at a time
# A robot posture with the tool pointing down over the dummy's side of the table; IK starts here.
IK_SEED_RAD = np.array([-1.57, 0.9, 0.0, -1.3, 0.0, 0.9, -1.57])


def check_posture(params: HardwareParams, abduction_rad: float, rotation_rad: float) -> tuple[float, float]:
    """The shoulder's abduction and rotation, each inside its joint's range (params.toml)."""
    for joint, q in zip(params.joints[:2], (abduction_rad, rotation_rad), strict=True):
        lo, hi = joint.range_deg
        if not lo <= np.degrees(q) <= hi:
            raise DummyarmError(
                f"a {joint.name} of {np.degrees(q):g} deg is outside the dummy's range {lo:g}..{hi:g} deg"
            )
    return float(abduction_rad), float(rotation_rad)


@dataclass
class Trajectories:
    """True trajectories of one experiment, sampled every RECORD_PERIOD_S (world frame, SI)."""

    t_s: np.ndarray  # (N,) simulation time
    t_host_ns: np.ndarray  # (N,) the host clock at each sample (the simulation clock on a bench run)
    dummy_q_rad: np.ndarray  # (N, 6) in params.toml joint order
    robot_q_rad: np.ndarray  # (N, 7)
    grasp_m: np.ndarray  # (N, 3) the gripper's grasp frame origin
    grasp_rotation: np.ndarray  # (N, 3, 3)
    ring_m: np.ndarray  # (N, 3) the ring centre on the forearm
    elbow_m: np.ndarray  # (N, 3) the elbow flexion axis on the sagittal plane of the arm
    commanded_m: np.ndarray  # (N, 3) the virtual equilibrium x_d
    shoulder_m: np.ndarray  # (3,) the shoulder flexion axis' point on S as the motion starts
    # (N, 3) that point over time: abduction and rotation move it (their axes are offset from it)
    shoulder_path_m: np.ndarray
    motion_start_s: float
    motion_end_s: float
    motion_start_ns: int
    motion_end_ns: int


class Twin:
    """The bench in MuJoCo: the dummy of `params`, the LBR iiwa 7 and its impedance controller."""

    def __init__(
        self,
        params: HardwareParams,
        config: ImpedanceConfig | None = None,
        speed_fraction: float = SPEED_FRACTION,
        shoulder_xy_m: tuple[float, float] = mjcf.SHOULDER_XY_M,
        abduction_rad: float = 0.0,
        rotation_rad: float = 0.0,
        person: Person | None = None,
        heading_rad: float = 0.0,
        ik_seed_rad: np.ndarray | None = None,
    ) -> None:
        """`heading_rad`: the subject seated turned about the vertical (twin.seat); `ik_seed_rad`:
        the robot posture the grasp's IK starts from (IK_SEED_RAD: the tool down on the right)."""
        self.params = params
        self.heading_rad = heading_rad
        self.ik_seed_rad = IK_SEED_RAD if ik_seed_rad is None else np.asarray(ik_seed_rad, float)
        self.person = person or Person()  # the dummy by default: a fixed shoulder, no tissue
        # the subject's shoulder posture as the lift starts (joint0, joint1); free from there on
        self.posture_rad = check_posture(params, abduction_rad, rotation_rad)
        self._scene(shoulder_xy_m, config)
        self.speed_fraction = check_speed_fraction(speed_fraction)
        self.hold = Setpoint(np.zeros(3), np.eye(3))
        self.path: IdentificationPath | None = None
        self.motion_start_s = 0.0
        self._chunk: list[Setpoint] = []  # the path's set points from cycle _chunk_start on
        self._chunk_start = 0
        self._dt = self.model.opt.timestep
        self._held: tuple[Setpoint | None, Setpoint | None] = (None, None)  # hold, and in the workspace
        self._chunk_stride = 1
        self._segment_left = 0  # cycles the controller moves the path's set point on its own
        # FRI joint overlay: joint offsets (rad) a commanding client adds to the motion, or None
        self.joint_overlay: Callable[[float], np.ndarray | None] | None = None
        try:
            self.reset()
        except DummyarmError:
            if not self.posture_rad[0]:
                raise
            # a lab seats an abducted subject so that the robot reaches the grasp
            self._scene(mjcf.placed_for_abduction(params, shoulder_xy_m, self.posture_rad[0]), config)
            self.reset()

    def _scene(self, shoulder_xy_m: tuple[float, float], config: ImpedanceConfig | None) -> None:
        """The MuJoCo scene with the dummy's shoulder at `shoulder_xy_m`, and its controller."""
        params = self.params
        self.layout = mjcf.layout(params, shoulder_xy_m)
        scene = mjcf.scene(params, shoulder_xy_m, self.person, self.heading_rad)
        self.model = mujoco.MjModel.from_xml_string(scene)
        self.data = mujoco.MjData(self.model)
        self.dummy_qpos = np.array([self.model.joint(j.name).qposadr[0] for j in params.joints])
        self.dummy_dof = np.array([self.model.joint(j.name).dofadr[0] for j in params.joints])
        self.grasp_site = self.model.site("grasp").id
        self.ring_site = self.model.site("ring").id
        self.elbow_site = self.model.site("elbow").id
        self.shoulder_site = self.model.site("shoulder").id
        self.weld = self.model.equality("grasp").id
        self.controller = CartesianImpedance(self.model, self.data, config)
        self._dt = self.model.opt.timestep

    # --- state ------------------------------------------------------------------------------------

    @property
    def time_s(self) -> float:
        return float(self.data.time)

    @property
    def robot_q(self) -> np.ndarray:
        return self.data.qpos[:N_ROBOT].copy()

    @property
    def dummy_q(self) -> np.ndarray:
        return self.data.qpos[self.dummy_qpos].copy()

    def site_pose(self, site: int) -> tuple[np.ndarray, np.ndarray]:
        return self.data.site_xpos[site].copy(), self.data.site_xmat[site].reshape(3, 3).copy()

    def set_grasp(self, active: bool) -> None:
        """Close (weld) or open the gripper on the ring."""
        self.data.eq_active[self.weld] = int(active)

    # --- setup ------------------------------------------------------------------------------------

    def rest_dummy_q(self) -> np.ndarray:
        """The arm lying extended on the table: a geometric guess, then settled by the physics."""
        q = np.zeros(6)
        q[0], q[1] = self.posture_rad
        q[2], q[3] = self.layout.rest_guess_rad(np.radians(self.params.joints[2].range_deg[0]))
        return q

    def settle_dummy(self, duration_s: float = REST_SETTLE_S) -> None:
        """Let the released dummy come to rest on the table (the robot parked, not simulated)."""
        self.set_grasp(False)
        robot_q = self.data.qpos[:N_ROBOT].copy()
        for _ in range(round(duration_s / self.model.opt.timestep)):
            self.data.qpos[:N_ROBOT] = robot_q
            self.data.qvel[:N_ROBOT] = 0.0
            mujoco.mj_step(self.model, self.data)

    def reset(self, dummy_q_rad: np.ndarray | None = None, grasp: bool = True) -> None:
        """Lay the dummy down and let it rest, put the gripper on the ring, close the grasp."""
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[self.dummy_qpos] = self.rest_dummy_q() if dummy_q_rad is None else dummy_q_rad
        self.settle_dummy()
        self.data.qvel[:] = 0.0
        self.data.time = 0.0
        self.data.qpos[:N_ROBOT] = self._grasp_ik()
        mujoco.mj_forward(self.model, self.data)
        self.controller.posture_rad = self.robot_q
        pos, rot = self.site_pose(self.grasp_site)
        self.hold = Setpoint(pos, rot)
        self.path = None
        self._segment_left = 0
        self.set_grasp(grasp)

    def _grasp_ik(self) -> np.ndarray:
        """Robot joints that put the grasp frame on the ring frame (damped least squares)."""
        m, d = self.model, self.data
        d.qpos[:N_ROBOT] = self.ik_seed_rad
        jp, jr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
        for _ in range(200):
            mujoco.mj_kinematics(m, d)
            target_p, target_r = self.site_pose(self.ring_site)
            pos, rot = self.site_pose(self.grasp_site)
            quat = np.empty(4)
            mujoco.mju_mat2Quat(quat, (target_r @ rot.T).ravel())
            rot_err = np.empty(3)
            mujoco.mju_quat2Vel(rot_err, quat, 1.0)
            err = np.concatenate([target_p - pos, rot_err])
            if np.linalg.norm(err) < 1e-9:
                break
            mujoco.mj_comPos(m, d)
            mujoco.mj_jacSite(m, d, jp, jr, self.grasp_site)
            jac = np.vstack([jp, jr])[:, :N_ROBOT]
            d.qpos[:N_ROBOT] += jac.T @ np.linalg.solve(jac @ jac.T + 1e-6 * np.eye(6), err)
        else:
            raise DummyarmError("the robot cannot reach the dummy's ring: check the scene layout")
        q = d.qpos[:N_ROBOT].copy()
        if np.any(np.abs(q) > np.asarray(lbr.LIMIT_RAD)):
            raise DummyarmError("the grasp pose is outside the robot's joint limits")
        return q

    # --- running ----------------------------------------------------------------------------------

    def start_motion(self) -> IdentificationPath:
        """Begin the eq. 3 path from the current grasp pose (timed by the 2.5 % speed limit)."""
        pos, rot = self.site_pose(self.grasp_site)
        jp, jr = np.zeros((3, self.model.nv)), np.zeros((3, self.model.nv))
        mujoco.mj_jacSite(self.model, self.data, jp, jr, self.grasp_site)
        self.path = plan(pos, rot, np.vstack([jp, jr])[:, :N_ROBOT], speed_fraction=self.speed_fraction)
        self.motion_start_s = self.time_s
        self._chunk = []
        self._segment_left = 0
        return self.path

    def setpoint(self) -> Setpoint:
        """The commanded pose now: the path, else the hold pose; inside the workspace limit."""
        if self.path is None:
            hold, held = self._held
            if hold is not self.hold:
                self._held = hold, held = self.hold, self._in_workspace(self.hold)
            return held
        cycle = self._path_cycle()
        if self.joint_overlay is not None:  # the overlay moves the set point every cycle
            return self._path_setpoint(cycle, 1)
        i, off = divmod(cycle - self._chunk_start, self._chunk_stride)
        if not off and 0 <= i < len(self._chunk):
            return self._chunk[i]
        return self._in_workspace(self.path.setpoint(cycle * self._dt))

    def _path_cycle(self) -> int:
        return round((self.data.time - self.motion_start_s) / self._dt)

    def _path_setpoint(self, cycle: int, stride: int) -> Setpoint:
        """The path's set point `cycle` cycles after its start, from a chunk of them every `stride`
        cycles (PATH_CHUNK_CYCLES' worth), evaluated at once."""
        i, off = divmod(cycle - self._chunk_start, stride)
        if off or stride != self._chunk_stride or not 0 <= i < len(self._chunk):
            self._chunk_start, self._chunk_stride = cycle, stride
            times = (cycle + np.arange(0, PATH_CHUNK_CYCLES, stride)) * self._dt
            self._chunk = [self._in_workspace(sp) for sp in self.path.setpoints(times)]
            i = 0
        return self._chunk[i]

    @property
    def last_setpoint(self) -> Setpoint:
        """The set point of the last step (on the path: along the chord the controller follows)."""
        sp = self.controller.applied_setpoint()
        return self.hold if sp is None else sp

    def _in_workspace(self, sp: Setpoint) -> Setpoint:
        clamped = self.controller.clamp_to_workspace(sp.position_m)
        if clamped is not sp.position_m:
            sp = Setpoint(clamped, sp.rotation)
        return sp

    def step(self) -> None:
        """One 1 ms controller cycle and physics step: the set point moves, then the physics,
        whose actuators hold the controller's feedback, steps (`CartesianImpedance.step`).

        Along the path (no overlay) the controller is given the set point every SEGMENT_CYCLES
        cycles with the one SEGMENT_CYCLES on, and moves it along the chord in between.
        """
        if self._segment_left:
            self._segment_left -= 1
            self.controller.step(None)
            return
        if self.path is not None and self.joint_overlay is None:
            sp = self._path_setpoint(self._path_cycle(), SEGMENT_CYCLES)
        else:
            sp = self.setpoint()
        if self.joint_overlay is not None:
            dq = self.joint_overlay(self.time_s)
            if dq is not None:  # an FRI joint overlay shifts the set point by J dq (first order)
                dx = self.controller.jacobian @ dq
                quat = np.empty(4)
                mujoco.mju_axisAngle2Quat(
                    quat, dx[3:] / max(np.linalg.norm(dx[3:]), 1e-12), np.linalg.norm(dx[3:])
                )
                turn = np.empty(9)
                mujoco.mju_quat2Mat(turn, quat)
                position = self.controller.clamp_to_workspace(sp.position_m + dx[:3])
                sp = Setpoint(position, turn.reshape(3, 3) @ sp.rotation, sp.velocity, sp.acceleration)
        elif self.path is not None:
            self._segment_left = SEGMENT_CYCLES - 1
            self.controller.step(sp, self._path_setpoint(self._path_cycle() + SEGMENT_CYCLES, SEGMENT_CYCLES))
            return
        self.controller.step(sp)

    def advance(self, duration_s: float, each_step: Callable[[Twin], None] | None = None) -> None:
        n = round(duration_s / self.model.opt.timestep)
        for _ in range(n):
            self.step()
            if each_step is not None:
                each_step(self)

    def planned_duration_s(self) -> float:
        """Settling plus the line's duration from the current grasp (the hold after it is extra)."""
        jp, jr = np.zeros((3, self.model.nv)), np.zeros((3, self.model.nv))
        mujoco.mj_jacSite(self.model, self.data, jp, jr, self.grasp_site)
        pos, rot = self.site_pose(self.grasp_site)
        jac = np.vstack([jp, jr])[:, :N_ROBOT]
        return SETTLE_S + plan(pos, rot, jac, speed_fraction=self.speed_fraction).duration_s

    def scripted_lift(
        self, each_step: Callable[[Twin], None] | None = None, clock_ns: Callable[[], int] | None = None
    ) -> Trajectories:
        """The scripted lift: settle, run the eq. 3 line open-loop, hold; the true trajectories at 100 Hz.

        `each_step` runs after every physics step (the bench's devices); `clock_ns` stamps the
        samples on the host's clock (default: simulation time in ns).
        """
        clock_ns = clock_ns or (lambda: round(self.time_s * 1e9))
        keys = ("t", "ns", "dq", "rq", "gp", "gr", "ring", "elbow", "cmd", "sh")
        rec: dict[str, list[np.ndarray]] = {k: [] for k in keys}
        every = round(RECORD_PERIOD_S / self.model.opt.timestep)
        counter = 0

        def tick(twin: Twin) -> None:
            nonlocal counter
            counter += 1
            if each_step is not None:
                each_step(twin)
            if counter % every:
                return
            gp, gr = twin.site_pose(twin.grasp_site)
            rec["t"].append(np.array(twin.time_s))
            rec["ns"].append(np.array(clock_ns()))
            rec["dq"].append(twin.dummy_q)
            rec["rq"].append(twin.robot_q)
            rec["gp"].append(gp)
            rec["gr"].append(gr)
            rec["ring"].append(twin.data.site_xpos[twin.ring_site].copy())
            rec["elbow"].append(twin.data.site_xpos[twin.elbow_site].copy())
            rec["cmd"].append(twin.last_setpoint.position_m.copy())
            rec["sh"].append(twin.data.site_xpos[twin.shoulder_site].copy())

        self.advance(SETTLE_S, tick)
        path = self.start_motion()
        start, start_ns = self.time_s, clock_ns()
        shoulder = self.data.site_xpos[self.shoulder_site].copy()
        window = round(STALL_WINDOW_S / RECORD_PERIOD_S)
        self.advance(path.duration_s, tick)
        end = self.time_s + HOLD_MAX_S
        while self.time_s < end - 1e-9:
            self.advance(RECORD_PERIOD_S, tick)
            if np.linalg.norm(rec["gp"][-1] - rec["gp"][-window]) < STALL_MM / 1000:
                break
        return Trajectories(
            t_s=np.array(rec["t"]),
            t_host_ns=np.array(rec["ns"], dtype=np.int64),
            dummy_q_rad=np.array(rec["dq"]),
            robot_q_rad=np.array(rec["rq"]),
            grasp_m=np.array(rec["gp"]),
            grasp_rotation=np.array(rec["gr"]),
            ring_m=np.array(rec["ring"]),
            elbow_m=np.array(rec["elbow"]),
            commanded_m=np.array(rec["cmd"]),
            shoulder_m=shoulder,
            shoulder_path_m=np.array(rec["sh"]),
            motion_start_s=start,
            motion_end_s=min(self.time_s, start + path.duration_s),
            motion_start_ns=start_ns,
            motion_end_ns=clock_ns(),
        )
