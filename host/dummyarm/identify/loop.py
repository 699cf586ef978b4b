"""The identification loop: lift over FRI, estimate every sample, stop once determined, lower.

`identify()` takes an opened commanding FRI stream (`FriStream(commanding=True)`, possibly
wrapped by the twin) and the dummy's link, and records both with `dummyarm.capture.record`
exactly as `capture` does. The robot stream is handed to record() through `_Tee`, which passes
every pose together with its FRI message to this loop as well. Per robot sample the loop judges
the message (`robot.fri.judge`: counter, stamp, session transition; a refused one changes
nothing), tracks the session, feeds the grasp pose in S to the online estimator, checks the stop
rules (`limits`), advances the motion (`commander`) and writes its target, bounded by the speed
limit for the time since the last step (`safety`), to the reply process. A message taken late (a
backlog after a stall) is only judged: the loop catches up with the newest, and the motion
resumes from its last command. An estimator or motion that fails is a stop: the arm is lowered.

Why one file of over 300 lines: `_Loop.handle` is the order in which every message is checked
before the arm may move (judge, session, estimate, stop rules, motion, speed bound, reply), and
its state (the session, the last step's controller time, the stop) is shared by every step of it;
split across modules, that order would no longer be read in one place. What does not need that
state lives beside it (`limits`, `safety`, `commander`, `active`, `recording`, `online`).
"""

from __future__ import annotations

import collections
import dataclasses
import logging
import math
import queue
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from dummyarm import clock
from dummyarm.arm.frame import DEFAULT_FOREARM_AXIS, grasp_point, points_in_plane
from dummyarm.capture.record import CaptureConfig, CaptureResult, record
from dummyarm.errors import DummyarmError
from dummyarm.estimate.faults import DEFAULT_GRASP_SLIP_MM
from dummyarm.estimate.result import EstimateResult
from dummyarm.identify import limits, safety
from dummyarm.identify.commander import LIFTING, LOWERING, STOPPING, Commander
from dummyarm.identify.online import OnlineFit, Snapshot
from dummyarm.identify.path import LiftPath, plan
from dummyarm.identify.recording import CommandTap, LoopRecorder
from dummyarm.identify.result import Outcome
from dummyarm.robot import kinematics, lbr_application
from dummyarm.robot.fri import fri_pb2
from dummyarm.robot.fri.judge import FriJudge
from dummyarm.robot.fri.messages import Quality, SessionState, quality_name, state_name
from dummyarm.robot.kinematics import TcpTransform
from dummyarm.robot.stream import RobotSample, RobotStream, WrappedRobotStream
from dummyarm.stream import RawRecord

log = logging.getLogger(__name__)

REST_HOLD_S = 0.5  # the arm rests this long after lowering before the session ends
# ... and until the robot's measured joints have moved no more than this over the last REST_HOLD_S:
# the command reaches rest before the dummy does (a damped hand settles for seconds after it)
REST_STILL_RAD = 0.002
REST_SETTLE_MAX_S = 20.0  # at most this long after lowering; a dummy still moving then is reported
RECORD_FINISH_S = 600.0  # after the first 30 s, how much longer the recording may take to finish
REPLAN_TOLERANCE_RAD = 1e-3  # the robot's held position moved: plan the line again
COMMANDING = (SessionState.COMMANDING_WAIT, SessionState.COMMANDING_ACTIVE)


class RestWatch:
    """Whether the arm has come to rest after the lowering: the robot's measured joints still.

    The robot's command reaches its rest pose while the dummy may still move (its damped hand
    creeps back for seconds), and the compliant robot moves with it; a session ended then is not
    at rest. `settle_s` is how long after the lowering the joints came to rest, or None.
    """

    def __init__(self) -> None:
        self._window: collections.deque[tuple[int, np.ndarray]] = collections.deque()
        self.settle_s: float | None = None

    def sample(self, t_ns: int, joints_rad: np.ndarray) -> None:
        self._window.append((t_ns, np.asarray(joints_rad, float)))
        while t_ns - self._window[0][0] > REST_HOLD_S * 1e9:
            self._window.popleft()

    def ended(self, resting_s: float) -> bool:
        """The session may end: the joints are still over REST_HOLD_S, or REST_SETTLE_MAX_S passed."""
        if resting_s < REST_HOLD_S or not self._window:
            return False
        span_s = (self._window[-1][0] - self._window[0][0]) / 1e9
        joints = np.array([q for _, q in self._window])
        if span_s >= 0.9 * REST_HOLD_S and np.ptp(joints, axis=0).max() <= REST_STILL_RAD:
            if self.settle_s is None:
                self.settle_s = resting_s
            return True
        if resting_s >= REST_SETTLE_MAX_S:
            log.warning(
                "the arm was still moving %.0f s after the lowering (the robot's joints moved %.2f deg "
                "in the last %.1f s); the session ends with the robot holding the grasp at rest",
                REST_SETTLE_MAX_S,
                np.degrees(np.ptp(joints, axis=0).max()),
                REST_HOLD_S,
            )
            return True
        return False


@dataclass
class IdentifyConfig:
    rules: limits.StopRules = field(default_factory=limits.StopRules)
    speed_fraction: float = lbr_application.SPEED_FRACTION
    tcp: TcpTransform = field(default_factory=TcpTransform)
    forearm_axis: tuple[float, float, float] = DEFAULT_FOREARM_AXIS
    capture: CaptureConfig = field(default_factory=CaptureConfig)
    wait_s: float = 60.0  # how long to wait for the robot application to start commanding
    silence_s: float = 2.0  # no robot sample for this long while commanding: the link is lost
    on_processed: Callable[[int], None] | None = None  # the twin's lock-step: sequenceCounter handled
    on_status: Callable[[dict[str, Any]], None] | None = None
    view_mode: Any = None  # None, "spawn", "serve" or a capture.live.LiveViewer
    view_rrd: bool = True  # write identify.rrd
    view: Any = None  # the IdentifyView while a run is on
    grasp_slip_mm: float = DEFAULT_GRASP_SLIP_MM  # the slip the estimate's intervals allow for
    motion: str = "active"  # "active" (identify.active) or "paper" (eq. 3's line, identify.commander)
    # a person's allowances (`--subject person`, estimate.online_person); 0: the dummy's
    shoulder_motion_mm: float = 0.0
    tissue_mm: float = 0.0
    subject: str = "dummy"  # whose shoulder `--3d`'s fit3d models (estimate.sphere)
    sweep_deg: float | None = None  # `--3d`: the sideways sweep after the lift (identify.sweep)


class _Tee(WrappedRobotStream):
    """The robot stream record() reads; every pose also goes to the loop with its FRI message."""

    def __init__(self, inner: RobotStream, out: queue.SimpleQueue) -> None:
        super().__init__(inner, owns_inner=False)  # the inner stream belongs to the caller
        self._out = out
        self._last: bytes | None = None

    def _raw(self, r: RawRecord) -> None:
        self._last = r.data if r.ok else None
        self._tap(r)

    def _recv_internal(self, timeout: float | None) -> RobotSample | None:
        sample = self.inner.recv(timeout)
        if sample is not None and self._last is not None:
            self._out.put((sample, self._last))
        return sample


class _Loop:
    """The loop's state between samples."""

    def __init__(self, robot: Any, cfg: IdentifyConfig, recorder: LoopRecorder | None = None) -> None:
        self.robot, self.cfg, self.rules = CommandTap(robot), cfg, cfg.rules
        self.recorder = recorder
        self.path: LiftPath | None = None
        self.commander: Commander | None = None
        self.fit = OnlineFit(cfg.grasp_slip_mm, cfg.shoulder_motion_mm, cfg.tissue_mm)
        self.snapshot: Snapshot | None = None
        self.estimate: EstimateResult | None = None  # the batch fit at the stop
        self.speed: limits.SpeedWatch | None = None
        # the measured joints after the stop: no rule (a stop is already lowering), but their
        # peak is reported, since the robot's own speed monitor watches every phase
        self.after_stop_speed: limits.SpeedWatch | None = None
        self.state = SessionState.IDLE
        self.quality = Quality.POOR
        self.t_lift0_ns: int | None = None
        self.t_last_step_ns: int | None = None  # controller time of the motion's last step
        self.judge = FriJudge()
        self.bound: safety.SpeedBound | None = None
        self.stale = 0  # messages taken too late to move the robot on (a backlog)
        self.fit_failed: str | None = None
        self.host_stalls: list[safety.HostStall] = []
        self.psi_prev: float | None = None
        self.psi0: float | None = None
        self.psi_at_stop: float | None = None
        self.peak_force_n = 0.0
        self.force_watch = limits.ForceWatch(cfg.rules.max_force_n)
        self.force_at_stop_n: float | None = None
        self.lowered = False
        self.rest = RestWatch()
        self.t_stop_ns: int | None = None
        self.t_rest_ns: int | None = None

    # --- one sample ------------------------------------------------------------------------------

    def handle(self, sample: RobotSample, data: bytes) -> None:
        msg = fri_pb2.FRIMonitoringMessage.FromString(data)
        try:
            if self.judge.judge(msg, sample.t_host_ns) is None:
                self._accepted(sample, msg)
        finally:
            if self.cfg.on_processed is not None:
                self.cfg.on_processed(msg.header.sequenceCounter)

    def _accepted(self, sample: RobotSample, msg: fri_pb2.FRIMonitoringMessage) -> None:
        info = msg.connectionInfo
        self.state, self.quality = info.sessionState, info.quality
        if not safety.is_fresh(clock.now_ns(), sample.t_host_ns):
            # A backlog (the host stalled, or cannot keep up): skipped at the cost of the judge,
            # so the loop reaches the newest message, which it acts on, instead of falling further
            # behind. The motion resumes from its last command; the estimate has fewer samples.
            self.stale += 1
            return
        ipo = np.array(msg.ipoData.jointPosition.value, float)
        if self.commander is None:
            self._before_lift(ipo, sample)
        if self.commander is not None:
            self._during_lift(sample, msg)
        if self.recorder is not None:
            self.recorder.after_sample(sample.t_host_ns, self.robot, self.snapshot, self.commander)

    def _before_lift(self, ipo: np.ndarray, sample: RobotSample) -> None:
        start = ipo if ipo.shape == (7,) else sample.joints_rad
        if self.path is None or np.max(np.abs(self.path.joints_rad[0] - start)) > REPLAN_TOLERANCE_RAD:
            self.path = plan(start, self.cfg.tcp, self.cfg.forearm_axis, self.cfg.speed_fraction)
        if self.state in COMMANDING:
            self.robot.command_joints(self.path.joints_rad[0])
        if self.state == SessionState.COMMANDING_ACTIVE:
            self.commander = make_motion(self.cfg, self.path)
            self.speed = limits.SpeedWatch(self.path.speed_limit_rad_s, self.rules.speed_factor)
            self.after_stop_speed = limits.SpeedWatch(self.path.speed_limit_rad_s, self.rules.speed_factor)
            self.bound = safety.SpeedBound(self.path.speed_limit_rad_s)
            self.bound.start(self.path.joints_rad[0])
            self.t_lift0_ns = self.t_last_step_ns = sample.t_robot_ns

    def _during_lift(self, sample: RobotSample, msg: fri_pb2.FRIMonitoringMessage) -> None:
        cmd = self.commander
        assert cmd is not None and self.path is not None and self.speed is not None
        t_ns = sample.t_robot_ns
        t_s = (t_ns - self.t_lift0_ns) * 1e-9
        xyz = points_in_plane(self.path.frame, sample.position_m[None, :])[0]
        x, z, psi = grasp_point(self.path.frame, sample.position_m, sample.quaternion_wxyz)
        if self.psi_prev is not None:  # one sample at a time: unwrap against the last one
            psi += 2 * math.pi * round((self.psi_prev - psi) / (2 * math.pi))
        self.psi_prev = psi
        if self.psi0 is None:
            self.psi0 = psi
        tau = np.array(msg.monitorData.externalTorque.value, float)
        force_vec = (
            limits.grasp_force_n(sample.joints_rad, tau, self.cfg.tcp) if tau.shape == (7,) else np.zeros(3)
        )
        force = float(np.linalg.norm(force_vec))
        self.peak_force_n = max(self.peak_force_n, force)
        self.force_watch.update(t_s, cmd.phase, force)
        # lowering into the force would press harder: hold; lowering with it (an arm pushing down)
        # relieves it: go on
        cmd.held = (
            cmd.phase != LIFTING
            and self.force_watch.over
            and limits.pushes_into(force_vec, -_line_tangent(self.path, cmd.s))
        )
        if cmd.held:
            self.force_watch.excursions[-1].held = True
        if cmd.phase == LIFTING:
            new = self._fit(t_s, x, z, psi)
            if new is not None:
                self.snapshot = new
                if self.cfg.view is not None:
                    self.cfg.view.estimate(new, self.path.frame, self.rules.target_mm)
        # the active motion plans from these while lifting, and paces every phase by the measured joints
        cmd.observe(sample, self.snapshot, force_vec)
        if cmd.phase == LIFTING:
            reason = self._check(force, xyz, t_s, sample.joints_rad, sample.position_m)
            if reason is not None:
                cmd.stop(*reason)
                self.t_stop_ns, self.psi_at_stop, self.force_at_stop_n = t_ns, psi, force
                self._final_estimate()
        elif self.state != SessionState.COMMANDING_ACTIVE and cmd.phase in (STOPPING, LOWERING):
            raise _SessionLost(self._session_lost() or "")
        elif self.after_stop_speed is not None and sample.joints_rad is not None:
            self.after_stop_speed.check(t_s, sample.joints_rad)
        if self.state != SessionState.COMMANDING_ACTIVE:
            return  # the robot no longer listens: nothing to command
        dt_s = safety.step_dt_s(t_ns, self.t_last_step_ns, self.judge.send_period_ms)
        self.t_last_step_ns = t_ns
        q = self.bound.bound(self._step(cmd, dt_s), dt_s)
        if cmd.stopped is not None and self.t_stop_ns is None:  # the line's end stops from within
            self.t_stop_ns, self.psi_at_stop, self.force_at_stop_n = t_ns, psi, force
            self._final_estimate()
        self.robot.command_joints(q)
        if self.cfg.view is not None:
            self.cfg.view.sample(t_s, sample.t_host_ns, x, z, force, cmd.phase, cmd.stopped, psi)
        if cmd.done and self.t_rest_ns is None:
            self.t_rest_ns, self.lowered = t_ns, True
        if self.t_rest_ns is not None:
            self.rest.sample(t_ns, sample.joints_rad)
        if self.cfg.on_status is not None:
            self.cfg.on_status(self.status(t_s, force))

    def _fit(self, t_s: float, x: float, z: float, psi: float) -> Snapshot | None:
        """The online estimate's update; its failure stops the lift (and the arm is lowered)."""
        if self.fit_failed is not None:
            return None
        try:
            return self.fit.update(t_s, x, z, psi)
        except Exception as e:  # any failure of the estimator on a sample: a stop, never an exit
            self.fit_failed = f"the online estimator failed at {t_s:.2f} s: {e}"
            log.error("%s; stopping and lowering the arm", self.fit_failed)
            assert self.commander is not None
            self.commander.stop("estimator", self.fit_failed)
            return None

    def _step(self, cmd: Commander, dt_s: float) -> np.ndarray:
        """The motion's target; a motion that fails holds the last command (the robot stays put)."""
        try:
            return cmd.step(dt_s)
        except Exception as e:
            log.error("the motion failed (%s); holding the last command", e)
            cmd.stop("motion", f"the motion failed: {e}")
            assert self.bound is not None and self.bound.last_rad is not None
            return self.bound.last_rad

    def _session_lost(self) -> str | None:
        if self.state != SessionState.COMMANDING_ACTIVE:
            return f"the FRI session left COMMANDING_ACTIVE (now {state_name(self.state)})"
        if self.quality < Quality.GOOD:
            return f"FRI connection quality fell to {quality_name(self.quality)}"
        return None

    def _lead_m(self, position_m: np.ndarray) -> float | None:
        """How far the commanded pose is ahead of the measured grasp (m): the spring's stretch."""
        if self.bound is None or self.bound.last_rad is None:
            return None
        commanded = kinematics.tcp_pose(self.bound.last_rad, self.cfg.tcp)[:3, 3]
        return float(np.linalg.norm(commanded - position_m))

    def _check(
        self, force_n: float, xyz_s_mm: np.ndarray, t_s: float, joints: np.ndarray, position_m: np.ndarray
    ) -> tuple[str, str] | None:
        rules = self.rules
        if force_n > rules.max_force_n:
            return "force", f"{force_n:.1f} N at the grasp (limit {rules.max_force_n:g} N)"
        detail = limits.joint_range_violation(self.snapshot, rules)
        if detail:
            return "joint_range", detail
        detail = limits.workspace_violation(xyz_s_mm, self.path.offset_s_mm, rules)
        if detail:
            return "workspace", detail
        detail = self.speed.check(t_s, joints, self._lead_m(position_m))
        if detail:
            return "speed", detail
        detail = self._session_lost()
        if detail:
            return "session", detail
        sweep_check = getattr(self.commander, "sweep_check", None)
        if sweep_check is not None:  # --3d: the sweep decides when the 3D estimate is determined
            return sweep_check(self.snapshot)
        if limits.determined(self.snapshot, rules):
            half = self.snapshot.l1_halfwidth_mm
            return "determined", f"l_h1 95 % half-width {half:.2f} mm <= {rules.target_mm:g} mm"
        return None

    def _final_estimate(self) -> None:
        try:
            self.estimate = self.fit.final()
        except Exception as e:  # reported in identify.json; the lowering goes on
            self.fit_failed = self.fit_failed or f"the fit at the stop failed: {e}"
            log.error("%s", self.fit_failed)

    def status(self, t_s: float, force_n: float) -> dict[str, Any]:
        snap, cmd = self.snapshot, self.commander
        return {
            "t_s": t_s,
            "phase": getattr(cmd, "label", cmd.phase) if cmd else "waiting",  # the sweep's own label
            "lift_deg": self.path.lift_deg(cmd.s) if cmd and self.path else 0.0,
            "l1_mm": None if snap is None else snap.l1_mm,
            "l1_halfwidth_mm": None if snap is None else snap.l1_halfwidth_mm,
            "l1_determined": snap is not None and snap.flagged_determined,
            "l2_mm": None if snap is None else snap.l2_mm,
            "l2_halfwidth_mm": None if snap is None else snap.l2_halfwidth_mm,
            "force_n": force_n,
        }


def make_motion(cfg: IdentifyConfig, path: LiftPath) -> Any:
    """The motion `cfg.motion` names, from the grasp pose the line was planned at."""
    if cfg.motion == "paper":
        return Commander(path)
    from dummyarm.identify.active import ActiveMotion

    motion = ActiveMotion(path, cfg.rules, cfg.tcp, cfg.grasp_slip_mm)
    if cfg.sweep_deg is None:
        return motion
    from dummyarm.estimate.dummy_chain import dummy_chain
    from dummyarm.identify.sweep import SweepMotion

    chain = dummy_chain(str(cfg.capture.params.source)) if cfg.subject == "dummy" else None
    return SweepMotion(
        motion, cfg.rules, cfg.sweep_deg, cfg.grasp_slip_mm, cfg.shoulder_motion_mm, cfg.subject, chain
    )


def _line_tangent(path: LiftPath, s: float) -> np.ndarray:
    """The grasp's direction of travel along the line at s, lifting (base frame, unnormalised)."""
    k = min(int(min(max(s, 0.0), 1.0) * (len(path.s) - 1)), len(path.s) - 2)
    return path.tcp_m[k + 1] - path.tcp_m[k]


class _SessionLost(DummyarmError):
    pass


def identify(
    robot: Any, dummy: Any | None, out_dir: Path, cfg: IdentifyConfig, stop: threading.Event
) -> Outcome:
    """Run one identification; `stop` set by the operator (Ctrl-C) stops and lowers.

    `robot` is a commanding FRI stream (it has `command_joints`); both streams stay open. The
    estimate uses the robot's path alone; `dummy` (its link, or None) is only recorded beside it,
    as the ground truth.
    """
    items: queue.SimpleQueue = queue.SimpleQueue()
    tee = _Tee(robot, items)
    record_stop = threading.Event()
    captured: dict[str, Any] = {}
    inbox: queue.SimpleQueue = queue.SimpleQueue()  # commands, estimate, events: to the record
    shared = cfg.capture.rerun
    if cfg.view_mode or cfg.view_rrd:
        from dummyarm.identify.view import IdentifyView

        path = out_dir / "identify.rrd" if cfg.view_rrd else None
        cfg.view = IdentifyView(path, cfg.view_mode, cfg.rules.max_force_n)
        shared = cfg.view.shared()  # session.rrd: the same recording, viewer and layout
    # made after the view: session.rrd must get its recording id (else two recordings, and the
    # viewer shows identify's alone, without the dummy's arm)
    capture_cfg = dataclasses.replace(cfg.capture, inbox=inbox, rerun=shared)

    def capture() -> None:
        try:
            captured["result"] = record(dummy, tee, out_dir, capture_cfg, stop=record_stop)
        except BaseException as e:  # reported by the caller once the arm is down
            captured["error"] = e
            stop.set()

    thread = threading.Thread(target=capture, name="identify-capture", daemon=True)
    thread.start()
    loop = _Loop(robot, cfg, LoopRecorder(inbox, cfg.rules))
    problem: str | None = None
    wall0 = time.monotonic()
    last_sample = time.monotonic()
    stalls = safety.StallWatch()
    loop.host_stalls = stalls.stalls
    try:
        while True:
            try:
                sample, data = items.get(timeout=0.1)
            except queue.Empty:
                sample = None
            stall = stalls.tick()
            if stall is not None:  # this process did not run: the robot was not silent meanwhile
                log.warning(
                    "the host stalled for %.1f s (identify took no FRI message meanwhile; the robot "
                    "held the last command); the motion resumes from there",
                    stall.duration_s,
                )
                last_sample = time.monotonic()
            if sample is None:
                if "error" in captured:
                    problem = f"recording failed: {captured['error']}"
                    break
                idle = time.monotonic() - last_sample
                if loop.commander is None and time.monotonic() - wall0 > cfg.wait_s:
                    problem = f"the robot application did not start commanding within {cfg.wait_s:g} s"
                    break
                if loop.commander is not None and idle > cfg.silence_s:
                    problem = f"no FRI message for {idle:.1f} s: the robot link is lost"
                    break
                continue
            last_sample = time.monotonic()
            if stop.is_set() and loop.commander is not None:
                if loop.commander.stopped is None:
                    loop.recorder.operator_stop(sample.t_host_ns)
                loop.commander.stop("operator", "stopped by the operator (Ctrl-C or SIGTERM)")
                if loop.t_stop_ns is None:
                    loop.t_stop_ns, loop.psi_at_stop = sample.t_robot_ns, loop.psi_prev
                    loop._final_estimate()
            elif stop.is_set():
                problem = "stopped by the operator before the lift began"
                break
            try:
                loop.handle(sample, data)
            except _SessionLost as e:
                problem = f"{e}; the arm could not be lowered: the robot holds its last commanded position"
                break
            last_sample = time.monotonic()  # a long full fit is not a silent robot
            if loop.t_rest_ns is not None and loop.rest.ended((sample.t_robot_ns - loop.t_rest_ns) * 1e-9):
                break
    finally:
        record_stop.set()
        thread.join(timeout=30.0)
        if thread.is_alive():  # a loaded machine writing a long backlog: the arm is already down
            log.warning("identify: still writing the session (a backlog to record); waiting for it")
            thread.join(timeout=RECORD_FINISH_S)
        if cfg.view is not None:
            cfg.view.close()
            cfg.view = None
    if "error" in captured:
        raise DummyarmError(f"identify: {captured['error']}")
    if "result" not in captured:
        raise DummyarmError(
            f"identify: the recording did not finish within {RECORD_FINISH_S + 30:g} s; "
            f"{out_dir} keeps what was flushed"
        )
    capture_result: CaptureResult = captured["result"]
    return Outcome.of(loop, cfg, out_dir, problem, capture_result)
