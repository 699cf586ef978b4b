"""The `dummyarm` command: each area of the toolkit adds its subcommands here."""

from __future__ import annotations

import argparse
import contextlib
import importlib
import os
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


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="dummyarm", description=__doc__)
    parser.add_argument("--version", action="version", version=f"dummyarm {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(sub)
    for p in parsers(parser):
        p.formatter_class = DefaultsHelpFormatter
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
    except BrokenPipeError:  # the reader of our output went away (`... | head`): not our error
        with contextlib.suppress(OSError):
            sys.stdout = open(os.devnull, "w")  # noqa: SIM115 - so the interpreter's last flush is quiet
        return 141


if __name__ == "__main__":
    sys.exit(main())
