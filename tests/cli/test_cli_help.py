"""Every sub-command explains itself: a description, help for every option, and examples
that the parser itself accepts; `finrocket-sim --version` names the installed version."""

from __future__ import annotations

import argparse
import shlex

import pytest

from finrocket_sim.cli import main
from finrocket_sim.cli.entry import build_parser
from finrocket_sim.core.version import __version__


def _commands(parser: argparse.ArgumentParser, path=()):
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, child in action.choices.items():
                yield (*path, name), child
                yield from _commands(child, (*path, name))


COMMANDS = dict(_commands(build_parser()))


def test_every_command_is_listed():
    # the top level's sub-commands and rig's three: nothing is left out of the walk
    assert {"run", "sweep", "identify", "report", "rig"} <= {p[0] for p in COMMANDS}
    assert {("rig", "drive"), ("rig", "emulate"), ("rig", "replay")} <= set(COMMANDS)


@pytest.mark.parametrize("path", sorted(COMMANDS), ids=" ".join)
def test_a_command_has_a_description_option_help_and_examples(path):
    parser = COMMANDS[path]
    assert parser.description and len(parser.description) > 30, path
    for action in parser._actions:
        if isinstance(action, (argparse._HelpAction, argparse._SubParsersAction)):
            continue
        assert action.help and action.help != argparse.SUPPRESS, (path, action.dest)
    text = parser.format_help()
    assert "examples:\n" in text and "%%" not in text, path
    examples = [line.strip() for line in text.split("examples:\n", 1)[1].splitlines()
                if line.strip()]
    assert examples and all(e.startswith("finrocket-sim " + " ".join(path)) for e in examples)
    for example in examples:  # each one parses as written (no unknown or bad option)
        args, unknown = build_parser().parse_known_args(shlex.split(example)[1:])
        # the deepest parser it reached is this command's (or, for rig, one of its own)
        assert not unknown and args.usage_prog.startswith("finrocket-sim " + " ".join(path))


def test_version(capsys):
    with pytest.raises(SystemExit) as end:
        main(["--version"])
    assert end.value.code == 0
    assert capsys.readouterr().out.strip() == f"finrocket-sim {__version__}"
