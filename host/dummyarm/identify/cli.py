"""`dummyarm identify`: lift the arm over FRI, estimate online, stop once determined, lower."""

from __future__ import annotations

import argparse
import contextlib
import math
import signal
import sys
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from dummyarm.cli_numbers import parse_forearm_axis, parse_fri_address, parse_vector
from dummyarm.errors import DummyarmError
from dummyarm.estimate.faults import DEFAULT_GRASP_SLIP_MM, check_grasp_slip
from dummyarm.estimate.shoulder_motion import PERSON_SHOULDER_MOTION_MM, SUBJECTS, check_shoulder_motion
from dummyarm.estimate.tissue import PERSON_TISSUE_MM
from dummyarm.identify.status import length_text


def _controller_help() -> str:
    from dummyarm.capture.cli import CONTROLLER_HELP

    return CONTROLLER_HELP


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "identify", help="lift the arm over FRI, estimate online, stop once it is determined, lower"
    )
    link = p.add_mutually_exclusive_group(required=True)
    link.add_argument(
        "--fri", metavar="[HOST:]PORT", help="the FRI client's UDP port (the robot sends here); or --twin"
    )
    link.add_argument(
        "--twin", action="store_true", help="run against the twin (FRI over UDP, dummy on a pty)"
    )
    p.add_argument("--controller", metavar="HOST[:PORT]", help=_controller_help())
    p.add_argument(
        "--serial",
        metavar="PORT",
        help="the dummy's serial port: recorded beside the robot as the ground truth (optional: "
        "the estimate is the robot's path alone; default: none)",
    )
    p.add_argument("--out", required=True, type=Path, metavar="DIR", help="session directory to create")
    p.add_argument("--force", action="store_true", help="overwrite a non-empty DIR")
    p.add_argument("--target-mm", type=float, default=5.0, help="stop at this 95 %% half-width of l_h1 (mm)")
    p.add_argument("--max-force", type=float, default=40.0, metavar="N", help="force limit at the grasp (N)")
    p.add_argument(
        "--grasp-slip-mm",
        type=float,
        default=DEFAULT_GRASP_SLIP_MM,
        metavar="S",
        help="the grasp's slip along the forearm the estimate allows for, mm (as `dummyarm estimate`)",
    )
    p.add_argument(
        "--subject",
        choices=tuple(SUBJECTS),
        default="dummy",
        help="whose arm: the dummy's shoulder is fixed; a person's rises with the humerus (the online "
        f"estimate the stop reads allows {PERSON_SHOULDER_MOTION_MM:g} mm of shoulder motion unless "
        f"--shoulder-motion-mm says otherwise, and {PERSON_TISSUE_MM:g} mm of soft tissue at the grasp, "
        "as `dummyarm estimate --subject person`)",
    )
    p.add_argument(
        "--shoulder-motion-mm",
        type=float,
        default=None,
        metavar="M",
        help="how far the shoulder may move over the lift, which the online estimate's l1 and shoulder "
        "intervals allow for (default: 0 for the dummy, the --subject person figure for a person)",
    )
    p.add_argument(
        "--motion",
        choices=("active", "paper"),
        default="active",
        help="active: planned from the online estimate; paper: eq. 3's line",
    )
    p.add_argument(
        "--3d",
        dest="three_d",
        action="store_true",
        help="after the sagittal lift, sweep the lifted arm sideways about the estimated shoulder "
        "(its abduction, towards +y of the sagittal plane) until fit3d determines the 3D shoulder and "
        "both lengths; the robot application's process data dummyarmSweep3d must allow it",
    )
    p.add_argument(
        "--sweep-deg",
        type=float,
        default=None,
        metavar="DEG",
        help="with --3d: the sweep's angle from the lift's plane, + towards +y of S (the dummy's "
        "abduction), - back towards the body for a subject seated abducted (default 20, at most 30)",
    )
    p.add_argument(
        "--speed-fraction", type=float, default=0.025, help="joint speed limit, share of the maximum"
    )
    p.add_argument("--tcp", metavar="X,Y,Z", help="flange-to-TCP offset in mm (default 0,0,150)")
    p.add_argument(
        "--forearm-axis",
        default="1,0,0",
        metavar="X,Y,Z",
        help="the TCP-frame axis along the forearm, elbow to hand",
    )
    p.add_argument(
        "--view",
        choices=("spawn", "serve"),
        help="live rerun viewer: spawn the native one beside this Python, or serve the web viewer "
        "and print its address (default: none)",
    )
    p.add_argument("--no-rrd", action="store_true", help="skip the rerun recordings")
    p.add_argument(
        "--params",
        metavar="FILE",
        help="hardware parameter file (default hardware/params.toml); with --twin, the twin's dummy too",
    )
    twin = p.add_argument_group("with --twin")
    twin.add_argument("--l1", type=float, default=300.0, metavar="MM", help="the twin's humerus l_h1")
    twin.add_argument("--l2", type=float, default=200.0, metavar="MM", help="the twin's grasp distance l_h2")
    twin.add_argument("--seed", type=int, default=0, help="the twin's noise seed")
    twin.add_argument("--fri-period-ms", type=int, default=10, help="the twin's FRI send period (ms)")
    twin.add_argument(
        "--active-patient",
        metavar="resist:NM|help:NM",
        help="the twin's arm resists or helps at the shoulder and elbow (default: passive)",
    )
    add_subject_options(twin)
    twin.add_argument(
        "--seat-turn-deg",
        type=float,  # any turn; one the robot cannot work at is refused before a port opens (twin.seat)
        metavar="DEG",
        help="the subject seated turned about the vertical by DEG relative to the robot (+: counter-"
        "clockwise seen from above), as a lab's chair may stand; the twin then looks only for the "
        "place (default: the twin chooses the turn and the place where the robot reaches the motion)",
    )
    twin.add_argument(
        "--ring",
        choices=("set-screw", "pin", "pin-pushed"),
        help="the ring the twin's dummy is built with: held by its set screw (default), or locked by "
        "the cross pin, within the lock's play (params.toml [ring] lock_play_mm), fitted centred on "
        "the pin or pushed towards the hand against it",
    )
    twin.add_argument(
        "--ring-slip-mm",
        type=float,
        default=0.0,
        metavar="MM",
        help="how far the set-screw ring creeps towards the hand over the lift (default 0: it holds)",
    )
    twin.add_argument(
        "--no-dummy",
        action="store_true",
        help="leave the twin's dummy unrecorded: a session without ground truth (a bench without --serial)",
    )
    # --twin runs on the twin's bench, which the twin package supplies (its command module sets
    # run_twin): identify imports nothing of the twin.
    p.set_defaults(func=cmd_identify, run_twin=None)


def add_subject_options(p: argparse.ArgumentParser | argparse._ArgumentGroup) -> None:
    """The twin subject's posture and a person (`twin run`, `twin serve`, `identify --twin`)."""
    p.add_argument(
        "--abduction-deg",
        type=float,  # checked against params.toml's range of joint0 before anything starts
        default=0.0,
        metavar="DEG",
        help="the subject's shoulder abduction as the lift starts (joint0; default 0, the paper's plane)",
    )
    p.add_argument(
        "--rotation-deg",
        type=float,  # joint1's range, as above
        default=0.0,
        metavar="DEG",
        help="the subject's humerus rotation as the lift starts (joint1; default 0)",
    )
    p.add_argument(
        "--shoulder-rise-mm",
        type=float,  # checked with --tissue-mm before anything starts (person.Person)
        default=0.0,
        metavar="MM",
        help="a person's shoulder: its centre rises this far at 45 deg of humeral elevation, in "
        "proportion to the elevation (scapulohumeral rhythm; default 0, the dummy's fixed shoulder)",
    )
    p.add_argument(
        "--tissue-mm",
        type=float,
        default=0.0,
        metavar="MM",
        help="soft tissue this thick between the ring and the bone: the ring rides on it, radially "
        "compliant (default 0, the dummy's bare bone)",
    )


@contextlib.contextmanager
def _stop_on_signals(stop: threading.Event) -> Iterator[None]:
    """Ctrl-C and SIGTERM ask for a controlled stop and lowering; the session stays readable."""

    def handler(signum: int, _frame: Any) -> None:
        stop.set()
        _say(f"\n{signal.Signals(signum).name}: stopping and lowering the arm")

    previous = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, h in previous.items():
            signal.signal(s, h)


def status_line(st: dict[str, Any]) -> str:
    """One line of the online estimate: a length with its 95 % interval only where that is
    informative (`identify.status`); the summary at the end gives the batch fit's."""
    l1 = length_text("l_h1", st["l1_mm"], st["l1_halfwidth_mm"], st.get("l1_determined", False))
    l2 = length_text("l_h2", st["l2_mm"], st.get("l2_halfwidth_mm"), False)
    return (
        f"{st['t_s']:6.1f} s  {st['phase']:<9} lift {st['lift_deg']:5.1f} deg  "
        f"online {l1}, {l2}  force {st['force_n']:5.1f} N"
    )


def _say(text: str, end: str = "\n") -> None:
    """Write to stderr, and go on if nobody reads it: a closed pipe (`identify ... | head`) must not
    end the loop that holds the arm before it is lowered."""
    with contextlib.suppress(ValueError, OSError):  # BrokenPipeError; ValueError: stderr closed
        print(text, end=end, file=sys.stderr, flush=True)


def _status_printer() -> Any:
    tty = sys.stderr.isatty()
    shown = {"t": -math.inf, "phase": None}

    def show(st: dict[str, Any]) -> None:
        # a terminal gets one line redrawn twice a second; a pipe or a log one line per second
        if st["t_s"] - shown["t"] < (0.5 if tty else 1.0) and st["phase"] == shown["phase"]:
            return
        shown["t"], shown["phase"] = st["t_s"], st["phase"]
        line = status_line(st)
        _say(line.ljust(130) if tty else line, end="\r" if tty else "\n")

    return show


def cmd_identify(args: argparse.Namespace) -> int:
    from dummyarm.capture.cli import _controller_address
    from dummyarm.capture.live import LiveViewer
    from dummyarm.capture.record import CaptureConfig, prepare_out_dir
    from dummyarm.identify.limits import StopRules
    from dummyarm.identify.loop import IdentifyConfig
    from dummyarm.identify.sweep import SWEEP_DEG, check_sweep_deg
    from dummyarm.params import load as load_params
    from dummyarm.robot.kinematics import TcpTransform
    from dummyarm.robot.lbr_application import WORKSPACE_Y_SWEEP_MM, check_speed_fraction

    # every option is checked before a port or a directory is opened
    if not 0.0 < args.target_mm <= 50.0:
        raise DummyarmError(f"--target-mm must be in (0, 50]; got {args.target_mm:g}")
    if not 0.0 < args.max_force <= 150.0:
        raise DummyarmError(f"--max-force must be in (0, 150] N; got {args.max_force:g}")
    check_speed_fraction(args.speed_fraction)
    check_grasp_slip(args.grasp_slip_mm)
    forearm_axis = parse_forearm_axis(args.forearm_axis)
    tcp = (
        TcpTransform(tuple(v / 1000.0 for v in parse_vector(args.tcp, "--tcp")))
        if args.tcp
        else TcpTransform()
    )
    if args.twin and (args.serial or args.tcp):
        raise DummyarmError("--twin brings its own dummy and gripper: leave out --serial and --tcp")
    if not args.twin and args.active_patient:
        raise DummyarmError("--active-patient is a property of the twin's arm; use it with --twin")
    posture = ("abduction_deg", "rotation_deg", "shoulder_rise_mm", "tissue_mm")
    if not args.twin and (any(getattr(args, k) for k in posture) or args.seat_turn_deg is not None):
        raise DummyarmError(
            "--abduction-deg, --rotation-deg, --shoulder-rise-mm, --tissue-mm and --seat-turn-deg set "
            "the twin's subject; use them with --twin"
        )
    motion_mm = check_shoulder_motion(
        SUBJECTS[args.subject] if args.shoulder_motion_mm is None else args.shoulder_motion_mm
    )
    if args.sweep_deg is not None and not args.three_d:
        raise DummyarmError("--sweep-deg is the sweep of --3d; add --3d")
    if args.three_d and args.motion != "active":
        raise DummyarmError("--3d sweeps after the active motion's lift; leave out --motion paper")
    sweep_deg = (
        check_sweep_deg(SWEEP_DEG if args.sweep_deg is None else args.sweep_deg) if args.three_d else None
    )
    if not args.twin and (args.ring or args.ring_slip_mm):
        raise DummyarmError("--ring and --ring-slip-mm set the twin's ring; use them with --twin")
    if not args.twin and args.no_dummy:
        raise DummyarmError("--no-dummy is for --twin; on a bench, leave out --serial")
    if args.twin and args.controller:
        raise DummyarmError("--twin runs its own controller: leave out --controller")
    address = None if args.twin else parse_fri_address(args.fri)
    _controller_address(args.controller)
    params = load_params(args.params)
    prepare_out_dir(args.out, force=args.force, create=False)  # refused before any port opens
    live = LiveViewer(args.view) if args.view else None  # no viewer to spawn: refused here too
    # --3d: the grasp leaves S by the sweep, within the application's sweep workspace
    plane = {"plane_margin_mm": WORKSPACE_Y_SWEEP_MM} if args.three_d else {}
    rules = StopRules.for_arm(params, target_mm=args.target_mm, max_force_n=args.max_force, **plane)
    icfg = IdentifyConfig(
        rules=rules,
        speed_fraction=args.speed_fraction,
        tcp=tcp,
        forearm_axis=forearm_axis,
        capture=CaptureConfig(params=params, forearm_axis=forearm_axis, write_rrd=not args.no_rrd),
        on_status=_status_printer(),
        view_mode=live,
        view_rrd=not args.no_rrd,
        grasp_slip_mm=args.grasp_slip_mm,
        motion=args.motion,
        shoulder_motion_mm=motion_mm,
        tissue_mm=PERSON_TISSUE_MM if args.subject == "person" else 0.0,
        subject=args.subject,
        sweep_deg=sweep_deg,
    )
    stop = threading.Event()
    with _stop_on_signals(stop):
        outcome = _run_twin(args, icfg, stop) if args.twin else _run_bench(args, address, icfg, stop)
    print(file=sys.stderr)
    print(outcome.summary())
    print(f"{outcome.out_dir}: session.mcap, identify.json")
    if live is not None:
        live.hold(f"saved in {outcome.out_dir}")
    return 0 if outcome.doc["lowered"] and outcome.capture.ended_cleanly else 1


def _run_twin(args: argparse.Namespace, icfg: Any, stop: threading.Event) -> Any:
    if args.run_twin is None:
        raise DummyarmError("--twin needs the twin package, which this installation does not register")
    return args.run_twin(args, icfg, stop)


def _run_bench(args: argparse.Namespace, address: tuple[str, int], icfg: Any, stop: threading.Event) -> Any:
    from dummyarm.capture.record import prepare_out_dir
    from dummyarm.dummy.link import open_dummy
    from dummyarm.identify.loop import identify
    from dummyarm.robot.fri.client import FriStream

    host, port = address
    with contextlib.ExitStack() as stack:
        dummy = stack.enter_context(open_dummy("serial", port=args.serial)) if args.serial else None
        robot = stack.enter_context(
            FriStream(
                port=port,
                host=host,
                controller=args.controller,
                tcp=icfg.tcp,
                commanding=True,
                speed_fraction=icfg.speed_fraction,
            )
        )
        icfg.capture.robot_config = {
            "link": "fri",
            "listen": [host, port],
            "controller": args.controller,
            "tcp_mm": args.tcp,
            "commanding": True,
        }
        print(
            f"identify: FRI on {host}:{port}; start the robot application (Ctrl-C stops and lowers)",
            file=sys.stderr,
        )
        if dummy is None:
            print(
                "identify: no --serial: the session records the robot alone (no ground truth)",
                file=sys.stderr,
            )
        out = prepare_out_dir(args.out, force=args.force)  # the ports are open: the session is ours
        return identify(robot, dummy, out, icfg, stop)
