"""The command line's shape: cheap start-up, every command's help, one exit-code mapping."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import pytest

from finrocket_sim.cli import entry
from finrocket_sim.cli import params as params_cli
from finrocket_sim.cli import rig as rig_cli
from finrocket_sim.core.errors import CheckFailed, NoDisplay, UserError

# runs the command line as `python -m finrocket_sim` does, then prints the loaded modules
WRAPPER = """
import json, runpy, sys
sys.argv = ["finrocket-sim", *sys.argv[1:]]
try:
    runpy.run_module("finrocket_sim", run_name="__main__", alter_sys=True)
except SystemExit as exc:
    code = exc.code
print("MODULES " + json.dumps(sorted(sys.modules)))
sys.exit(code)
"""
# what the parser and the parameter listing must not pay for at start-up
HEAVY = ("mujoco", "control", "matplotlib", "scipy", "dm_control")


# what the JSON reports of the linear analysis and the linearization must not pay for:
# python-control imports scipy.signal and matplotlib, 1.2-1.4 s of a 1.6-2.0 s command
NOT_FOR_ANALYSIS = ("control", "scipy.signal", "matplotlib")


def all_loaded_modules(*args: str) -> set[str]:
    r = subprocess.run([sys.executable, "-c", WRAPPER, *args], capture_output=True,
                       text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    line = r.stdout.strip().splitlines()[-1]
    assert line.startswith("MODULES "), r.stdout
    return set(json.loads(line.removeprefix("MODULES ")))


def loaded_modules(*args: str) -> set[str]:
    """The top-level packages a command line loaded."""
    return {m.split(".")[0] for m in all_loaded_modules(*args)}


@pytest.mark.parametrize("args", [("--help",), ("params", "--preset", "paper")])
def test_start_up_loads_no_heavy_dependency(args):
    loaded = loaded_modules(*args)
    assert "finrocket_sim" in loaded  # the wrapper did run the command line
    assert not loaded & set(HEAVY), sorted(loaded & set(HEAVY))


@pytest.mark.parametrize("args", [("analyze", "--json"),
                                  ("linearize", "--config", "rig", "--json")])
def test_json_reports_load_no_python_control(args):
    loaded = all_loaded_modules(*args)
    assert "finrocket_sim.linear.analysis" in loaded  # it did the analysis
    heavy = {m for m in loaded for h in NOT_FOR_ANALYSIS if m == h or m.startswith(h + ".")}
    assert not heavy, sorted(heavy)


def test_the_wrapper_sees_heavy_modules_when_they_are_loaded(tmp_path):
    # the checks above can fail: the plots need python-control and matplotlib, and show it
    loaded = all_loaded_modules("analyze", "--out", str(tmp_path / "plots"))
    assert {"control", "scipy.signal", "matplotlib"} <= loaded


def _sub_commands():
    parser = entry.build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    rig = sub.choices["rig"]
    verbs = next(a for a in rig._actions if a.dest == "rig_command")
    return [[name] for name in sub.choices] + [["rig", v] for v in verbs.choices]


@pytest.mark.parametrize("words", _sub_commands(), ids=" ".join)
def test_every_sub_command_has_help(words, capsys):
    with pytest.raises(SystemExit) as info:
        entry.main([*words, "--help"])
    assert info.value.code == 0
    assert capsys.readouterr().out.startswith(f"usage: finrocket-sim {' '.join(words)}")


def test_every_command_module_is_registered_once():
    parser = entry.build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    assert len(sub.choices) == len(entry.COMMANDS)
    assert set(rig_cli.VERBS) == set(
        next(a for a in sub.choices["rig"]._actions if a.dest == "rig_command").choices)


@pytest.mark.parametrize("exc, code", [
    (UserError("bad key"), 2), (CheckFailed("drift"), 1), (NoDisplay("no GL"), 3),
    (OSError(13, "Permission denied", "/x"), 2), (KeyboardInterrupt(), 130),
    (entry.Terminated(), 143),  # 128 + the signal number, as a shell reports it
])
def test_exit_status_of_each_error_kind(exc, code, capsys):
    assert entry.exit_status(exc) == code
    err = capsys.readouterr().err
    assert err.startswith("finrocket-sim: ") and err.count("\n") == 1  # one line


def test_a_bug_is_not_turned_into_an_exit_code(capsys):
    assert entry.exit_status(ZeroDivisionError("bug")) is None
    assert capsys.readouterr().err == ""


def test_sigterm_during_a_command_exits_143(monkeypatch, capsys):
    def terminated_while_running(args):
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(5)  # the handler interrupts this; the test fails if it does not
        return 0

    monkeypatch.setattr(params_cli, "run", terminated_while_running)
    before = signal.getsignal(signal.SIGTERM)
    t0 = time.monotonic()
    assert entry.main(["params"]) == 143
    assert time.monotonic() - t0 < 4.0  # interrupted, not slept through
    assert "terminated" in capsys.readouterr().err
    assert signal.getsignal(signal.SIGTERM) == before  # the caller's handler is back
