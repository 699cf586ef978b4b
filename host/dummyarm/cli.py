"""The `dummyarm` command: each area of the toolkit adds its subcommands here."""

from __future__ import annotations

import argparse
import importlib
import sys

from dummyarm import __version__
from dummyarm.errors import DummyarmError

# Modules that define `register(subparsers)`; each adds its own subcommands.
COMMAND_MODULES: tuple[str, ...] = (
    "dummyarm.dummy.protocol.cli",
    "dummyarm.dummy.calibration.cli",
    "dummyarm.capture.cli",
    "dummyarm.estimate.cli",
    "dummyarm.hardware.cli",
    "dummyarm.identify.cli",
    "dummyarm.twin.cli",  # after identify: it adds identify's --twin runner
    "dummyarm.reproduce.cli",
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="dummyarm", description=__doc__)
    parser.add_argument("--version", action="version", version=f"dummyarm {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except DummyarmError as e:
        print(f"dummyarm: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
