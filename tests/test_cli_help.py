"""Every option and argument of every `dummyarm` subcommand says what it is and what its default is."""

from __future__ import annotations

import argparse
import importlib
import io
import subprocess
import sys
from contextlib import redirect_stdout

import pytest
from dummyarm.cli import COMMAND_MODULES, build_parser, parsers

FLAGS = (
    argparse._StoreTrueAction,
    argparse._StoreFalseAction,
    argparse._StoreConstAction,
    argparse._CountAction,
)
META = (argparse._HelpAction, argparse._VersionAction, argparse._SubParsersAction)


def _actions() -> list[tuple[str, argparse.ArgumentParser, argparse.Action]]:
    found = []
    for p in parsers(build_parser()):
        required_groups = {
            id(a) for g in p._mutually_exclusive_groups if g.required for a in g._group_actions
        }
        for a in p._actions:
            if not isinstance(a, META):
                found.append((p.prog, p, a, id(a) in required_groups))
    return found


def test_the_walk_reaches_every_subcommand():
    progs = {prog for prog, *_ in _actions()}
    for expected in (
        "dummyarm capture",
        "dummyarm replay",
        "dummyarm export",
        "dummyarm twin run",
        "dummyarm identify",
    ):
        assert expected in progs


@pytest.mark.parametrize(
    "prog,parser,action,in_required_group", _actions(), ids=lambda v: v if isinstance(v, str) else ""
)
def test_every_option_has_help_and_shows_its_default(prog, parser, action, in_required_group):
    name = "/".join(action.option_strings) or action.dest
    assert action.help, f"{prog} {name}: no help text"
    text = parser.formatter_class(prog)._get_help_string(action)
    if isinstance(action, FLAGS) or action.required or in_required_group:
        return  # a flag's default is off; a required argument has none
    if not action.option_strings and action.nargs not in (argparse.OPTIONAL, argparse.ZERO_OR_MORE):
        return  # a positional argument is always given
    assert "default" in text.lower(), f"{prog} {name}: the help does not say the default ({action.default!r})"


def test_help_prints_the_default_of_target_mm():
    out = io.StringIO()
    with redirect_stdout(out), pytest.raises(SystemExit):
        build_parser().parse_args(["identify", "--help"])
    text = " ".join(out.getvalue().split())
    assert "l_h1 (mm) (default: 5.0)" in text
    assert "--seed SEED the twin's noise seed (default: 0)" in text


def test_each_module_adds_the_commands_the_table_says_and_a_command_imports_only_its_own():
    registered = argparse.ArgumentParser().add_subparsers()
    for name, commands in COMMAND_MODULES.items():
        before = set(registered.choices)
        importlib.import_module(name).register(registered)
        added = set(registered.choices) - before
        assert added <= set(commands) and added, f"{name} adds {sorted(added)}"
    whole = {prog.split()[1] for prog, *_ in _actions() if len(prog.split()) > 1}
    assert whole == {c for commands in COMMAND_MODULES.values() for c in commands}
    # the same command line, through the parser of its command alone, in a fresh interpreter
    code = (
        "import sys; from dummyarm.cli import build_parser; "
        "a = build_parser('decode').parse_args(['decode', 'x.bin']); "
        "print(a.command, 'dummyarm.estimate.api' in sys.modules, 'mujoco' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.split() == ["decode", "False", "False"]
