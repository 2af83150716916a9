"""The `params` and `analyze` commands, as a user runs them."""

from __future__ import annotations

import json
import re
import subprocess
import sys

import pytest

from finrocket_sim.cli import main
from finrocket_sim.params import paper


def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "finrocket_sim", *args],
                          capture_output=True, text=True, timeout=300)


def test_analyze_json_schema_and_numbers():
    r = run_cli("analyze", "--preset", "paper", "--json")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    for axis in ("pitch", "yaw", "roll"):
        m = out["margins"][axis]
        assert set(m) >= {"gm_db", "pm_deg", "wc_rad_s", "dm_ms"}
        # 1 %: the paper's printed DM is 0.7 % above PM / w_c of its own PM and w_c
        # (test_margins pins every figure to its printed digits; this checks the command)
        assert m["pm_deg"] == pytest.approx(paper.MARGINS[axis]["pm_deg"], rel=0.01)
        assert m["dm_ms"] == pytest.approx(paper.MARGINS[axis]["dm_ms"], rel=0.01)
    assert out["margins"]["roll"]["gm_db"] is None
    assert len(out["A"]) == 12 and len(out["A"][0]) == 12
    assert len(out["B"]) == 12 and len(out["B"][0]) == 4
    assert out["state_names"][7] == "theta" and out["input_names"] == [
        "delta1", "delta2", "delta3", "delta4"]


def test_analyze_writes_plots(tmp_path, capsys):
    assert main(["analyze", "--out", str(tmp_path)]) == 0
    text = capsys.readouterr().out
    assert "phase margin" in text and "paper" in text
    for name in ("step_responses.png", "bode.png", "nyquist.png"):
        assert (tmp_path / name).stat().st_size > 10_000
    # the table prints the figures of summary.json under its names, to its 4 digits
    summary = json.loads((tmp_path / "summary.json").read_text())
    for axis, block in re.findall(r"^ (pitch|yaw|roll)\n((?:  .*\n){4})", text, re.M):
        for key, ours in re.findall(r" (pm_deg|wc_rad_s|gm_db|dm_ms) +(\S+)", block):
            want = summary["margins"][axis][key]
            assert (ours == "none" and want is None) or float(ours) == pytest.approx(
                want, rel=5e-4), (axis, key)


def test_params_prints_units(capsys):
    assert main(["params", "--preset", "paper"]) == 0
    text = capsys.readouterr().out
    assert "kg m^2" in text and "m/s" in text and "J_xx / J_yy" in text


def test_bad_preset_is_exit_2_without_traceback(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\nair: {}\n")
    r = run_cli("params", "--preset", str(bad))
    assert r.returncode == 2
    assert "Traceback" not in r.stderr and str(bad) in r.stderr
