"""`dummyarm identify --twin`: the identification against the twin, in one command, on the real wires.

The twin plays the Sunrise application identify expects (docs/identify.md): the robot holds the
grasp pose in Cartesian impedance and applies the client's joint-position overlay. Its
interpolator position is the held grasp joints; a commanded joint position becomes the impedance
set point FK(q) once the controller's own speed limit (2.5 % of each joint's maximum) lets the
set point get there; FRI's externalTorque carries the joint torques the grasp's weld exerts on the
robot. The host side is exactly the bench's: `FriStream(commanding=True)` over UDP, the dummy on a
pty, `identify.loop.identify`.

Lock-step: the simulation clock is the host clock (as in `twin run`) and after each FRI message
the simulation also waits until the loop has handled it, so the run is as fast as the host's
loop allows and a slow estimate never lets the arm move on uncommanded.

The dummy sits where the LBR iiwa 7 reaches the whole eq. 3 line within its joint limits
(`SHOULDER_XY_M`): at `twin run`'s place the line leaves the robot's wrist range (A6) at about
60 % of its length, a joint-position overlay cannot command what the robot cannot reach, and
with the line cut there the elbow never lifts.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from dummyarm import params as hw
from dummyarm.capture.record import CaptureConfig, prepare_out_dir
from dummyarm.errors import DummyarmError
from dummyarm.identify.loop import IdentifyConfig, identify
from dummyarm.identify.result import Outcome
from dummyarm.robot import kinematics
from dummyarm.robot.lbr_application import SPEED_FRACTION
from dummyarm.twin import lbr
from dummyarm.twin.bench import BenchOptions, EmulatedBench, _wait_until
from dummyarm.twin.controller import Setpoint
from dummyarm.twin.patient import FLEXION, ActivePatient
from dummyarm.twin.sim import SETTLE_S, Twin

SHOULDER_XY_M = (0.05, -0.60)
READY_TIMEOUT_S = 30.0  # simulated time the application waits for the client to answer well
MAX_SESSION_S = 900.0  # simulated time after which the application ends the session anyway
HOST_TIMEOUT_S = 30.0  # wall time the simulation waits for the host's loop (planning, a full fit)


@dataclass
class TwinConfig:
    l1_mm: float = 300.0
    l2_mm: float = 200.0
    bench: BenchOptions = field(default_factory=BenchOptions)
    speed_fraction: float = SPEED_FRACTION  # the robot's own limit (the host's line obeys its own too)
    patient: ActivePatient | None = None


class HoldBench(EmulatedBench):
    """The emulated bench as a Sunrise application holding the grasp under a joint overlay."""

    fri_commanding = True

    def __init__(self, twin: Twin, options: BenchOptions, speed_fraction: float) -> None:
        self.hold_q = twin.robot_q  # the interpolator's position: the grasp, held
        self.setpoint_q = self.hold_q.copy()
        self.rate_limit = speed_fraction * np.asarray(lbr.MAX_SPEED_RAD_S)
        self.host_seq = -1  # sequenceCounter the host loop has handled
        self.host_gone = threading.Event()
        super().__init__(twin, options, lockstep=True)
        # the simulation pauses while the host fits; that is not a silent controller
        self.robot.inner.silence_timeout_s = HOST_TIMEOUT_S

    def _joint_state(self) -> Any:
        from dummyarm.robot.fri.emulator import JointState

        q = self.encoders.measure(self.twin.robot_q)
        self.last_ipo_rad = self.hold_q
        return JointState(
            position_rad=q,
            torque_nm=self.twin.data.ctrl.copy(),
            timestamp_ns=self.now_ns(),
            ipo_position_rad=self.hold_q,
            # the constraint forces on the robot's joints: the grasp weld's pull, J^T f
            external_torque_nm=self.twin.data.qfrc_constraint[: len(lbr.JOINTS)].copy(),
        )

    def follow_command(self, dt_s: float) -> None:
        """Move the set point towards the client's command within the robot's speed limit."""
        from dummyarm.robot.fri.emulator import SessionState

        target = self.hold_q
        if self.fri.session_state == SessionState.COMMANDING_ACTIVE and self.commanded_q is not None:
            target = self.commanded_q
        # one scale for every joint, so a set point that lags the command catches up along the
        # joint-space chord instead of each joint on its own
        step = target - self.setpoint_q
        over = float(np.max(np.abs(step) / (self.rate_limit * dt_s)))
        if over > 1.0:
            step = step / over
        if np.any(step):
            self.setpoint_q = self.setpoint_q + step
            pose = kinematics.tcp_pose(self.setpoint_q)
            self.twin.hold = Setpoint(pose[:3, 3].copy(), pose[:3, :3].copy())

    def _step_robot(self) -> None:
        super()._step_robot()
        sent = self.fri.stats["sent"] - 1  # the emulator's sequenceCounter starts at 0
        if not self.host_gone.is_set():
            _wait_until(lambda: self.host_seq >= sent or self.host_gone.is_set(), HOST_TIMEOUT_S)


def _application(bench: HoldBench, twin: Twin, patient: ActivePatient | None, errors: list) -> None:
    """The robot side: open the session, hold, start the overlay once the client answers well."""
    from dummyarm.robot.fri.emulator import SessionState

    fri = bench.fri
    lift_start: list[float] = []
    names = [j.name for j in twin.params.joints]
    flexion = [int(twin.dummy_dof[names.index(n)]) for n in FLEXION]

    def each(t: Twin) -> None:
        if patient is not None:
            t_lift = t.time_s - lift_start[0] if lift_start else None
            t.data.qfrc_applied[flexion] = patient.flexion_torque_nm(t_lift)
        bench.follow_command(t.model.opt.timestep)
        bench.step(t)
        if not lift_start and fri.session_state == SessionState.COMMANDING_ACTIVE:
            lift_start.append(t.time_s)

    try:
        twin.advance(SETTLE_S, each)
        waited = 0.0
        while fri.session_state != SessionState.MONITORING_READY and not bench.host_gone.is_set():
            twin.advance(0.01, each)
            waited += 0.01
            if waited > READY_TIMEOUT_S:
                raise DummyarmError("the host never answered FRI well enough to start commanding")
        fri.start_commanding()
        while not bench.host_gone.is_set() and twin.time_s < MAX_SESSION_S:
            twin.advance(0.01, each)
        fri.stop_commanding()
        fri.close_session()
    except BaseException as e:  # reported by the caller
        errors.append(e)


def run_twin(
    cfg: TwinConfig, out_dir: str | Path, icfg: IdentifyConfig, stop: threading.Event, force: bool = False
) -> tuple[Outcome, dict[str, Any]]:
    """Identify the twin's arm of `cfg`'s lengths; returns the outcome and the twin's truth at the stop."""
    params = hw.load().with_lengths(cfg.l1_mm, cfg.l2_mm)
    out = prepare_out_dir(out_dir, force)
    twin = Twin(params, speed_fraction=cfg.speed_fraction, shoulder_xy_m=SHOULDER_XY_M)
    bench = HoldBench(twin, cfg.bench, cfg.speed_fraction)
    with bench:
        robot = bench.robot  # the commanding FriStream, re-stamped on the simulation clock
        truth: dict[str, Any] = {"l1_mm": cfg.l1_mm, "l2_mm": cfg.l2_mm, "max_q_deg": None}
        peak = {"q1": -np.inf, "q2": -np.inf}

        def processed(seq: int) -> None:
            bench.host_seq = seq
            q = np.degrees(twin.dummy_q)
            peak["q1"] = max(peak["q1"], q[2])
            peak["q2"] = max(peak["q2"], q[3])

        icfg.on_processed = processed
        icfg.fit_period_s, icfg.fit_share = 0.25, float("inf")  # the simulation waits for the fits
        icfg.capture = CaptureConfig(
            params=params,
            robot_config={"link": "fri", "tcp_m": list(icfg.tcp.offset_m), "twin": True, "commanding": True},
            extra_meta={
                "twin": {
                    "l1_mm": cfg.l1_mm,
                    "l2_mm": cfg.l2_mm,
                    "seed": cfg.bench.seed,
                    "shoulder_xy_m": list(SHOULDER_XY_M),
                    "active_patient": None if cfg.patient is None else cfg.patient.describe(),
                }
            },
            write_rrd=icfg.capture.write_rrd,
            view=icfg.capture.view,
        )
        errors: list[BaseException] = []
        app = threading.Thread(
            target=_application, args=(bench, twin, cfg.patient, errors), name="twin-app", daemon=True
        )
        app.start()
        try:
            outcome = identify(robot, bench.dummy, out, icfg, stop)
        finally:
            bench.host_gone.set()
            app.join(timeout=30.0)
        if errors:
            raise errors[0]
        truth["shoulder_flexion_max_deg"] = peak["q1"]
        truth["elbow_flexion_max_deg"] = peak["q2"]
        truth["robot_rest_error_rad"] = float(np.max(np.abs(twin.robot_q - bench.hold_q)))
    return outcome, truth
