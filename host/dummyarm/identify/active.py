"""The active identification motion: planned stretch by stretch from the online estimate.

Same interface as `commander.Commander` (the eq. 3 line): `step(dt_s)` gives the joint target,
`stop(reason)` brakes and lowers, `phase`, `stopped`, `held`, `done`. The loop also hands it each
robot sample with the online estimate (`observe`).

- Phase A turns the forearm about its resting elbow (the grasp moves along the tangent of its
  circle, perpendicular to the measured forearm axis) only until l_h2 is determined.
- Phase B lifts the elbow: the grasp moves as the arm's own chain (eq. 30) does when the humerus
  turns about the currently estimated shoulder, in the direction `planner.choose` picks for each
  stretch (the robot time until the fit's l_h1 and shoulder intervals, foreseen with the slip in
  them, would meet their targets, and the pull).

How the grasp is made to move: the impedance set point is a reference on the arm's path plus a
lead. The reference runs ahead of the measured grasp by at most `REF_AHEAD_MM`; the lead is the
integral of the reference's error, so the spring pulls what the arm's weight needs there and no
more, whatever the arm weighs. The set point never gets further than the force budget / K from
the measured grasp, so the spring cannot pull harder than the budget; if the arm does not follow
with the budget spent (a person holding it down), the motion stops on force and says so.
Every target is solved by `ik.solve` from the last one and each step's joint increment is kept
within the speed limit. The lowering runs the commanded joints back to the grasp pose.
The robot's measured joints pace every phase (`safety.MeasuredSpeed`): under Cartesian impedance
the arm and the spring move them, not the command (docs/identify.md, "The measured joints in
every phase"); the lowering also waits while the spring lets go of the arm fast, and brakes an
arm that runs on down by taking its set point back up its own way.

Why one file of over 300 lines: phases A and B and the lowering share one commanded joint state,
the measured grasp and the force budget, and a step may move from one phase to the next; the
planner's costs that need the robot (the time a stretch takes within the joint speed limits,
the reach of its set point) are read from that same commanded and measured state. The choice of
each stretch (`planner`) and the IK (`ik`) are modules of their own.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from dummyarm.arm.frame import grasp_point
from dummyarm.errors import DummyarmError
from dummyarm.estimate.faults import DEFAULT_GRASP_SLIP_MM
from dummyarm.identify import ik, planner, safety
from dummyarm.identify.commander import LIFTING, LOWERING, RAMP_S, REST, STOPPING, StopRecord
from dummyarm.identify.foresight import Foresight
from dummyarm.identify.limits import StopRules
from dummyarm.identify.online import Snapshot
from dummyarm.identify.path import LiftPath
from dummyarm.robot import kinematics, lbr_application
from dummyarm.robot.kinematics import TcpTransform
from dummyarm.robot.stream import RobotSample
from scipy.spatial.transform import Rotation

PHASE_A, PHASE_B = "A", "B"
REF_AHEAD_MM = 15.0  # the reference waits for the arm beyond this
LEAD_GAIN_PER_S = 2.5  # integral gain of the lead (the spring's time constant is ~0.35 s)
LEAD_DAMPING_S = 0.3  # the measured grasp speed, times this, is taken off the lead's error
VELOCITY_S = 0.1
RATE_SHARE = 0.95  # joint increments stay within this share of the speed limit
REF_SHARE = 0.9  # the reference alone uses this share; the lead's growth takes the rest
PHASE_A_MAX_TURN_DEG = 45.0  # phase A hands over to the planner after this turn in any case
FORCE_BUDGET_N = 26.0  # the most the set point's spring may pull (the done criterion's 30 N less dynamics)
# a pull this share of the budget that does not move the arm is the arm's doing, even where the set
# point has run out of the robot's reach: the twin's passive forearm turns about its resting elbow
# at 12 N and the humerus lifts at 20-22 N of the 26 N budget; below it, out of reach is the robot's
HELD_PULL_SHARE = 0.5
STALL_S = 3.0  # budget spent and the arm moved less than STALL_MM in this time: it is held down
STALL_MM = 4.0
STALL_SHARE = 0.9  # a pull this near the budget, or a set point out of reach, counts as pulling
STRETCH_S = 1.0  # the planner chooses the direction again after this much motion
A4_MARGIN_DEG = 12.0  # a set point the robot takes only with its elbow stretched further is out of reach
# no command takes the robot's elbow closer than this to stretched: at A4 = 0 the LBR's reach ends
# (a singular posture the IK does not leave again: the set point then crept for minutes)
A4_STRETCHED_DEG = 3.0
CAN_LIFT_EVERY_S = 0.5  # phase A asks the planner whether the humerus can be lifted this often
REACH_IK_ITERATIONS = 12
REACH_CHECK_DEG = 25.0
LOOKAHEAD_STRETCHES = 5.0  # the planner's cost of a stretch also looks this many stretches on
ELBOW_UP_MM = 8.0  # the elbow counts as off the table (for the gravity fit and the shoulder)
L2_PRIOR_MM = 200.0
UNREACHABLE_S = 4.0  # the set point out of the robot's reach this long: a stop on workspace
SPEED_EVERY = 10
STARVED_MM_S = 1.0
IK_ACCEPT = 1e-3  # m, rad: a target left this close is reached; the next cycle solves on from it
# The measured joints, not the commands, are what the robot's speed monitor watches: the motion
# slows by `safety.MeasuredSpeed.pace` within SLOW_S (and speeds up again over RAMP_S)
SLOW_S = 0.2


SETPOINT_INSET_MM = 10.0  # the set point keeps this far inside the application's workspace


def _inset(bounds: tuple[float, float]) -> tuple[float, float]:
    return bounds[0] + SETPOINT_INSET_MM, bounds[1] - SETPOINT_INSET_MM


@dataclass
class Measured:
    xz_mm: np.ndarray
    psi_rad: float
    lift_force_n: np.ndarray  # the force the robot exerts on the arm, in S (x, z)


class ActiveMotion:
    """Advance with `step(dt_s)`; feed every sample with `observe`."""

    def __init__(
        self,
        path: LiftPath,
        rules: StopRules,
        tcp: TcpTransform | None = None,
        grasp_slip_mm: float = DEFAULT_GRASP_SLIP_MM,
    ) -> None:
        self.path, self.rules, self.tcp = path, rules, tcp or TcpTransform()
        self.frame = path.frame
        self.q_start = np.asarray(path.joints_rad[0], float)
        self.start_pose = kinematics.tcp_pose(self.q_start, self.tcp)
        self.turn_axis = np.cross(self.frame.x_hat, self.frame.z_hat)
        position, quat = kinematics.pose_to_position_quaternion(self.start_pose)
        self.psi_start = grasp_point(self.frame, position, quat)[2]
        self.limit = np.asarray(path.speed_limit_rad_s, float)
        self.k_n_m = lbr_application.STIFFNESS_N_M[0]
        ox, oz = path.offset_s_mm
        m = rules.workspace_margin_mm * 0.5
        self.limits = planner.Limits(
            rules.q1_range_deg,
            rules.q2_range_deg,
            (min(0.0, ox) - m, max(0.0, ox) + m),
            (min(0.0, oz) - m, max(0.0, oz) + m),
            self.force_budget(rules),
            setpoint_x_mm=_inset(lbr_application.WORKSPACE_X_MM),
            setpoint_z_mm=_inset(lbr_application.WORKSPACE_Z_MM),
            stiffness_n_mm=self.k_n_m * 1e-3,
        )
        self.phase, self.stage = LIFTING, PHASE_A
        self.stopped: StopRecord | None = None
        self.held = False
        # No line parameter: s is the commanded forearm turn as a share of the line's (90 deg), so
        # the status line's and identify.json's "lift" read the forearm's turn as for the line.
        self.s = self.s_max = 0.0
        self.t_s = 0.0
        self.cmd = self.q_start.copy()
        self.history = [self.cmd.copy()]
        self.support = safety.SupportWatch()
        self.setpoint = np.zeros(3)  # (x mm, z mm, psi rad) in S of the last command
        self.ref: np.ndarray | None = None
        self.meas: Measured | None = None
        self.snap: Snapshot | None = None
        self.gravity = planner.GravityFit()
        self.resting = planner.RestingElbowFit(grasp_slip_mm)
        self.l2_phase_a: tuple[np.ndarray, float, float] | None = None
        self.foresight = Foresight(grasp_slip_mm, rules.target_mm, rules.shoulder_target_mm)
        self.elbow_rest: np.ndarray | None = None
        self.psi_rest = 0.0
        self.choice: planner.Choice | None = None
        self.t_choice = -math.inf
        self.t_can_lift = -math.inf
        self.progress: list[tuple[float, np.ndarray]] = []
        self.velocity = np.zeros(7)
        self.share = 0.0  # the lowering's rate, as a share of the limit
        self.cursor = 0.0  # the lowering's position in `history` (index, fractional)
        self.cum_s = np.zeros(1)  # time at the full rate from history[0] to each entry
        self.phase_a_s: float | None = None
        self.joint_travel_rad = 0.0
        self.unreachable_s = 0.0
        self.unreachable_why = ""  # the last reason a set point was out of reach
        self.starved: list[tuple[float, np.ndarray]] = []  # the set point while it wants to move
        self.steps = 0
        self.jac_pinv: np.ndarray | None = None
        self.joints_measured: np.ndarray | None = None
        self.here_prev: np.ndarray | None = None
        self.velocity_xz = np.zeros(2)
        self.measured_pinv: np.ndarray | None = None
        self.plan_log: list[str] = []
        self.measured_speed = safety.MeasuredSpeed(self.limit)
        self.pace = 1.0  # the lift's share of its own rate, from the measured joints' speed

    @staticmethod
    def force_budget(rules: StopRules) -> float:
        """The most the set point's spring may pull: FORCE_BUDGET_N, or 90 % of a lower force limit."""
        return min(FORCE_BUDGET_N, rules.max_force_n * 0.9)

    # --- inputs ----------------------------------------------------------------------------------

    def observe(self, sample: RobotSample, snap: Snapshot | None, force_base_n: np.ndarray) -> None:
        """The measured grasp, the online estimate and the grasp force (the arm on the robot, base frame)."""
        x, z, psi = grasp_point(self.frame, sample.position_m, sample.quaternion_wxyz)
        lift = -np.array([force_base_n @ self.frame.x_hat, force_base_n @ self.frame.z_hat])
        self.meas = Measured(np.array([x, z]), psi, lift)
        self.foresight.add(self.meas.xz_mm, psi)
        self.support.add(sample.t_robot_ns * 1e-9, float(np.linalg.norm(lift)))
        self.joints_measured = np.asarray(sample.joints_rad, float)
        if sample.joints_rad is not None:
            self.measured_speed.add(sample.t_robot_ns * 1e-9, self.joints_measured)
        self.snap = snap

    # --- the interface of Commander -------------------------------------------------------------

    def stop(self, reason: str, detail: str = "") -> None:
        if self.stopped is None:
            self.stopped = StopRecord(reason, detail, self.s, self.t_s)
        if self.phase == LIFTING:
            self.phase = STOPPING

    @property
    def done(self) -> bool:
        return self.phase == REST

    def step(self, dt_s: float) -> np.ndarray:
        dt_s = min(max(dt_s, 0.0), 0.1)
        self.t_s += dt_s
        if self.phase == LIFTING:
            self._lift(dt_s)
        if self.phase == STOPPING:
            self._brake(dt_s)
        elif self.phase == LOWERING:
            self._lower(dt_s)
        return self.cmd.copy()

    # --- lifting ---------------------------------------------------------------------------------

    def _model(self) -> planner.ArmModel:
        snap, meas = self.snap, self.meas
        assert meas is not None
        if snap is not None and snap.l2_flagged and snap.l2_halfwidth_mm <= self.rules.l2_target_mm:
            l2 = snap.l2_mm
        elif self.l2_phase_a is not None:
            l2 = self.l2_phase_a[1]
        else:
            l2 = L2_PRIOR_MM
        if self.elbow_rest is None:
            self.elbow_rest = meas.xz_mm - l2 * planner._u(meas.psi_rad)
            self.psi_rest = meas.psi_rad
        if snap is not None and self._shoulder_known(snap):
            return planner.ArmModel(np.array(snap.shoulder_xz_mm), snap.l1_mm, l2)
        # before the humerus has moved: the arm lies extended, the humerus in line with the forearm at rest
        prior = self.elbow_rest - planner.L1_PRIOR_MM * planner._u(self.psi_rest)
        return planner.ArmModel(prior, planner.L1_PRIOR_MM, l2)

    def _shoulder_known(self, snap: Snapshot) -> bool:
        return snap.l1_halfwidth_mm < 30.0 and 150.0 <= snap.l1_mm <= 500.0 and snap.elbow_travel_mm >= 10.0

    def _direction(self, model: planner.ArmModel, ref: np.ndarray) -> tuple[np.ndarray, float] | None:
        """The reference's (x, z) direction (unit, mm) and psi per mm, for the current stage.

        Taken at the reference's own configuration, not the measured one, so that an arm that
        gives way elsewhere (the forearm turning when the humerus should) is pulled back onto
        the planned path rather than followed.
        """
        if self.stage == PHASE_A:
            return np.array([-math.sin(ref[2]), math.cos(ref[2])]), 1.0 / model.l2_mm
        q1, q2 = model.joints(ref[:2], ref[2])
        if self.choice is None or self.t_s - self.t_choice >= STRETCH_S:
            theta = np.array([model.l1_mm, model.l2_mm, *model.shoulder_xz])
            self.choice = planner.choose(
                model,
                self.gravity,
                q1,
                q2,
                self.limits,
                self._seconds,
                self._reachable,
                lambda xz, psi: self.foresight.ratio(theta, xz, psi),
            )
            self.t_choice = self.t_s
            if self.choice is not None:
                d1, d2 = self.choice.dq_unit
                self.plan_log.append(
                    f"{self.t_s:.1f} s q=({math.degrees(q1):.0f},{math.degrees(q2):.0f}) deg "
                    f"dq=({d1:+.2f},{d2:+.2f}) {self.choice.why} F={self.choice.force_n:.1f} N"
                )
        if self.choice is None:
            return None
        d1, d2 = self.choice.dq_unit
        v = model.grasp_rate(q1, q2, d1, d2)
        n = float(np.linalg.norm(v))
        return v / n, (d1 + d2) / n

    def _lift(self, dt_s: float) -> None:
        g = self.measured_speed.pace()
        self.pace = min(g, self.pace + dt_s / RAMP_S) if g > self.pace else max(g, self.pace - dt_s / SLOW_S)
        meas = self.meas
        if meas is None:
            return  # no sample yet: hold the grasp pose
        if self.t_s >= self.path.line_duration_s(RAMP_S):
            self.stop("line_end", "the active motion ran as long as the whole eq. 3 line without a stop")
            return
        model = self._model()
        q1, _ = model.joints(meas.xz_mm, meas.psi_rad)
        elbow = meas.xz_mm - model.l2_mm * planner._u(meas.psi_rad)
        elbow_up = float(np.linalg.norm(elbow - self.elbow_rest)) >= ELBOW_UP_MM
        self.gravity.add(q1, meas.psi_rad, meas.lift_force_n, elbow_up and self.stage == PHASE_B)
        if elbow_up and self.stage == PHASE_B and self.snap is not None and self._shoulder_known(self.snap):
            self.gravity.calibrate(q1, meas.psi_rad - q1, meas.lift_force_n)
        if self.stage == PHASE_A:
            self.resting.add(meas.xz_mm, meas.psi_rad)
            fit = self.resting.solve()
            if fit is not None and fit[2] <= self.rules.l2_target_mm and 100.0 <= fit[1] <= 400.0:
                self.l2_phase_a, self.elbow_rest = fit, fit[0]
                # the forearm keeps turning on its circle (one direction, the lead already set)
                # until the humerus can be lifted within the force budget: a new direction
                # before then only turns the forearm further, after a pause to re-aim the lead
                model = self._model()
                q1_now, q2_now = model.joints(meas.xz_mm, meas.psi_rad)
                turned = math.degrees(meas.psi_rad - self.psi_rest) >= PHASE_A_MAX_TURN_DEG
                due = self.t_s - self.t_can_lift >= CAN_LIFT_EVERY_S  # it solves the IK of each candidate
                if due:
                    self.t_can_lift = self.t_s
                if turned or (
                    due
                    and planner.can_lift(model, self.gravity, q1_now, q2_now, self.limits, self._reachable)
                ):
                    self.stage, self.phase_a_s = PHASE_B, self.t_s
        here = np.array([*meas.xz_mm, meas.psi_rad])
        if self.ref is None:
            self.ref = here.copy()
            self.setpoint = self.ref.copy()
        direction = self._direction(model, self.ref)
        if direction is None:
            self.stop("planner", "no stretch left inside the safe ranges, the workspace and the force budget")
            return
        tangent, psi_per_mm = direction
        ref = self.ref.copy()
        if np.linalg.norm(ref[:2] - here[:2]) <= REF_AHEAD_MM:  # else the reference waits for the arm
            speed = self._speed(tangent, psi_per_mm) * REF_SHARE * min(1.0, self.t_s / RAMP_S) * self.pace
            ref += speed * dt_s * np.array([*tangent, psi_per_mm])
        lead = self.setpoint - self.ref
        # the arm's own speed damps the lead's growth: an arm that breaks free and runs towards
        # the reference stops the spring from stretching further (no lurch after it)
        velocity = self._grasp_velocity(here[:2], dt_s)
        lead[:2] += LEAD_GAIN_PER_S * (ref[:2] - here[:2] - LEAD_DAMPING_S * velocity) * dt_s
        target = ref + lead
        target[2] = ref[2]
        reach_n = self.limits.force_budget_n
        reach = reach_n / self.k_n_m * 1e3  # mm of spring
        pull = target[:2] - here[:2]
        saturated = bool(np.linalg.norm(pull) > reach)
        if saturated:
            target[:2] = here[:2] + pull * reach / np.linalg.norm(pull)
        inside = np.clip(target[:2], *np.transpose([self.limits.setpoint_x_mm, self.limits.setpoint_z_mm]))
        boxed = bool(np.any(inside != target[:2]))  # the application's workspace holds the set point
        target[:2] = inside
        force_n = float(np.linalg.norm(meas.lift_force_n))
        self._stall(
            here[:2],
            saturated or boxed or self.unreachable_s > 0.0 or force_n >= STALL_SHARE * reach_n,
            boxed,
        )
        if self._command(target, dt_s):
            self.ref = ref
            self.s = max(0.0, (ref[2] - self.psi_start) / self.path.turn_rad)
            self.s_max = max(self.s_max, self.s)

    def _grasp_velocity(self, here: np.ndarray, dt_s: float) -> np.ndarray:
        """The measured grasp's velocity in S (mm/s), low-passed over VELOCITY_S."""
        if self.here_prev is not None and dt_s > 0.0:
            raw = (here - self.here_prev) / dt_s
            self.velocity_xz += min(dt_s / VELOCITY_S, 1.0) * (raw - self.velocity_xz)
        self.here_prev = here.copy()
        return self.velocity_xz

    def _stall(self, here: np.ndarray, pulling: bool, boxed: bool = False) -> None:
        """A stop on force once the arm has not followed a pull near the budget for STALL_S (on
        workspace if the application's box held the set point back)."""
        if not pulling:
            self.progress.clear()
            return
        if boxed and self.progress and self.t_s - self.progress[0][0] >= STALL_S:
            moved = float(np.linalg.norm(here - self.progress[0][1]))
            if moved < STALL_MM:
                self.stop(
                    "workspace",
                    f"the set point this arm needs leaves the robot application's workspace "
                    f"(lbr_application.WORKSPACE_*): the arm moved {moved:.1f} mm in {STALL_S:g} s",
                )
                return
        self.progress.append((self.t_s, here.copy()))
        t0, p0 = self.progress[0]
        if self.t_s - t0 >= STALL_S:
            moved = float(np.linalg.norm(here - p0))
            if moved < STALL_MM:
                self._held(f"moved it {moved:.1f} mm in {STALL_S:g} s")
            while self.progress and self.t_s - self.progress[0][0] > STALL_S:
                self.progress.pop(0)

    def _held(self, how: str) -> None:
        """A stop for a lift that does not go on: on force when the spring pulls near its budget
        (the set point has run ahead of an arm that does not follow, and may have run out of the
        robot's reach doing so: the person resists or something holds the arm), on workspace when
        the pull is small and the set point is out of the robot's reach (the robot is the cause)."""
        f = float(np.linalg.norm(self.meas.lift_force_n)) if self.meas else float("nan")
        if self.unreachable_s > 0.0 and not f >= HELD_PULL_SHARE * self.limits.force_budget_n:
            self.stop("workspace", self.unreachable_why)
            return
        reach = " (its set point has also reached the end of the robot's reach)" if self.unreachable_s else ""
        self.stop(
            "force",
            f"the arm does not follow: {f:.1f} N at the grasp (the motion's budget "
            f"{self.limits.force_budget_n:g} N) {how}; the person resists or something holds the arm{reach}",
        )

    def _speed(self, tangent: np.ndarray, psi_per_mm: float) -> float:
        """mm/s along `tangent` (with its psi) that keeps every joint within RATE_SHARE of its limit.

        The Jacobian's pseudo-inverse is taken again every SPEED_EVERY steps: it changes little
        over 0.1 s of this slow motion, and it is the step's costliest part.
        """
        self.steps += 1
        if self.jac_pinv is None or self.steps % SPEED_EVERY == 0:
            self.jac_pinv = np.linalg.pinv(kinematics.jacobian(self.cmd, self.tcp))
            if self.joints_measured is not None:
                self.measured_pinv = np.linalg.pinv(kinematics.jacobian(self.joints_measured, self.tcp))
        twist = np.concatenate(
            [
                (tangent[0] * self.frame.x_hat + tangent[1] * self.frame.z_hat) * 1e-3,
                psi_per_mm * self.turn_axis,
            ]
        )
        return float(np.min(RATE_SHARE * self.limit / np.maximum(self._joint_rates(twist), 1e-12)))

    def _seconds(self, d_xz_mm: np.ndarray, d_psi_rad: float) -> float:
        """The time the robot's joints need, at the reference's share of their limits, to move the
        grasp by (d_xz_mm, d_psi_rad) in S (the planner's cost of a stretch)."""
        if self.jac_pinv is None:
            return 1.0
        twist = np.concatenate(
            [
                (d_xz_mm[0] * self.frame.x_hat + d_xz_mm[1] * self.frame.z_hat) * 1e-3,
                d_psi_rad * self.turn_axis,
            ]
        )
        now = float(np.max(self._joint_rates(twist) / self.limit))
        # the same stretch LOOKAHEAD_STRETCHES further on, in the posture the robot would have
        # there: a direction that runs the robot to the end of its reach (or a singular posture)
        # costs more and more time there, and is left before it stalls
        ahead_q = self.cmd + LOOKAHEAD_STRETCHES * (self.jac_pinv @ twist)
        ahead = np.abs(np.linalg.pinv(kinematics.jacobian(ahead_q, self.tcp)) @ twist)
        return max(now, float(np.max(ahead / self.limit))) / (RATE_SHARE * REF_SHARE)

    def _reachable(self, setpoint_xz_mm: np.ndarray, psi_rad: float) -> bool:
        """Whether the robot can take the set point (x, z in S, psi) with its elbow (A4) at least
        A4_MARGIN_DEG from stretched: the LBR's reach ends where A4 reaches 0. The IK (the costly
        part of a choice) only once the commanded elbow is within REACH_CHECK_DEG of that."""
        if abs(math.degrees(self.cmd[3])) >= A4_MARGIN_DEG + REACH_CHECK_DEG:
            return True  # no stretch of 3 deg and its lead can stretch the robot's elbow that far
        try:
            q = ik.solve(
                self._pose(np.array([*setpoint_xz_mm, psi_rad])),
                self.cmd,
                self.q_start,
                self.tcp,
                accept=1e-3,
                iterations=REACH_IK_ITERATIONS,
            )
        except DummyarmError:
            return False
        return abs(math.degrees(q[3])) >= A4_MARGIN_DEG

    def _out_of_reach(self) -> str:
        """Why a set point is out of the robot's reach, and what the lab can change."""
        reach_mm = float(np.hypot(*self.start_pose[:2, 3])) * 1e3
        return (
            f"the set point this lift needs is out of the robot's reach (its elbow A4 within "
            f"{A4_STRETCHED_DEG:g} deg of stretched; at the grasp A4 was "
            f"{abs(math.degrees(self.q_start[3])):.1f} deg from stretched, the grasp {reach_mm:.0f} mm "
            f"from the robot's base axis): place the robot closer to the dummy, or the dummy closer "
            f"to the robot, so that A4 is at least {A4_MARGIN_DEG:g} deg from stretched at the grasp"
        )

    def _joint_rates(self, twist: np.ndarray) -> np.ndarray:
        """|dq| a set-point twist needs, in the commanded posture and in the robot's measured one:
        the robot follows the Cartesian set point with its own null space, which may differ."""
        dq = np.abs(self.jac_pinv @ twist)
        if self.measured_pinv is not None:
            dq = np.maximum(dq, np.abs(self.measured_pinv @ twist))
        return dq

    def _twist(self, delta: np.ndarray) -> np.ndarray:
        """The base-frame twist (m, rad) of a set-point change (x mm, z mm, psi rad) in S."""
        linear = (delta[0] * self.frame.x_hat + delta[1] * self.frame.z_hat) * 1e-3
        return np.concatenate([linear, delta[2] * self.turn_axis])

    def _pose(self, xz_psi: np.ndarray) -> np.ndarray:
        pose = self.start_pose.copy()
        x, z, psi = xz_psi
        pose[:3, 3] = self.frame.origin_m + (x * self.frame.x_hat + z * self.frame.z_hat) * 1e-3
        turn = Rotation.from_rotvec((psi - self.psi_start) * self.turn_axis).as_matrix()
        pose[:3, :3] = turn @ self.start_pose[:3, :3]
        return pose

    def _command(self, target: np.ndarray, dt_s: float) -> bool:
        """Command towards the set point `target`; False (and the last command held) where the robot
        cannot reach it, and a stop on workspace once that lasts UNREACHABLE_S."""
        try:
            q = ik.solve(self._pose(target), self.cmd, self.q_start, self.tcp, accept=IK_ACCEPT, iterations=2)
            if abs(q[3]) < min(math.radians(A4_STRETCHED_DEG), abs(self.cmd[3])):
                raise DummyarmError(self._out_of_reach())
        except DummyarmError as e:
            self.unreachable_s += dt_s
            self.unreachable_why = str(e)
            if self.unreachable_s >= UNREACHABLE_S:
                self._held(f"held its set point out of reach for {UNREACHABLE_S:g} s")
            self._advance(self.cmd, dt_s)
            return False
        self.unreachable_s = 0.0
        step = q - self.cmd
        allowed = np.maximum(self.limit * dt_s * RATE_SHARE, 1e-12)
        share = float(np.max(np.abs(step) / allowed))
        if self.jac_pinv is not None:  # the same step in the robot's measured posture
            share = max(
                share, float(np.max(self._joint_rates(self._twist(target - self.setpoint)) / allowed))
            )
        f = (1.0 if share <= 1.0 else 1.0 / share) * self.pace
        # a set point that wants to move on but moved under STARVED_MM_S on average over
        # UNREACHABLE_S: the robot's posture (near a singular one, or at the end of its reach)
        # cannot carry the motion within the speed limit
        wanted = float(np.linalg.norm(target[:2] - self.setpoint[:2]))
        if wanted > REF_AHEAD_MM / 3:
            self.starved.append((self.t_s, self.setpoint[:2].copy()))
            while self.t_s - self.starved[0][0] > UNREACHABLE_S:
                self.starved.pop(0)
        else:
            self.starved.clear()
        t0, p0 = self.starved[0] if self.starved else (self.t_s, self.setpoint[:2])
        moved = float(np.linalg.norm(self.setpoint[:2] - p0))
        if self.t_s - t0 >= UNREACHABLE_S - 0.05 and moved < STARVED_MM_S * UNREACHABLE_S:
            self.stop(
                "workspace",
                "the robot's posture cannot move the grasp on within its joint speed limits "
                "(near a singular posture): grasp with another robot posture",
            )
        self.setpoint = self.setpoint + f * (target - self.setpoint)  # what was commanded (lead anti-windup)
        self._advance(self.cmd + f * step, dt_s)
        return True

    def _advance(self, q: np.ndarray, dt_s: float) -> None:
        self.velocity = (q - self.cmd) / dt_s if dt_s > 0 else np.zeros(7)
        self.joint_travel_rad += float(np.sum(np.abs(q - self.cmd)))
        self.cmd = q
        self.history.append(q.copy())

    # --- stopping and lowering -------------------------------------------------------------------

    def _brake(self, dt_s: float) -> None:
        """The joints' last velocity ramps to zero over RAMP_S / 2, then the lowering begins."""
        decay = max(0.0, 1.0 - 2.0 * dt_s / RAMP_S)
        self.velocity = self.velocity * decay
        if np.max(np.abs(self.velocity) / self.limit) < 0.02 or dt_s == 0.0:
            self._begin_lowering()
            return
        q = self.cmd + self.velocity * dt_s
        self.joint_travel_rad += float(np.sum(np.abs(q - self.cmd)))
        self.cmd = q
        self.history.append(q.copy())

    def _begin_lowering(self) -> None:
        self.phase, self.cursor, self.share = LOWERING, float(len(self.history) - 1), 0.0
        seg = np.abs(np.diff(np.array(self.history), axis=0))
        self.cum_s = np.concatenate([[0.0], np.cumsum(np.max(seg / (self.limit * RATE_SHARE), axis=1))])

    def _remaining_s(self) -> float:
        """Time the lowering still needs at the full rate, from the cursor back to the grasp pose."""
        k = int(self.cursor)
        if k + 1 >= len(self.cum_s):
            return float(self.cum_s[-1])
        return float(self.cum_s[k] + (self.cursor - k) * (self.cum_s[k + 1] - self.cum_s[k]))

    def _lower(self, dt_s: float) -> None:
        remaining = self._remaining_s()
        goal = 0.0 if self.held else min(RATE_SHARE, math.sqrt(max(remaining, 0.0) / RAMP_S) + 0.05)
        goal *= min(
            self.measured_speed.pace(safety.LOWER_GOVERN_FROM, safety.LOWER_GOVERN_STOP), self.support.pace()
        )
        brake = self.measured_speed.brake(safety.LOWER_GOVERN_STOP)
        if brake > 0.0 and not self.held:
            # the arm runs on down past GOVERN_STOP: the set point goes back up its own way a
            # little, so the spring takes up the arm's weight sooner than its fall alone would
            self.share = -brake * safety.REVERSE_SHARE
        elif goal > self.share:
            self.share = min(goal, max(self.share, 0.0) + dt_s / RAMP_S)
        else:
            self.share = max(goal, self.share - dt_s / SLOW_S)
        budget = abs(self.share) * self.limit * dt_s  # per joint, this step
        q = self.cmd.copy()
        last = len(self.history) - 1
        while (self.cursor > 0.0) if self.share >= 0.0 else (self.cursor < last):
            # back towards history[k] (lowering), or forward towards it (the brake)
            k = math.ceil(self.cursor) - 1 if self.share >= 0.0 else math.floor(self.cursor) + 1
            target = self.history[k]
            need = np.abs(target - q)
            frac = float(np.min(np.where(need > 1e-12, budget / np.maximum(need, 1e-12), np.inf)))
            if frac >= 1.0:
                budget = budget - need
                q, self.cursor = target.copy(), float(k)
                continue
            q = q + frac * (target - q)
            self.cursor += (k - self.cursor) * frac
            break
        self.joint_travel_rad += float(np.sum(np.abs(q - self.cmd)))
        self.cmd = q
        if self.cursor <= 0.0:
            self.cmd, self.phase = self.history[0].copy(), REST

    def summary(self) -> dict:
        """What identify.json keeps of the motion."""
        return {
            "kind": "active",
            "phase_a_s": self.phase_a_s,
            "l2_phase_a_mm": None if self.l2_phase_a is None else self.l2_phase_a[1],
            "joint_travel_deg": math.degrees(self.joint_travel_rad),
            "gravity_n": {"G1": self.gravity.g1_n, "G2": self.gravity.g2_n},
            "stretches": self.plan_log[-40:],
        }
