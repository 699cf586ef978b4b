"""`dummyarm capture`, `dummyarm replay` and `dummyarm export`."""

from __future__ import annotations

import argparse
import contextlib
import os
import signal
import sys
import threading
from collections.abc import Iterator
from typing import Any

from dummyarm.cli_numbers import number, parse_forearm_axis, parse_fri_address, parse_vector
from dummyarm.dummy.sampling import RATE_RANGE_HZ
from dummyarm.errors import DummyarmError

CONTROLLER_HELP = (
    "the FRI controller's address (the Sunrise cabinet's KONI IP, as in its project); only its "
    "datagrams are answered and used. Default: the first controller that sends, and no other"
)


def _controller_address(text: str | None) -> str | None:
    """--controller HOST[:PORT], checked; None when not given."""
    if text is None:
        return None
    from dummyarm.robot.fri.senders import parse_address

    try:
        parse_address(text)
    except (OSError, ValueError):
        raise DummyarmError(
            "--controller takes HOST[:PORT] (an IPv4 address), e.g. 192.170.10.2 or "
            f"192.170.10.2:30200; got {text!r}"
        ) from None
    return text


@contextlib.contextmanager
def _stop_on_signals(stop: threading.Event) -> Iterator[None]:
    """SIGINT (Ctrl-C) and SIGTERM end the capture through `stop`, so it finalises cleanly."""
    previous = {s: signal.signal(s, lambda *_: stop.set()) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)


def _open_robot(args: argparse.Namespace) -> tuple[Any, dict[str, Any]]:
    from dummyarm.robot.stream import open_robot

    if args.fri:
        from dummyarm.robot.kinematics import TcpTransform

        host, port = parse_fri_address(args.fri)
        controller = _controller_address(args.controller)
        kwargs: dict[str, Any] = {"port": port, "host": host, "controller": controller}
        if args.tcp:
            kwargs["tcp"] = TcpTransform(tuple(v / 1000.0 for v in parse_vector(args.tcp, "--tcp")))
        config = {"link": "fri", "listen": [host, port], "controller": controller, "tcp_mm": args.tcp}
        return open_robot("fri", **kwargs), config
    if args.can:
        return open_robot("can", interface=args.can), {"link": "can", "channel": args.can}
    return None, {}


def cmd_capture(args: argparse.Namespace) -> int:
    from dummyarm.capture.live import LiveViewer
    from dummyarm.capture.record import CaptureConfig, Status, prepare_out_dir, record
    from dummyarm.dummy.link import open_dummy
    from dummyarm.params import load as load_params

    if args.fri and args.can:
        raise DummyarmError("choose one robot link: --fri or --can")
    if args.can and args.tcp:
        raise DummyarmError("--tcp applies to FRI; a CAN arm reports its own end pose")
    # every option is checked before a port is opened: a typo costs no wait for the dummy
    if args.fri:
        parse_fri_address(args.fri)
        _controller_address(args.controller)
    elif args.controller:
        raise DummyarmError("--controller names the FRI controller: use it with --fri")
    if args.tcp:
        parse_vector(args.tcp, "--tcp")
    forearm_axis = parse_forearm_axis(args.forearm_axis)
    if args.calibration and not os.path.isfile(args.calibration):
        raise DummyarmError(f"calibration file not found: {args.calibration}")
    params = load_params(args.params)
    out = prepare_out_dir(args.out, force=args.force, create=False)  # refuse before opening ports
    live = LiveViewer(args.view) if args.view else None  # no viewer to spawn: refused here too
    stop = threading.Event()
    tty = sys.stderr.isatty()

    def show(status: Status) -> None:
        end = "\r" if tty else "\n"
        print(status.line().ljust(110 if tty else 0), end=end, file=sys.stderr, flush=True)

    outlets = None
    if args.lsl:
        from dummyarm.capture.lsl import LslOutlets

        outlets = LslOutlets([j.name for j in params.joints])
    with contextlib.ExitStack() as stack:
        dummy = stack.enter_context(open_dummy("serial", port=args.serial))
        if args.rate_hz is not None:
            dummy.set_rate(int(args.rate_hz))  # the firmware's SET_RATE, checked at its oversampling
        robot, robot_config = _open_robot(args)
        if robot is not None:
            stack.enter_context(robot)
        config = CaptureConfig(
            params=params,
            robot_config=robot_config,
            forearm_axis=forearm_axis,
            view=live,
            calibration_file=args.calibration,
            on_status=show,
            lsl=outlets,
        )
        prepare_out_dir(out, force=args.force)
        print(f"capturing into {out}; Ctrl-C to stop", file=sys.stderr)
        with _stop_on_signals(stop):
            result = record(dummy, robot, out, config, stop=stop, duration_s=args.duration)
    if tty:
        print(file=sys.stderr)
    counts = result.meta["counts"]
    lost = result.meta["dummy"]["stats"].get("lost_samples", 0)
    print(
        f"{out}: {result.meta['duration_s']:.1f} s, {counts.get('dummy_samples', 0)} dummy samples, "
        f"{counts.get('robot_samples', 0)} robot poses, lost {lost}, "
        f"ended {'cleanly' if result.ended_cleanly else 'with problems: ' + '; '.join(result.problems)}"
    )
    for event in result.meta["events"][-10:]:
        print(f"  {event}", file=sys.stderr)
    if live is not None:
        live.hold(f"saved in {out}")
    return 0 if result.ended_cleanly else 1


def cmd_replay(args: argparse.Namespace) -> int:
    from dummyarm.capture.replay import replay

    report = replay(args.dir, args.out)
    for key, value in sorted(report.counts.items()):
        print(f"{key:>16}  {value}")
    print(
        f"max angle difference {report.max_angle_diff_rad:g} rad, position {report.max_position_diff_m:g} m"
    )
    print(f"recording: {report.rrd}")
    for d in report.damage:
        print(f"DAMAGED: {d}", file=sys.stderr)
    if not report.ok:
        for m in report.mismatches:
            print(f"MISMATCH: {m}", file=sys.stderr)
        return 1
    print("replay matches the recorded channels" + (" that survive" if report.damage else ""))
    return 1 if report.damage else 0


def cmd_export(args: argparse.Namespace) -> int:
    from dummyarm.capture.export import export
    from dummyarm.session import meta as metafile
    from dummyarm.session.layout import META_NAME
    from dummyarm.session.reader import consistency_warning

    def progress(line: str) -> None:
        print(line, file=sys.stderr, flush=True)

    for path in export(args.dir, args.format, args.out, force=args.force, on_progress=progress):
        print(path)
    warning = consistency_warning(metafile.read(os.path.join(args.dir, META_NAME)))
    if warning:
        print(warning, file=sys.stderr)
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("capture", help="record the dummy and the robot into a session directory")
    p.add_argument(
        "--serial", required=True, metavar="PORT", help="the dummy's serial port, e.g. /dev/ttyACM0"
    )
    p.add_argument(
        "--fri", metavar="[HOST:]PORT", help="listen for KUKA FRI on this UDP port (default host all)"
    )
    p.add_argument("--controller", metavar="HOST[:PORT]", help=CONTROLLER_HELP)
    p.add_argument(
        "--can",
        metavar="INTERFACE:CHANNEL",
        help="a CAN arm's pose frames, e.g. slcan:/dev/ttyUSB0 (default: no robot, or --fri)",
    )
    p.add_argument("--out", required=True, metavar="DIR", help="session directory to create")
    p.add_argument(
        "--rate-hz",
        type=number(*RATE_RANGE_HZ, integer=True, unit="Hz"),
        metavar="HZ",
        help="set the dummy's sample rate (the firmware's SET_RATE, "
        f"{RATE_RANGE_HZ[0]}..{RATE_RANGE_HZ[1]} Hz, "
        "lower with oversampling; default: keep the device's, 100 as shipped)",
    )
    p.add_argument(
        "--duration",
        type=number(0.0, above=True, unit="s"),
        metavar="S",
        help="stop after S seconds (default: Ctrl-C)",
    )
    p.add_argument(
        "--tcp",
        metavar="X,Y,Z",
        help="flange-to-TCP offset in mm (FRI; the gripper's grasp centre; default 0,0,150)",
    )
    p.add_argument(
        "--forearm-axis",
        default="1,0,0",
        metavar="X,Y,Z",
        help="the TCP-frame axis along the forearm, elbow to hand (default 1,0,0)",
    )
    p.add_argument(
        "--view",
        choices=("spawn", "serve"),
        help="live rerun viewer: spawn the native one beside this Python, or serve the web viewer "
        "and print its address (default: none)",
    )
    p.add_argument(
        "--calibration",
        metavar="FILE",
        help="calibration file (default: the device's own, its EEPROM, nominal)",
    )
    p.add_argument(
        "--params",
        metavar="FILE",
        help="hardware parameter file (default: $DUMMYARM_PARAMS, else the packaged params.toml)",
    )
    p.add_argument("--force", action="store_true", help="overwrite a non-empty DIR")
    p.add_argument(
        "--lsl",
        action="store_true",
        help="also publish the joints and the robot's pose as Lab Streaming Layer outlets (LabRecorder)",
    )
    p.set_defaults(func=cmd_capture)

    p = sub.add_parser("replay", help="re-decode a session's raw data into a fresh rerun recording")
    p.add_argument("dir", metavar="DIR", help="a session directory written by capture, twin run or identify")
    p.add_argument("--out", metavar="PATH", help="the .rrd to write (default: DIR/replay.rrd)")
    p.set_defaults(func=cmd_replay)

    p = sub.add_parser("export", help="write a session's joints, robot poses and grasp path as tables")
    p.add_argument("dir", metavar="DIR", help="a session directory written by capture, twin run or identify")
    p.add_argument("--format", choices=("csv", "parquet"), default="csv", help="table file format")
    p.add_argument("--out", metavar="PATH", help="directory for the tables (default: DIR/export)")
    p.add_argument("--force", action="store_true", help="overwrite tables an earlier export wrote")
    p.set_defaults(func=cmd_export)
