"""`dummyarm twin run` and `dummyarm twin serve`: the twin's bench from the command line.

The twin also gives `dummyarm identify` its --twin runner (registered after identify's command).
"""

from __future__ import annotations

import argparse
import math
import signal
import socket
import sys
import threading
from pathlib import Path

from dummyarm.cli_numbers import number
from dummyarm.dummy.sampling import RATE_RANGE_HZ
from dummyarm.errors import DummyarmError
from dummyarm.identify.cli import add_subject_options
from dummyarm.robot import lbr_application
from dummyarm.robot.lbr_application import SPEED_FRACTION, check_speed_fraction
from dummyarm.twin.bench import CAN_INTERFACES, DUMMY_LINKS, ROBOT_LINKS, BenchOptions
from dummyarm.twin.person import Person

MOTIONS = ("line", "hold")  # dummyarm.twin.serve's, named here so `--help` does not load MuJoCo


def register(subparsers: argparse._SubParsersAction) -> None:
    if "identify" in subparsers.choices:
        subparsers.choices["identify"].set_defaults(run_twin=_identify_on_twin)
    twin = subparsers.add_parser("twin", help="the MuJoCo twin of the bench (no hardware needed)")
    sub = twin.add_subparsers(dest="twin_command", required=True, metavar="SUBCOMMAND")

    run = sub.add_parser("run", help="run one identification in the twin and record it as a session")
    _common(run)
    run.add_argument("--out", required=True, type=Path, metavar="DIR", help="session directory to create")
    run.add_argument("--force", action="store_true", help="overwrite a non-empty DIR")
    run.add_argument("--no-rrd", action="store_true", help="skip the rerun recording")
    run.add_argument(
        "--view",
        choices=("spawn", "serve"),
        help="live rerun viewer: spawn the native one beside this Python, or serve the web viewer "
        "and print its address (default: none)",
    )
    run.add_argument(
        "--pot-gain-error", type=number(-0.5, 0.5), default=0.0, help="per-pot gain error (fraction)"
    )
    run.add_argument(
        "--pot-offset-counts", type=number(-1023, 1023), default=0.0, help="per-pot offset error, ADC counts"
    )
    run.add_argument(
        "--backlash-deg",
        type=number(0.0, 45.0, unit="deg"),
        default=0.0,
        help="play of every printed joint (deg)",
    )
    add_subject_options(run)
    run.set_defaults(func=_run)

    serve = sub.add_parser("serve", help="run the emulated bench on the wall clock for other tools")
    _common(serve)
    serve.add_argument(
        "--active-patient",
        metavar="resist:NM|help:NM",
        help="the arm resists or helps the lift (docs/identify.md; default: a passive arm)",
    )
    serve.add_argument(
        "--fri-client", default="127.0.0.1:30200", metavar="HOST:PORT", help="where FRI messages go"
    )
    serve.add_argument(
        "--fri-local",
        metavar="HOST:PORT",
        help="the controller's own FRI address, which it sends from (default: port 30200 on "
        "127.0.0.2 for a loopback client, else on every address)",
    )
    serve.add_argument(
        "--motion",
        choices=MOTIONS,
        default="line",
        help="line: the twin runs eq. 3 itself; hold: it holds the grasp and follows the client's "
        "joint commands (robot/sunrise's application, for dummyarm identify)",
    )
    serve.add_argument(
        "--hold-s",
        type=number(0.0, above=True, unit="s"),
        metavar="S",
        help="end a hold after S seconds (default: Ctrl-C)",
    )
    add_subject_options(serve)
    serve.set_defaults(func=_serve)


def _check_posture(args: argparse.Namespace) -> None:
    """--abduction-deg and --rotation-deg within joint0's and joint1's ranges, before any port opens."""
    from dummyarm import params as hw
    from dummyarm.twin.sim import check_posture

    check_posture(hw.load(), math.radians(args.abduction_deg), math.radians(args.rotation_deg))
    Person(args.shoulder_rise_mm, args.tissue_mm)  # a one-line error for a bad rise or tissue


def _person(args: argparse.Namespace) -> Person:
    return Person(args.shoulder_rise_mm, args.tissue_mm)


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--l1",
        type=number(0.0, above=True, unit="mm"),
        default=300.0,
        metavar="MM",
        help="humerus length l_h1 (mm)",
    )
    p.add_argument(
        "--l2",
        type=number(0.0, above=True, unit="mm"),
        default=200.0,
        metavar="MM",
        help="elbow to ring l_h2 (mm)",
    )
    p.add_argument(
        "--robot-link",
        choices=ROBOT_LINKS,
        default="fri",
        help="how the twin's robot talks to the host: KUKA FRI over UDP, or a CAN arm's pose frames",
    )
    p.add_argument(
        "--dummy-link",
        choices=DUMMY_LINKS,
        default="emulated",
        help="the dummy's serial side: the Python emulator, or the real firmware in simavr",
    )
    p.add_argument(
        "--fri-period-ms",
        type=number(*lbr_application.SEND_PERIOD_RANGE_MS, integer=True, unit="ms"),
        default=lbr_application.SEND_PERIOD_MS,
        help="FRI send period, {}..{} ms".format(*lbr_application.SEND_PERIOD_RANGE_MS),
    )
    p.add_argument(
        "--can", choices=CAN_INTERFACES, default="udp_multicast", help="CAN path for --robot-link can"
    )
    p.add_argument("--seed", type=number(0, integer=True), default=0, help="noise seed")
    p.add_argument(
        "--rate-hz",
        type=number(*RATE_RANGE_HZ, integer=True, unit="Hz"),
        metavar="HZ",
        help="the dummy's sample rate, set through the firmware's SET_RATE "
        f"({RATE_RANGE_HZ[0]}..{RATE_RANGE_HZ[1]} Hz; default: the firmware's 100)",
    )
    p.add_argument(
        "--speed-fraction",
        type=float,  # checked (0, 1] by check_speed_fraction before anything starts
        default=SPEED_FRACTION,
        help="robot joint speed limit as a fraction of the maximum (the paper: 0.025)",
    )


def _options(args: argparse.Namespace) -> BenchOptions:
    check_speed_fraction(args.speed_fraction)  # before any port or directory is opened
    return BenchOptions(
        robot_link=args.robot_link,
        dummy_link=args.dummy_link,
        fri_send_period_ms=args.fri_period_ms,
        can_interface=args.can,
        seed=args.seed,
        dummy_rate_hz=None if args.rate_hz is None else int(args.rate_hz),
    )


def _run(args: argparse.Namespace) -> int:
    from dummyarm.capture.live import LiveViewer
    from dummyarm.twin.run import RunConfig, run

    if args.pot_gain_error < 0 or args.pot_offset_counts < 0 or args.backlash_deg < 0:
        raise DummyarmError("--pot-gain-error, --pot-offset-counts and --backlash-deg must not be negative")
    _check_posture(args)  # before the session directory is made: a bad posture leaves nothing behind
    cfg = RunConfig(
        args.l1,
        args.l2,
        bench=_options(args),
        speed_fraction=args.speed_fraction,
        pot_gain_error=args.pot_gain_error,
        pot_offset_error_counts=args.pot_offset_counts,
        backlash_deg=args.backlash_deg,
        abduction_deg=args.abduction_deg,
        rotation_deg=args.rotation_deg,
        person=_person(args),
        write_rrd=not args.no_rrd,
        view=LiveViewer(args.view) if args.view else None,  # no viewer to spawn: refused here
    )
    tty = sys.stderr.isatty()
    shown = [-1]

    def progress(f: float) -> None:
        # a terminal: one line redrawn at whole percents; a pipe or a log: a line every 10 %
        percent = int(100 * f) if tty else 10 * int(10 * f)
        if percent != shown[0]:
            shown[0] = percent
            if tty:
                print(f"\rtwin: {percent:3d} %", end="", file=sys.stderr, flush=True)
            else:
                print(f"twin: {percent:3d} %", file=sys.stderr, flush=True)

    result = run(cfg, args.out, force=args.force, on_progress=progress)
    if tty:
        print(file=sys.stderr)
    counts = result.capture.meta.get("counts", {})
    print(
        f"{result.out_dir}: {result.trajectories.t_s[-1]:.1f} s simulated, "
        f"{counts.get('dummy_samples', 0)} dummy samples, {counts.get('robot_samples', 0)} robot poses, "
        f"truth.json (l1 {args.l1:g} mm, l2 {args.l2:g} mm)"
    )
    if cfg.view is not None:
        cfg.view.hold(f"saved in {result.out_dir}")
    return 0 if result.capture.ended_cleanly else 1


def _address(text: str, option: str) -> tuple[str, int]:
    host, _, port_text = text.rpartition(":")
    try:
        port = int(port_text)
    except ValueError:
        port = -1
    if not 0 <= port <= 65535 or (port == 0 and option == "--fri-client"):
        raise DummyarmError(f"{option} must be HOST:PORT with PORT 1..65535; got {text!r}")
    try:  # resolved once here: an unknown name would otherwise fail on every datagram, unseen
        return (socket.gethostbyname(host or "127.0.0.1"), port)
    except OSError as e:
        raise DummyarmError(f"{option} {text}: cannot resolve {host!r} ({e})") from None


def _serve(args: argparse.Namespace) -> int:
    from dummyarm.twin.patient import ActivePatient
    from dummyarm.twin.serve import serve

    patient = ActivePatient.parse(args.active_patient) if args.active_patient else None
    _check_posture(args)
    client = _address(args.fri_client, "--fri-client")
    local = None if args.fri_local is None else _address(args.fri_local, "--fri-local")
    if args.hold_s is not None and not args.hold_s > 0:
        raise DummyarmError(f"--hold-s must be a positive number of seconds; got {args.hold_s:g}")
    stop = threading.Event()  # Ctrl-C or SIGTERM: the session ends with its IDLE message
    previous = {sig: signal.signal(sig, lambda *_: stop.set()) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        seen = serve(
            args.l1,
            args.l2,
            _options(args),
            client,
            announce=lambda s: print(s, flush=True),
            stop=stop,
            speed_fraction=args.speed_fraction,
            fri_local=local,
            motion=args.motion,
            hold_s=args.hold_s,
            patient=patient,
            abduction_deg=args.abduction_deg,
            rotation_deg=args.rotation_deg,
            person=_person(args),
        )
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    if seen:
        print("FRI session states: " + ", ".join(f"{k} ({v} cycles)" for k, v in seen.items()))
    return 0


def _identify_on_twin(args: argparse.Namespace, icfg: object, stop: threading.Event) -> object:
    from dummyarm.twin.identify import run_from_cli

    return run_from_cli(args, icfg, stop)
