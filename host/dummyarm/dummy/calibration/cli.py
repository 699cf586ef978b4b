"""`dummyarm calibrate --serial PORT`: a guided multi-point calibration of the dummy's joints.

For each joint the dummy is held at known angles; the counts are averaged for a second at each,
a straight line is fitted per joint by least squares, the residuals shown, and the result written
to the device's calibration file (and to its EEPROM with --write-eeprom). Answers are read from
stdin line by line, so a session can be scripted. See docs/calibration.md.
"""

from __future__ import annotations

import argparse
import sys

from dummyarm import params as hw
from dummyarm.cli_numbers import number
from dummyarm.dummy.calibration import model
from dummyarm.dummy.calibration.session import run_session
from dummyarm.errors import DummyarmError


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "calibrate",
        help="guided multi-point calibration of the dummy's joint sensors",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "--serial", required=True, metavar="PORT", help="the dummy's serial port, e.g. /dev/ttyACM0"
    )
    p.add_argument(
        "--out", metavar="FILE", help="calibration file to write (default: per device id in ~/.config)"
    )
    p.add_argument("--joints", help="comma-separated joint names to calibrate (default: all six)")
    p.add_argument(
        "--points",
        type=number(2, 50, integer=True),
        default=3,
        help="angles per joint, spread over its range (default 3)",
    )
    p.add_argument(
        "--angles-deg",
        help="comma-separated angles to hold every chosen joint at, instead (default: the stepped sweep)",
    )
    p.add_argument(
        "--seconds",
        type=number(0.0, 600.0, above=True, unit="s"),
        default=1.0,
        help="averaging time per point (default 1 s)",
    )
    p.add_argument("--write-eeprom", action="store_true", help="also store the table in the dummy's EEPROM")
    p.add_argument(
        "--set-device-id",
        type=number(0, 0xFFFFFFFE, integer=True),
        metavar="N",
        help="give the dummy this id first (kept in EEPROM; default: keep its id)",
    )
    p.add_argument(
        "--params",
        metavar="FILE",
        help="hardware parameter file (default: $DUMMYARM_PARAMS, else the packaged params.toml)",
    )
    p.set_defaults(func=run)


def _floats(text: str) -> list[float]:
    try:
        return [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise DummyarmError(f"--angles-deg wants comma-separated numbers, not {text!r}") from None


def run(args: argparse.Namespace) -> int:
    from dummyarm.dummy.links.serial import SerialDummyLink

    params = hw.load(args.params)
    # option errors before the port opens and before anyone holds a joint for nothing
    angles_deg = _floats(args.angles_deg) if args.angles_deg else None
    if angles_deg is not None and len(angles_deg) < 2:
        raise DummyarmError(f"--angles-deg needs at least 2 angles for a fit; got {args.angles_deg!r}")
    if angles_deg is None and args.points < 2:
        raise DummyarmError(f"--points needs at least 2 angles per joint for a fit; got {args.points}")
    if not args.seconds > 0:
        raise DummyarmError(f"--seconds must be positive; got {args.seconds:g}")
    with SerialDummyLink(args.serial) as link:
        if args.set_device_id is not None:
            link.set_device_id(args.set_device_id)
        info = link.info
        device_id = info.device_id
        if device_id == model.UNSET_DEVICE_ID and not args.out:
            raise DummyarmError(
                "this dummy has no device id yet, so its calibration file cannot be named: "
                "give it one with --set-device-id N, or name the file with --out"
            )
        start = model.resolve(device_id, eeprom=link.read_calibration(), params=params)
        print(f"dummy {device_id} (firmware {info.firmware_version}, {info.rate_hz} Hz)")
        print(f"starting from the {start.source} calibration")
        cal = run_session(
            link,
            start,
            params,
            sys.stdin,
            sys.stdout,
            sys.stderr,
            joints=[n.strip() for n in args.joints.split(",")] if args.joints else None,
            points=args.points,
            angles_deg=angles_deg,
            seconds=args.seconds,
        )
        cal = model.Calibration(cal.joints, cal.source, device_id, None, cal.notes)
        path = model.save(cal, args.out or model.default_path(device_id))
        print(f"\nwrote {path}")
        if args.write_eeprom:
            link.write_calibration(cal.table())
            stored = model.from_eeprom(link.read_calibration(), device_id, params)
            worst = max(
                abs(a - b) / max(abs(a), 1e-12)
                for x, y in zip(cal.table(), stored.table(), strict=True)
                for a, b in zip(x, y, strict=True)
            )
            if worst > 1e-6:
                raise DummyarmError(f"the EEPROM read back differs from what was written (rel. {worst:.2g})")
            print("stored the table in the dummy's EEPROM and read it back")
    return 0
