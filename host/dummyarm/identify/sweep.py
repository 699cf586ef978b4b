"""`dummyarm identify --3d`: after the sagittal lift, a sideways sweep about the estimated shoulder.

A lift in one plane leaves the shoulder's offset from that plane unobservable: a circle lies on a
family of spheres (estimate.sphere). Abducting the lifted humerus about the estimated shoulder
takes the elbow off that circle, and fit3d (eq. 21 on a sphere) then sees the 3D shoulder and
l_h1. So `SweepMotion` runs the active sagittal motion (`identify.active`) until its stop rule
says l_h1, l_h2 and the shoulder are determined in S; instead of lowering there, it turns the
commanded grasp pose (position and orientation) about the vertical through the estimated shoulder,
towards +y of S (the dummy's lateral side: its abduction, params.toml's range 0..90 deg), up to
`sweep_deg`, each joint increment within the speed limit. `Online3D` runs fit3d in a thread of its
own on the whole path, decimated to FIT3D_SAMPLES, once every FIT3D_EVERY_S of robot time once the
sweep has turned MIN_FIT_SWEEP_DEG: fit3d costs about a second per fit, which a 10 ms FRI cycle
cannot wait for, and the sweep's estimate changes slowly at 2.5 % speed. The run stops on
"determined" once fit3d flags l_h1, l_h2 and the shoulder determined within the stop's targets,
and on "sweep_end" at the sweep's end otherwise. Either way, and on any other stop (force,
workspace, speed, Ctrl-C), the sweep's joints are part of the motion's history, which the
lowering runs back along: the sweep is undone first, then the lift, as today.

Over 300 lines: `SweepMotion` drives the active motion's own commanded state (its history, pace and
measured joints) through the hand-over, the sweep and the stop; `Online3D` is its fit's thread.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass

import numpy as np
from dummyarm.arm.path import GraspPath3D
from dummyarm.errors import DummyarmError
from dummyarm.estimate.dummy_chain import ShoulderChain
from dummyarm.estimate.faults import DEFAULT_GRASP_SLIP_MM
from dummyarm.estimate.result import EstimateResult
from dummyarm.identify import ik, limits
from dummyarm.identify.active import (
    IK_ACCEPT,
    RATE_SHARE,
    SETPOINT_INSET_MM,
    SLOW_S,
    UNREACHABLE_S,
    ActiveMotion,
)
from dummyarm.identify.commander import LIFTING, RAMP_S
from dummyarm.identify.online import Snapshot
from dummyarm.robot import kinematics, lbr_application
from dummyarm.robot.stream import RobotSample
from scipy.spatial.transform import Rotation

SWEEP_DEG = 20.0  # the "what works": a lift, then a sideways sweep of 15-30 deg
MAX_SWEEP_DEG = 30.0
SWEEP_RAMP_S = 2.0  # the sweep's rate ramps in and out over this long (no jolt at the hand-over)
FIT3D_EVERY_S = 1.0
FIT3D_SAMPLES = 600
MIN_FIT_SWEEP_DEG = 3.0
STARVED_RAD_S = math.radians(0.02)  # a sweep slower than this within the speed limits has no reach left


def check_sweep_deg(sweep_deg: float) -> float:
    """The sweep's signed angle (deg: + towards +y of S, the abduction) if it is one, else a
    one-line DummyarmError."""
    if not 0.0 < abs(sweep_deg) <= MAX_SWEEP_DEG:
        raise DummyarmError(
            f"--sweep-deg must be within +-{MAX_SWEEP_DEG:g} deg and not 0 (+: abduction, towards +y of "
            f"S; -: back towards the body, for a subject seated abducted); got {sweep_deg:g}"
        )
    return float(sweep_deg)


class Online3D:
    """The 3D path in S as it grows, and fit3d on it in a thread of its own, at a low rate."""

    def __init__(
        self,
        grasp_slip_mm: float,
        shoulder_motion_mm: float,
        subject: str = "dummy",
        chain: ShoulderChain | None = None,
    ) -> None:
        self.grasp_slip_mm, self.shoulder_motion_mm = grasp_slip_mm, shoulder_motion_mm
        self.subject, self.chain = subject, chain  # fit3d's shoulder model (estimate.dummy_chain)
        self._rows: list[tuple[float, float, float, float, float, float, float]] = []
        self._lock = threading.Lock()
        self._thread: threading.Thread | None = None
        self.result: EstimateResult | None = None  # the latest finished fit
        self.result_at_s: float | None = None  # the path's last time that fit saw
        self.error: str | None = None
        self.fits = 0
        self._last_start_s = -math.inf
        self.last_start_s = -math.inf  # the path's last time the latest started fit sees

    def add(self, t_s: float, xyz_mm: np.ndarray, axis: np.ndarray) -> None:
        self._rows.append((t_s, *map(float, xyz_mm), *map(float, axis)))

    def path(self, max_samples: int | None = None) -> GraspPath3D:
        rows = np.array(self._rows)
        if max_samples is not None and rows.shape[0] > max_samples:
            rows = rows[np.linspace(0, rows.shape[0] - 1, max_samples).round().astype(int)]
        return GraspPath3D(rows[:, 0], rows[:, 1:4], rows[:, 4:7])

    def maybe_start(self, t_s: float, now: bool = False) -> None:
        """Start a fit on the path so far if none runs and FIT3D_EVERY_S has passed since the last
        (`now`: whatever the time since)."""
        if self._thread is not None and self._thread.is_alive():
            return
        if (t_s - self._last_start_s < FIT3D_EVERY_S and not now) or len(self._rows) < 50:
            return
        self._last_start_s = t_s
        path = self.path(FIT3D_SAMPLES)
        self.last_start_s = float(path.t_s[-1])
        self._thread = threading.Thread(target=self._fit, args=(path,), name="identify-fit3d", daemon=True)
        self._thread.start()

    def _fit(self, path: GraspPath3D) -> None:
        try:
            result = self.fit(path)
        except Exception as e:  # reported; the sweep goes on to its end and is lowered
            self.error = f"fit3d failed: {e}"
            return
        with self._lock:
            self.result, self.result_at_s = result, float(path.t_s[-1])
            self.fits += 1

    def fit(self, path: GraspPath3D) -> EstimateResult:
        from dummyarm.estimate.sphere import estimate_fit_3d

        return estimate_fit_3d(
            path,
            grasp_slip_mm=self.grasp_slip_mm,
            shoulder_motion_mm=self.shoulder_motion_mm,
            subject=self.subject,
            chain=self.chain,
        )

    def latest(self) -> EstimateResult | None:
        with self._lock:
            return self.result

    def join(self) -> None:
        if self._thread is not None:
            self._thread.join()


def determined_3d(result: EstimateResult | None, rules: limits.StopRules) -> str | None:
    """The stop's detail when fit3d's l_h1, l_h2 and 3D shoulder are determined within the
    stop's targets, else None."""
    if result is None or not all(result.flags[q].determined for q in ("l1", "l2", "shoulder")):
        return None
    d = result.diagnostics
    h1, h2, sh = d["l1_halfwidth_mm"], d["l2_halfwidth_mm"], d["shoulder_radius_mm"]
    if h1 <= rules.target_mm and h2 <= rules.l2_target_mm and sh <= rules.shoulder_target_mm:
        return f"fit3d: l_h1 +-{h1:.2f} mm, l_h2 +-{h2:.2f} mm, the 3D shoulder within {sh:.2f} mm (95 %)"
    return None


@dataclass
class SweepState:
    started_s: float | None = None  # motion time at the hand-over
    angle_rad: float = 0.0  # the commanded sweep so far
    rate_rad_s: float = 0.0
    pivot_m: np.ndarray | None = None  # a point on the vertical through the estimated shoulder
    base_pose: np.ndarray | None = None  # the commanded grasp pose at the hand-over
    snapshot: Snapshot | None = None  # the sagittal estimate at the hand-over (None: no stretch left)
    pivot_s_mm: tuple[float, float, float] | None = None  # fit3d's shoulder the sweep turns about


class SweepMotion:
    """The active sagittal motion, then the sweep; `Commander`'s interface (step, stop, phase...)."""

    def __init__(
        self,
        inner: ActiveMotion,
        rules: limits.StopRules,
        sweep_deg: float = SWEEP_DEG,
        grasp_slip_mm: float = DEFAULT_GRASP_SLIP_MM,
        shoulder_motion_mm: float = 0.0,
        subject: str = "dummy",
        chain: ShoulderChain | None = None,
    ) -> None:
        self.inner, self.rules = inner, rules
        sweep_deg = check_sweep_deg(sweep_deg)
        self.sweep_rad = math.radians(abs(sweep_deg))  # the angle; `sign` its direction about ẑ
        self.sign = 1.0 if sweep_deg > 0 else -1.0
        self.target_deg = sweep_deg
        self.online = Online3D(grasp_slip_mm, shoulder_motion_mm, subject, chain)
        self.state = SweepState()
        self.frame = inner.frame
        self._axis_tcp = np.asarray(inner.path.frame.forearm_axis, float)
        self._final: EstimateResult | None = None  # fit3d on the whole path, once, at the end
        self._unreachable_s = 0.0  # how long the sweep's next pose has been out of reach
        self._starved_s = 0.0  # how long the robot's posture has allowed under STARVED_RAD_S
        self._pivot_after_s = -math.inf  # the pivot waits for a fit3d of the path up to here
        self.measured_share_peak = 0.0  # the measured joints' fastest share of the limit while sweeping

    # --- Commander's interface, the inner motion's state ------------------------------------------

    @property
    def phase(self) -> str:
        return self.inner.phase

    @property
    def stopped(self) -> object:
        return self.inner.stopped

    @property
    def held(self) -> bool:
        return self.inner.held

    @held.setter
    def held(self, value: bool) -> None:
        self.inner.held = value

    @property
    def done(self) -> bool:
        return self.inner.done

    @property
    def s(self) -> float:
        return self.inner.s

    @property
    def label(self) -> str:
        """The status line's phase: "sweeping" while the sweep runs."""
        return "sweeping" if self.sweeping and self.inner.phase == LIFTING else self.inner.phase

    @property
    def sweeping(self) -> bool:
        return self.state.started_s is not None

    def stop(self, reason: str, detail: str = "") -> None:
        self.inner.stop(reason, detail)

    def observe(self, sample: RobotSample, snap: Snapshot | None, force_base_n: np.ndarray) -> None:
        self.inner.observe(sample, snap, force_base_n)
        # the loop hands over every phase's samples (they pace the lowering); the fit takes the lift's
        if self.inner.phase != LIFTING:
            return
        xyz = (np.asarray(sample.position_m, float) - self.frame.origin_m) @ self.frame.rotation.T * 1e3
        rot = Rotation.from_quat(np.asarray(sample.quaternion_wxyz, float), scalar_first=True)
        axis = self.frame.rotation @ rot.apply(self._axis_tcp)
        self.online.add(self.inner.t_s, xyz, axis / np.linalg.norm(axis))
        if self.sweeping:
            self.measured_share_peak = max(self.measured_share_peak, self.inner.measured_speed.share)
        if self.sweeping and math.degrees(self.state.angle_rad) >= MIN_FIT_SWEEP_DEG:
            self.online.maybe_start(self.inner.t_s)

    def sweep_check(self, snap: Snapshot | None) -> tuple[str, str] | None:
        """The stop rule's "determined" in 3D mode (the loop asks this instead of limits.determined)."""
        if not self.sweeping:
            if self.inner.phase == LIFTING and limits.determined(snap, self.rules):
                self._begin(snap)
            return None
        detail = determined_3d(self.online.latest(), self.rules)
        if detail is not None:
            return "determined", detail
        if self.state.angle_rad >= self.sweep_rad - 1e-9 and self.state.rate_rad_s == 0.0:
            why = self.online.error or "fit3d did not determine l_h1, l_h2 and the 3D shoulder"
            return "sweep_end", f"the sweep reached {math.degrees(self.sweep_rad):g} deg: {why}"
        return None

    def _begin(self, snap: Snapshot | None) -> None:
        """Hand over from the sagittal motion. The sagittal estimate assumes the shoulder in S,
        which an abducted arm's lift leaves: the pivot is fit3d's shoulder on the path so far
        (started here, in its thread; the grasp holds still until it is done)."""
        self.state = SweepState(started_s=self.inner.t_s, snapshot=snap)
        self.online.maybe_start(self.inner.t_s, now=True)
        self._pivot_after_s = self.online.last_start_s

    def _place_pivot(self) -> bool:
        """The pivot from the hand-over's fit3d once it is done; False while it runs."""
        result = self.online.latest()
        if result is None or (self.online.result_at_s or -math.inf) < self._pivot_after_s - 1e-9:
            if self.online.error is not None:
                self.inner.stop("estimator", f"the sweep has no shoulder to turn about: {self.online.error}")
            return False
        sx, sy, sz = result.shoulder_x_mm, result.shoulder_y_mm, result.shoulder_z_mm
        f = self.frame
        self.state.pivot_m = f.origin_m + (sx * f.x_hat + sy * f.rotation[1] + sz * f.z_hat) * 1e-3
        self.state.base_pose = kinematics.tcp_pose(self.inner.cmd, self.inner.tcp)
        self.state.pivot_s_mm = (sx, sy, sz)
        self.inner.plan_log.append(
            f"{self.inner.t_s:.1f} s sweep begins about fit3d's shoulder "
            f"({sx:.0f}, {sy:.0f}, {sz:.0f}) mm in S"
        )
        return True

    def step(self, dt_s: float) -> np.ndarray:
        if not self.sweeping and self.inner.phase == LIFTING:
            q = self.inner.step(dt_s)
            stop = self.inner.stopped
            if stop is None or stop.reason != "planner" or self.inner.phase == LIFTING:
                return q
            # no sagittal stretch is left (an abducted arm's lift, whose estimate in S never
            # settles): the sweep is what can still show the shoulder; it takes over from here
            self.inner.stopped, self.inner.phase = None, LIFTING
            self._begin(None)
            return self.inner.cmd.copy()
        if not self.sweeping or self.inner.phase != LIFTING:
            return self.inner.step(dt_s)
        dt_s = min(max(dt_s, 0.0), 0.1)
        self.inner.t_s += dt_s
        if self.state.pivot_m is None and not self._place_pivot():
            self.inner._advance(self.inner.cmd, dt_s)  # the grasp holds while fit3d runs
            return self.inner.cmd.copy()
        self._sweep(dt_s)
        return self.inner.cmd.copy()

    def _pose(self, angle_rad: float) -> np.ndarray:
        st = self.state
        assert st.base_pose is not None and st.pivot_m is not None
        turn = Rotation.from_rotvec(self.sign * angle_rad * self.frame.z_hat).as_matrix()
        pose = st.base_pose.copy()
        pose[:3, 3] = st.pivot_m + turn @ (st.base_pose[:3, 3] - st.pivot_m)
        pose[:3, :3] = turn @ st.base_pose[:3, :3]
        return pose

    def _sweep(self, dt_s: float) -> None:
        """One step of the sweep: the rate ramps towards what the speed limit allows, and back to
        zero so that it ends at sweep_rad; each joint increment stays within RATE_SHARE."""
        st, inner = self.state, self.inner
        left = self.sweep_rad - st.angle_rad
        if left <= 1e-9:
            st.rate_rad_s = 0.0
            inner._advance(inner.cmd, dt_s)
            return
        # the joint rates per rad of sweep here: the pose's twist about the pivot's vertical
        # through the Jacobian's pseudo-inverse at the last command, and in the robot's measured
        # posture (it follows the Cartesian set point with its own null space, as in the lift)
        st_pose = kinematics.tcp_pose(inner.cmd, inner.tcp)
        axis = self.frame.z_hat
        assert st.pivot_m is not None
        twist = self.sign * np.concatenate([np.cross(axis, st_pose[:3, 3] - st.pivot_m), axis])
        per_rad = np.abs(np.linalg.lstsq(kinematics.jacobian(inner.cmd, inner.tcp), twist, rcond=None)[0])
        if inner.joints_measured is not None:
            measured = kinematics.jacobian(inner.joints_measured, inner.tcp)
            per_rad = np.maximum(per_rad, np.abs(np.linalg.lstsq(measured, twist, rcond=None)[0]))
        top = float(np.min(RATE_SHARE * inner.limit / np.maximum(per_rad, 1e-9)))
        # a posture at the end of the robot's reach (the elbow stretching) cannot carry the sweep
        # on within the speed limits: where that lasts UNREACHABLE_S, the sweep ends there
        self._starved_s = self._starved_s + dt_s if top < STARVED_RAD_S else 0.0
        if self._starved_s >= UNREACHABLE_S:
            self.sweep_rad, st.rate_rad_s = st.angle_rad, 0.0
            inner.plan_log.append(
                f"{inner.t_s:.1f} s the robot's reach ends the sweep at {math.degrees(st.angle_rad):.1f} deg"
            )
            inner._advance(inner.cmd, dt_s)
            return
        # the robot's measured joints pace the sweep as they pace the lift (docs/identify.md, "The
        # measured joints in every phase"): under impedance the spring and the arm move them
        g = inner.measured_speed.pace()
        inner.pace = (
            min(g, inner.pace + dt_s / RAMP_S) if g > inner.pace else max(g, inner.pace - dt_s / SLOW_S)
        )
        top *= inner.pace
        accel = max(top, 1e-9) / SWEEP_RAMP_S
        braking = math.sqrt(2.0 * accel * left)  # the most rate from which it still stops at the end
        st.rate_rad_s = min(top, braking, st.rate_rad_s + accel * dt_s)
        angle = min(self.sweep_rad, st.angle_rad + st.rate_rad_s * dt_s)
        pose = self._pose(angle)
        out_of_s_mm = abs(float((pose[:3, 3] - self.frame.origin_m) @ self.frame.rotation[1])) * 1e3
        if out_of_s_mm > lbr_application.WORKSPACE_Y_SWEEP_MM - SETPOINT_INSET_MM:
            # the application's workspace ends the sweep here: it stops where it is
            self.sweep_rad, st.rate_rad_s = st.angle_rad, 0.0
            inner.plan_log.append(f"{inner.t_s:.1f} s the sweep ends at the workspace's side")
            inner._advance(inner.cmd, dt_s)
            return
        try:
            q = ik.solve(pose, inner.cmd, inner.q_start, inner.tcp, accept=IK_ACCEPT, iterations=2)
        except DummyarmError as e:  # held where it is; a pose out of reach this long ends the sweep
            self._unreachable_s += dt_s
            if self._unreachable_s >= UNREACHABLE_S:
                inner.stop("workspace", f"the sweep leaves the robot's reach: {e}")
            st.rate_rad_s = 0.0
            inner._advance(inner.cmd, dt_s)
            return
        self._unreachable_s = 0.0
        step = q - inner.cmd
        share = float(np.max(np.abs(step) / np.maximum(inner.limit * dt_s * RATE_SHARE, 1e-12)))
        if share > 1.0:  # the linearised rate overshot: this step moves only as far as allowed
            q = inner.cmd + step / share
            angle = st.angle_rad + (angle - st.angle_rad) / share
        st.angle_rad = angle
        if self.sweep_rad - angle <= 1e-9:
            st.rate_rad_s = 0.0
        inner._advance(q, dt_s)

    def final(self) -> EstimateResult | None:
        """fit3d on the whole path at the stop (synchronous: the arm is braking and lowering)."""
        self.online.join()
        try:
            return self.online.fit(self.online.path())
        except DummyarmError as e:
            self.online.error = f"fit3d at the stop failed: {e}"
            return None

    def summary(self) -> dict:
        out = self.inner.summary()
        st = self.state
        if self._final is None and self.online._rows:
            self._final = self.final()
        out["sweep"] = {
            "target_deg": self.target_deg,
            "started_s": st.started_s,
            "commanded_deg": self.sign * math.degrees(st.angle_rad),
            "pivot_s_mm": None if st.pivot_s_mm is None else list(st.pivot_s_mm),
            "handed_over_on": None
            if st.started_s is None
            else ("determined in S" if st.snapshot else "planner"),
            "fit3d_runs": self.online.fits,
            "peak_joint_speed_share": self.measured_share_peak,
            "fit3d_error": self.online.error,
            "estimate_3d": None if self._final is None else self._final.to_json(),
        }
        return out
