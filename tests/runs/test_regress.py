"""`finrocket-sim regress`: the shipped baselines hold, an altered one fails by name.

The full suite runs once (the CLI on the clean checkout's baselines/regress.json, about
10 s); the drift and error cases run a one-case subset (``--only``).
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from finrocket_sim.cli import main
from finrocket_sim.runs import regress as R

CASE = "pitch_step_30deg"  # 13 s ideal run, ~0.5 s


@pytest.mark.slow
def test_shipped_baselines_pass_on_a_clean_checkout(capsys, tmp_path):
    assert R.default_baselines().is_file()
    assert main(["regress", "--out", str(tmp_path / "check")]) == 0
    out = capsys.readouterr().out
    assert "within tolerance" in out
    doc = json.loads(R.default_baselines().read_text())
    assert doc["format"] == R.FORMAT
    assert doc["suite"] == [R.case_name(s, c) for s, c in R.SUITE]
    cases = {k.split("/")[0] for k in doc["metrics"]}
    assert cases == set(doc["suite"])  # every case has metrics
    for figure in ("peak", "steady_state", "settling_time_s"):
        assert f"paper_pitch_step/linear/pitch/{figure}" in doc["metrics"]
        assert f"paper_pitch_step/nonlinear/pitch/{figure}" in doc["metrics"]
    assert "paper_roll_step/linear_vs_nonlinear/roll/phidot_deg_s/nrmse_fit_pct" \
        in doc["metrics"]


@pytest.fixture
def baselines_copy(tmp_path):
    d = tmp_path / "baselines"
    d.mkdir()
    shutil.copy(R.default_baselines(), d / "regress.json")
    return d


def test_an_altered_baseline_fails_and_names_the_metric(baselines_copy, capsys):
    path = baselines_copy / "regress.json"
    doc = json.loads(path.read_text())
    key = f"{CASE}/nonlinear/pitch/steady_state"
    doc["metrics"][key] *= 1.01  # 1 %: far outside 1e-4
    path.write_text(json.dumps(doc))
    out = baselines_copy.parent / "check"
    assert main(["regress", "--baselines", str(baselines_copy), "--only", CASE,
                 "--out", str(out)]) == 1
    cap = capsys.readouterr()
    assert key in cap.out and "baseline" in cap.out and "tolerance" in cap.out
    assert "1 of" in cap.err and "--update" in cap.err
    # the failed check's folder: every metric of the case, the drifted one named
    summary = json.loads((out / "summary.json").read_text())
    assert summary["drifted"] == [key] and summary["passed"] is False
    assert set(summary["metrics"]) == {k for k in doc["metrics"] if k.startswith(CASE + "/")}
    m = summary["metrics"][key]
    assert m["baseline"] == doc["metrics"][key] and m["drifted"]
    assert m["rtol"] == R.tolerance(key)[0] and "differs by" in m["reason"]
    assert not any(v["drifted"] for k, v in summary["metrics"].items() if k != key)
    man = json.loads((out / "manifest.json").read_text())
    assert man["complete"] and man["command"] == "regress"
    assert {f["name"] for f in man["files"]} >= {"summary.json", "report.html"}


def test_unaltered_subset_passes_and_update_rewrites(baselines_copy, tmp_path, capsys):
    assert main(["regress", "--baselines", str(baselines_copy), "--only", CASE,
                 "--out", str(tmp_path / "check")]) == 0
    assert json.loads((tmp_path / "check" / "summary.json").read_text())["passed"] is True
    fresh = tmp_path / "fresh.json"
    assert main(["regress", "--update", "--baselines", str(fresh), "--only", CASE]) == 0
    m = R.load_baselines(fresh)
    assert m and all(k.startswith(CASE + "/") for k in m)
    assert main(["regress", "--baselines", str(fresh), "--only", CASE,
                 "--out", str(tmp_path / "check")]) == 0
    # same code, same bytes: the baselines carry no time stamps or timings
    first = fresh.read_text()
    assert main(["regress", "--update", "--baselines", str(fresh), "--only", CASE]) == 0
    assert fresh.read_text() == first


def test_missing_or_invalid_baselines_are_user_errors(tmp_path, capsys):
    assert main(["regress", "--baselines", str(tmp_path / "nothing")]) == 2
    assert "--update" in capsys.readouterr().err
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    assert main(["regress", "--baselines", str(bad)]) == 2
    assert "not valid JSON" in capsys.readouterr().err
    bad.write_text(json.dumps({"format": R.FORMAT, "metrics": {}}))
    assert main(["regress", "--baselines", str(bad)]) == 2
    assert main(["regress", "--only", "no_such_case"]) == 2
    # --update writes the baselines alone: no folder of a check
    assert main(["regress", "--update", "--baselines", str(tmp_path / "x.json"), "--only",
                 CASE, "--out", str(tmp_path / "check")]) == 2
    assert not (tmp_path / "x.json").exists() and not (tmp_path / "check").exists()


def test_the_default_folder_is_named_after_the_baselines(tmp_path):
    assert R.out_name(Path("baselines/regress.json")) == "baselines"
    assert R.out_name(tmp_path / "mine.json") == "mine"


def test_suite_is_deterministic():
    a, _ = R.run_suite(only=[CASE])
    b, _ = R.run_suite(only=[CASE])
    assert a == b  # bit for bit on one machine


def test_tolerance_classes_and_checks():
    assert R.tolerance("c/linear/pitch/peak")[:2] == (1e-6, 1e-9)
    assert R.tolerance("c/nonlinear/pitch/peak")[:2] == (1e-4, 1e-9)
    assert R.tolerance("c/nonlinear/pitch/settling_time_s")[1] == 1e-3
    assert R.tolerance("c/linear_vs_nonlinear/pitch/theta_deg/nrmse_fit_pct")[2] == "fit"
    base = {"c/nonlinear/pitch/peak": -10.0, "c/nonlinear/pitch/settling_time_s": None,
            "c/linear/pitch/peak": 1.0}
    ok = {"c/nonlinear/pitch/peak": -10.0009, "c/nonlinear/pitch/settling_time_s": None,
          "c/linear/pitch/peak": 1.0 + 5e-7}
    assert R.compare_metrics(base, ok) == []
    bad = {"c/nonlinear/pitch/peak": -10.002, "c/nonlinear/pitch/settling_time_s": 3.0,
           "c/new/pitch/peak": 1.0}
    drifts = {d.path: d.reason for d in R.compare_metrics(base, bad)}
    assert set(drifts) == {"c/nonlinear/pitch/peak", "c/nonlinear/pitch/settling_time_s",
                           "c/linear/pitch/peak", "c/new/pitch/peak"}
    assert "one side" in drifts["c/nonlinear/pitch/settling_time_s"]
    assert "missing" in drifts["c/linear/pitch/peak"]
    assert "new metric" in drifts["c/new/pitch/peak"]
    assert "c/nonlinear/pitch/peak" in R.format_drifts(R.compare_metrics(base, bad))
