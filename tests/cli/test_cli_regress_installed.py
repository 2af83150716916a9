"""`regress` from an installed package (no checkout beside it) never rewrites the
baselines installed with it, and says how to keep baselines of one's own."""

from __future__ import annotations

import json

from finrocket_sim.cli import main
from finrocket_sim.runs import regress as R
from tests.cli.messages import one_message

CASE = "pitch_step_30deg"  # one ideal 13 s case, about a second


def test_update_outside_a_checkout_is_refused_before_anything_is_written(monkeypatch,
                                                                          capsys):
    monkeypatch.setattr(R, "in_checkout", lambda: False)
    before = R.default_baselines().read_bytes()
    assert main(["regress", "--update", "--only", "lqr_pitch_step"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "would write into the installed package" in err[0]
    assert "--baselines PATH" in err[0]
    assert R.default_baselines().read_bytes() == before


def test_a_drift_outside_a_checkout_points_at_baselines_of_ones_own(monkeypatch, capsys,
                                                                     tmp_path):
    # the installed package's baselines, one metric 1 % off (as a release whose physics
    # moved since): the check drifts, and --update, which it would once suggest, is refused
    installed = tmp_path / "site-packages" / "regress.json"
    installed.parent.mkdir()
    doc = json.loads(R.default_baselines().read_text())
    doc["metrics"][f"{CASE}/nonlinear/pitch/steady_state"] *= 1.01
    installed.write_text(json.dumps(doc))
    monkeypatch.setattr(R, "in_checkout", lambda: False)
    monkeypatch.setattr(R, "default_baselines", lambda: installed)
    code = main(["regress", "--only", CASE, "--out", str(tmp_path / "check")])
    line = one_message(capsys.readouterr().err, code, 1)
    assert "1 of 18 metrics checked drifted" in line and "--baselines PATH" in line, line
    assert "run `finrocket-sim regress --update`" not in line, line
    # the advice followed: a file of one's own, made and then checked, the shipped one kept
    before = installed.read_bytes()
    mine = tmp_path / "mine.json"
    assert main(["regress", "--update", "--baselines", str(mine), "--only", CASE]) == 0
    assert main(["regress", "--baselines", str(mine), "--only", CASE, "--out",
                 str(tmp_path / "again")]) == 0
    assert installed.read_bytes() == before


def test_a_missing_baseline_file_says_how_to_make_that_file(monkeypatch, capsys, tmp_path):
    # a file of one's own that is not there yet: the --update that writes it
    mine = tmp_path / "mine.json"
    code = main(["regress", "--only", CASE, "--baselines", str(mine)])
    line = one_message(capsys.readouterr().err, code, 2)
    assert f"regress --update --baselines {mine}` to create it" in line, line
    # the installed package's own file gone: not --update (refused there), a file of one's own
    monkeypatch.setattr(R, "in_checkout", lambda: False)
    monkeypatch.setattr(R, "default_baselines", lambda: tmp_path / "gone" / "regress.json")
    code = main(["regress", "--only", CASE])
    line = one_message(capsys.readouterr().err, code, 2)
    assert "--baselines PATH" in line and "regress --update`" not in line, line
    assert not mine.exists()
