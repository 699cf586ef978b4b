"""`dummyarm identify --twin`: the identification against the twin, in one command, on the real wires.

The twin runs `dummyarm.identify` (identify knows nothing of the twin): `dummyarm.twin.cli` hands
`run_from_cli` to the identify command as its --twin runner.

The twin plays the Sunrise application identify expects (docs/identify.md), with the same
`dummyarm.twin.hold.HoldApplication` `twin serve --motion hold` runs: the grasp held in Cartesian
impedance under the client's joint-position overlay, the commanded joints' pose FK(q) as the set
point within the robot's speed limit, FRI's externalTorque from the grasp's weld, the active
patient. The application's own force end is off here: the host judges force (`--max-force`) and
must still lower the arm after its stop, which a controller that had ended the hold would refuse.
The host side is exactly the bench's: `FriStream(commanding=True)` over UDP, the dummy on a pty,
`identify.loop.identify`.

Lock-step: the simulation clock is the host clock (as in `twin run`) and after each FRI message
the simulation also waits until the loop has handled it, so the run is as fast as the host's
loop allows and a slow estimate never lets the arm move on uncommanded.

The dummy sits where the LBR iiwa 7 reaches the whole eq. 3 line within its joint limits
(`SHOULDER_XY_M`): at `twin run`'s place the line leaves the robot's wrist range (A6) at about
60 % of its length, a joint-position overlay cannot command what the robot cannot reach, and
with the line cut there the elbow never lifts.
"""

from __future__ import annotations

import contextlib
import json
import sys
import threading
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from dummyarm import params as hw
from dummyarm.arm.frame import SagittalFrame, points_in_plane
from dummyarm.capture.record import CaptureConfig, prepare_out_dir
from dummyarm.errors import DummyarmError
from dummyarm.identify.loop import IdentifyConfig, identify
from dummyarm.identify.result import Outcome
from dummyarm.identify.sweep import SWEEP_DEG
from dummyarm.robot import lbr_application
from dummyarm.robot.lbr_application import SPEED_FRACTION
from dummyarm.twin.bench import BenchOptions, EmulatedBench, _wait_until
from dummyarm.twin.hold import HoldApplication
from dummyarm.twin.mjcf import IDENTIFY_SHOULDER_XY_M
from dummyarm.twin.patient import ActivePatient
from dummyarm.twin.person import Person
from dummyarm.twin.ring import RingSlip, ring_slip
from dummyarm.twin.seat import Seat, find_seat
from dummyarm.twin.sensors import PotentiometerModel
from dummyarm.twin.sim import SETTLE_S, Twin, check_posture

SHOULDER_XY_M = IDENTIFY_SHOULDER_XY_M
READY_TIMEOUT_S = 30.0  # simulated time the application waits for the client to answer well
MAX_SESSION_S = 900.0  # simulated time after which the application ends the session anyway
# The lock-step twin hands every FRI message through four threads; at Python's default 5 ms
# switch interval each hand-over can wait that long for the GIL.
TWIN_SWITCH_INTERVAL_S = 2e-4
HOST_TIMEOUT_S = 30.0  # wall time the simulation waits for the host's loop (planning, a full fit)


@dataclass
class TwinConfig:
    l1_mm: float = 300.0
    l2_mm: float = 200.0
    bench: BenchOptions = field(default_factory=BenchOptions)
    speed_fraction: float = SPEED_FRACTION  # the robot's own limit (the host's line obeys its own too)
    patient: ActivePatient | None = None
    record_dummy: bool = True  # False: the dummy is simulated but its link is left unconnected
    pots: PotentiometerModel | None = None  # the dummy's pot errors and backlash (its recorded truth)
    ring: str = "set-screw"  # the ring the dummy is built with (dummyarm.twin.ring.RINGS)
    slip_mm: float = 0.0  # the set-screw ring's slip along the forearm over the lift (+: towards the hand)
    abduction_deg: float = 0.0  # the subject's shoulder posture as the lift starts (as `twin run`)
    rotation_deg: float = 0.0
    person: Person = field(default_factory=Person)  # the dummy by default: fixed shoulder, no tissue
    sweep: bool = False  # `identify --3d`: the application's process data allows the sweep's workspace
    seat: Seat | None = None  # where the subject sits (twin.seat); None: the usual seat, SHOULDER_XY_M
    params: hw.HardwareParams | None = None  # the dummy as built (None: the packaged params.toml)


class LockstepBench(EmulatedBench):
    """The emulated bench in lock-step with a commanding host that also waits for its own loop."""

    fri_commanding = True

    def __init__(
        self,
        twin: Twin,
        options: BenchOptions,
        record_dummy: bool = True,
        pots: PotentiometerModel | None = None,
    ) -> None:
        self.host_seq = -1  # sequenceCounter the host loop has handled
        self.host_gone = threading.Event()
        super().__init__(twin, options, pots, lockstep=True)
        # the simulation pauses while the host fits; that is not a silent controller
        self.robot.inner.silence_timeout_s = HOST_TIMEOUT_S
        if not record_dummy:
            # A bench without --serial: the dummy sends, the host does not record it. Its port is
            # read and dropped here, so that it never fills and the lock-step still sees it sent.
            threading.Thread(target=self._drop_dummy, name="twin-dummy-unread", daemon=True).start()

    def _drop_dummy(self) -> None:
        with contextlib.suppress(DummyarmError, OSError):
            while not self.host_gone.is_set():
                self.dummy.recv(0.1)

    def _step_robot(self) -> None:
        super()._step_robot()
        sent = self.fri.stats["sent"] - 1  # the emulator's sequenceCounter starts at 0
        if not self.host_gone.is_set():
            _wait_until(lambda: self.host_seq >= sent or self.host_gone.is_set(), HOST_TIMEOUT_S)


def _application(
    bench: LockstepBench, hold: HoldApplication, errors: list, slip: RingSlip | None = None
) -> None:
    """The robot side: open the session, hold, start the overlay once the client answers well."""
    from dummyarm.robot.fri.emulator import SessionState

    fri, twin = bench.fri, bench.twin

    def each(t: Twin) -> None:
        hold.step(t)
        if slip is not None and hold.lift_start_s is not None:
            slip.apply(t)
        bench.step(t)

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
    params = (cfg.params or hw.load()).with_lengths(cfg.l1_mm, cfg.l2_mm)
    out = prepare_out_dir(out_dir, force)
    seat = cfg.seat
    twin = Twin(
        params,
        speed_fraction=cfg.speed_fraction,
        shoulder_xy_m=SHOULDER_XY_M if seat is None else seat.shoulder_xy_m,
        abduction_rad=np.radians(cfg.abduction_deg),
        rotation_rad=np.radians(cfg.rotation_deg),
        person=cfg.person,
        heading_rad=0.0 if seat is None else seat.heading_rad,
        ik_seed_rad=None if seat is None else seat.robot_q_rad,
    )
    bench = LockstepBench(twin, cfg.bench, cfg.record_dummy, cfg.pots)
    slip = ring_slip(twin, cfg.ring, cfg.slip_mm, params)
    with bench:
        # the grasp is held from where the twin placed it; the host judges force itself (see above)
        y_mm = lbr_application.WORKSPACE_Y_SWEEP_MM if cfg.sweep else lbr_application.WORKSPACE_Y_MM
        hold = HoldApplication(
            bench, cfg.speed_fraction, force_limit_n=None, patient=cfg.patient, workspace_y_mm=y_mm
        )
        robot = bench.robot  # the commanding FriStream, re-stamped on the simulation clock
        truth: dict[str, Any] = {"l1_mm": cfg.l1_mm, "l2_mm": cfg.l2_mm, "max_q_deg": None}
        peak = {"q1": -np.inf, "q2": -np.inf}
        # the six joints and the flexion axis's point at every sample the host handled: off the
        # plane, or for a person, the shoulder moves (the dummy's offset axes, the rise)
        path: dict[str, list] = {"t_s": [], "q": [], "shoulder": []}

        def processed(seq: int) -> None:
            bench.host_seq = seq
            q = np.degrees(twin.dummy_q)
            peak["q1"] = max(peak["q1"], q[2])
            peak["q2"] = max(peak["q2"], q[3])
            path["t_s"].append(twin.time_s)
            path["q"].append(twin.dummy_q.copy())
            path["shoulder"].append(twin.data.site_xpos[twin.shoulder_site].copy())

        icfg.on_processed = processed
        icfg.capture = CaptureConfig(
            params=params,
            robot_config={"link": "fri", "tcp_m": list(icfg.tcp.offset_m), "twin": True, "commanding": True},
            extra_meta={
                "twin": {
                    "l1_mm": cfg.l1_mm,
                    "l2_mm": cfg.l2_mm,
                    "seed": cfg.bench.seed,
                    "shoulder_xy_m": [float(v) for v in twin.layout.shoulder_pos_m[:2]],
                    "seat": None if seat is None else seat.describe(),
                    "active_patient": None if cfg.patient is None else cfg.patient.describe(),
                    "abduction_deg": cfg.abduction_deg,
                    "rotation_deg": cfg.rotation_deg,
                    "shoulder_rise_mm": cfg.person.shoulder_rise_mm,
                    "tissue_mm": cfg.person.tissue_mm,
                }
            },
            write_rrd=icfg.capture.write_rrd,
            view=icfg.capture.view,
        )
        errors: list[BaseException] = []
        app = threading.Thread(
            target=_application, args=(bench, hold, errors, slip), name="twin-app", daemon=True
        )
        app.start()
        try:
            outcome = identify(robot, bench.dummy if cfg.record_dummy else None, out, icfg, stop)
        finally:
            bench.host_gone.set()
            app.join(timeout=30.0)
        if errors:
            raise errors[0]
        truth.update(_shoulder_in_session(outcome.capture.meta, twin, path, params))
        truth["shoulder_flexion_max_deg"] = peak["q1"]
        truth["elbow_flexion_max_deg"] = peak["q2"]
        truth["robot_rest_error_rad"] = float(np.max(np.abs(twin.robot_q - hold.hold_q)))
        # the ring's place along the forearm at the stop, and the farthest it went (from where fitted)
        truth["ring"] = cfg.ring
        truth["grasp_slip_mm"] = 0.0 if slip is None else slip.slip_mm
        truth["grasp_slip_max_mm"] = 0.0 if slip is None else slip.max_abs_mm
    return outcome, truth


def _shoulder_in_session(
    meta: dict[str, Any], twin: Twin, path: dict[str, list], params: hw.HardwareParams
) -> dict[str, Any]:
    """The shoulder in the session's sagittal frame, as `twin run`'s truth.json gives it, and the
    flexion axis's point and the six joints at every sample the host handled.

    `dummyarm estimate` compares an estimate with these keys; without them an identify session's
    truth.json could not be read there. shoulder_x/y/z_mm is the point at the first handled sample
    (the dummy's rest posture); `shoulder_xyz_mm` follows it where abduction, rotation or a
    person's rise move it.
    """
    if not meta.get("sagittal"):  # no robot pose was recorded: nothing to place the shoulder in
        return {}
    frame = SagittalFrame.from_json(meta["sagittal"])  # the frame the capture set, as meta.json has it
    points = np.array(path["shoulder"]) if path["shoulder"] else np.array(twin.layout.shoulder_pos_m)[None, :]
    shoulder_path = points_in_plane(frame, points)
    shoulder_s = shoulder_path[0]
    q = np.array(path["q"]).reshape(-1, len(params.joints))
    return {
        "shoulder_x_mm": float(shoulder_s[0]),
        "shoulder_z_mm": float(shoulder_s[2]),
        "shoulder_y_mm": float(shoulder_s[1]),
        "frame": "the session's sagittal frame (meta.json 'sagittal'), mm",
        "t_sim_s": [round(t, 4) for t in path["t_s"]],
        "shoulder_xyz_mm": shoulder_path.round(3).tolist(),
        "dummy_joints_rad": {j.name: q[:, i].round(6).tolist() for i, j in enumerate(params.joints)},
    }


def check_ring(params: hw.HardwareParams, ring: str, ring_slip_mm: float, grasp_slip_mm: float) -> None:
    """A one-line error for a ring option that contradicts the ring: the pin's play is its slip,
    and a budget under it would give intervals that leave the ring's own movement out."""
    if not 0.0 <= ring_slip_mm <= 50.0:
        raise DummyarmError(f"--ring-slip-mm must be in [0, 50] mm; got {ring_slip_mm:g}")
    if not ring.startswith("pin"):
        return
    play_mm = float(params.ring["lock_play_mm"])
    if ring_slip_mm:
        raise DummyarmError(
            "--ring-slip-mm is the set-screw ring's creep; a pinned ring moves only within its "
            f"lock's play ({play_mm:g} mm, params.toml [ring] lock_play_mm): leave it out"
        )
    if grasp_slip_mm < play_mm:
        raise DummyarmError(
            f"--grasp-slip-mm {grasp_slip_mm:g} is under the pinned ring's play of {play_mm:g} mm "
            "(params.toml [ring] lock_play_mm): the intervals would leave the ring's own movement "
            f"out; set at least {play_mm:g} plus the slip a lift measures (docs/assembly.md)"
        )


def run_from_cli(args: Any, icfg: IdentifyConfig, stop: threading.Event) -> Outcome:
    """`dummyarm identify --twin`'s run: the twin's options checked, the run, truth.json beside it."""
    patient = ActivePatient.parse(args.active_patient) if args.active_patient else None
    params = hw.load(args.params)  # the twin's dummy is the one the host calibrates with
    check_posture(params, np.radians(args.abduction_deg), np.radians(args.rotation_deg))
    person = Person(args.shoulder_rise_mm, args.tissue_mm)  # a one-line error for a bad rise or tissue
    ring = args.ring or "set-screw"
    check_ring(params, ring, args.ring_slip_mm, args.grasp_slip_mm)
    seat = None
    turn = args.seat_turn_deg
    if turn is not None and not -90.0 <= turn <= 90.0:
        raise DummyarmError(f"--seat-turn-deg must be in [-90, 90] deg; got {turn:g}")
    if args.three_d or args.abduction_deg or args.rotation_deg or turn is not None:
        # the sagittal lift at abduction 0 keeps the usual seat its runs are measured at; a posture
        # or a sweep is seated where the robot reaches the whole motion, or refused here
        sweep_deg = (args.sweep_deg if args.sweep_deg is not None else SWEEP_DEG) if args.three_d else None
        seat = find_seat(
            params.with_lengths(args.l1, args.l2),
            np.radians(args.abduction_deg),
            np.radians(args.rotation_deg),
            sweep_deg,
            heading_rad=None if turn is None else np.radians(turn),
        )
        if seat.moved:
            x, y = seat.shoulder_xy_m
            turn_deg = np.degrees(seat.heading_rad) + 0.0  # + 0.0: "+0", not "-0"
            print(
                f"twin: the subject seated with the shoulder at ({x:.2f}, {y:.2f}) m from the robot's base, "
                f"turned {turn_deg:+.0f} deg, where the robot reaches the whole motion "
                f"(every joint {seat.margin_deg:.1f} deg inside its limits; least at {seat.binding})",
                file=sys.stderr,
            )
    cfg = TwinConfig(
        l1_mm=args.l1,
        l2_mm=args.l2,
        bench=BenchOptions(fri_send_period_ms=args.fri_period_ms, seed=args.seed),
        speed_fraction=max(args.speed_fraction, SPEED_FRACTION),
        patient=patient,
        record_dummy=not args.no_dummy,
        abduction_deg=args.abduction_deg,
        rotation_deg=args.rotation_deg,
        person=person,
        sweep=args.three_d,
        seat=seat,
        ring=ring,
        slip_mm=args.ring_slip_mm,
        params=params,
    )
    cfg.bench.validate()
    previous = sys.getswitchinterval()
    sys.setswitchinterval(TWIN_SWITCH_INTERVAL_S)
    try:
        outcome, truth = run_twin(cfg, args.out, icfg, stop, force=args.force)
    finally:
        sys.setswitchinterval(previous)
    (args.out / "truth.json").write_text(json.dumps(truth), encoding="utf-8")
    return outcome
