"""The `dummyarm` command: each area of the toolkit adds its subcommands here."""

from __future__ import annotations

import argparse
import contextlib
import importlib
import os
import sys

from dummyarm import __version__
from dummyarm.errors import DummyarmError

# Modules that define `register(subparsers)`, with the commands each adds to (in this order).
# A command line imports only its command's modules: `dummyarm decode` then starts without the
# estimators' solvers and MuJoCo (about 1 s of CPU in every process); help and an unknown
# command import all. tests/test_cli_help.py checks the table against what each module adds.
COMMAND_MODULES: dict[str, tuple[str, ...]] = {
    "dummyarm.dummy.protocol.cli": ("decode",),
    "dummyarm.dummy.calibration.cli": ("calibrate",),
    "dummyarm.capture.cli": ("capture", "replay", "export"),
    "dummyarm.estimate.cli": ("estimate",),
    "dummyarm.hardware.cli": ("hardware",),
    "dummyarm.identify.cli": ("identify",),
    "dummyarm.twin.cli": ("twin", "identify"),  # after identify: it adds identify's --twin runner
    "dummyarm.reproduce.cli": ("reproduce",),
}


class DefaultsHelpFormatter(argparse.HelpFormatter):
    """argparse's ArgumentDefaultsHelpFormatter, but silent where there is nothing to show: a
    default of None or False (a flag), or a help text that already says its default in words."""

    def _get_help_string(self, action: argparse.Action) -> str | None:
        text = action.help or ""
        if "default" in text.lower() or action.default is None or action.default is False:
            return text
        if not action.option_strings and action.nargs not in (argparse.OPTIONAL, argparse.ZERO_OR_MORE):
            return text
        if action.default == argparse.SUPPRESS:
            return text
        return f"{text} (default: %(default)s)"


def parsers(parser: argparse.ArgumentParser) -> list[argparse.ArgumentParser]:
    """The parser and every subcommand's parser below it."""
    found = [parser]
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for child in dict.fromkeys(action.choices.values()):  # aliases share a parser
                found += parsers(child)
    return found


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The whole parser, or (`command`) only what that command's modules add."""
    known = any(command in commands for commands in COMMAND_MODULES.values())
    parser = argparse.ArgumentParser(prog="dummyarm", description=__doc__)
    parser.add_argument("--version", action="version", version=f"dummyarm {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, commands in COMMAND_MODULES.items():
        if not known or command in commands:
            importlib.import_module(name).register(sub)
    for p in parsers(parser):
        p.formatter_class = DefaultsHelpFormatter
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    args = build_parser(argv[0] if argv else None).parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except DummyarmError as e:
        print(f"dummyarm: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:  # the reader of our output went away (`... | head`): not our error
        with contextlib.suppress(OSError):
            sys.stdout = open(os.devnull, "w")  # noqa: SIM115 - so the interpreter's last flush is quiet
        return 141


if __name__ == "__main__":
    sys.exit(main())
