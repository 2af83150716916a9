"""User mistakes at the command line: exit 2, one message, no traceback, nothing lost."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

SCENARIO = Path(__file__).resolve().parents[2] / "scenarios" / "paper_pitch_step.yaml"


def run_cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "finrocket_sim", *map(str, args)],
                          capture_output=True, text=True, timeout=300, cwd=cwd)


def test_out_is_an_existing_file(tmp_path):
    f = tmp_path / "taken"
    f.write_text("keep me")
    for args in (("run", SCENARIO, "--backend", "linear", "--out", f),
                 ("analyze", "--out", f)):
        r = run_cli(*args)
        assert r.returncode == 2, (args, r.stderr)
        assert "Traceback" not in r.stderr and "existing file" in r.stderr
    assert f.read_text() == "keep me"


def test_report_errors_under_python_m(tmp_path):
    # under `python -m` the CLI module is __main__: its error classes must still be the
    # ones the sub-command modules raise (a traceback here once hid every user error)
    bad = tmp_path / "notes.txt"
    bad.write_text("not a trajectory\n")
    r = run_cli("compare", bad, "--reference", bad, "--out", tmp_path / "c")
    assert r.returncode == 2 and "Traceback" not in r.stderr
    r = run_cli("rig", "replay", bad)
    assert r.returncode == 2 and "Traceback" not in r.stderr


def test_update_only_never_drops_other_cases(tmp_path):
    bl = tmp_path / "regress.json"
    bl.write_text('{"broken": ')
    r = run_cli("regress", "--baselines", bl, "--update", "--only", "paper_pitch_step")
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert bl.read_text() == '{"broken": '  # untouched
