"""``identify LOG --window T0,T1``: a stretch of a log, read without cutting it, fits as the
log cut to the same rows would; a window that is no stretch of the log is one line, exit
2. And the ``uncertainty`` block identify.json reports agrees with itself."""

from __future__ import annotations

import json
import math
import re

import pytest
from scipy import stats

from finrocket_sim.cli import main
from finrocket_sim.ident.logdata import OUTPUT_NAMES
from finrocket_sim.ident.statistics import METHODS
from tests.ident.logs import synthetic_log

WINDOW = (0.3, 2.5)  # [s] of the log's 3 s: its step at 0.8 s and the settling after it


@pytest.fixture(scope="module")
def step_log(tmp_path_factory):
    """synth-log's 3 s pitch step at 100 Hz (301 rows), and the same log cut by hand to
    the rows of `WINDOW` (the header as it is, the rows' lines as they are)."""
    d = tmp_path_factory.mktemp("identwindow")
    log = d / "full" / "step.csv"
    log.parent.mkdir()
    synthetic_log(log, seconds=3.0, rate_hz=100, start_s=0.8)
    lines = log.read_text().splitlines(keepends=True)
    header = next(i for i, ln in enumerate(lines) if ln.startswith("t_s,"))
    rows = [ln for ln in lines[header + 1:]
            if WINDOW[0] <= float(ln.split(",")[0]) <= WINDOW[1]]
    cut = d / "cut" / "step.csv"  # the same name: the same log name in the outputs
    cut.parent.mkdir()
    cut.write_text("".join(lines[:header + 1] + rows))
    return log, cut, len(rows)


def _identify(capsys, log, out, *extra) -> dict:
    assert main(["identify", str(log), "--params", "fins.lift_slope", "--out", str(out),
                 "--no-plots", *extra]) == 0
    capsys.readouterr()
    return json.loads((out / "identify.json").read_text())


@pytest.fixture(scope="module")
def windowed(step_log, tmp_path_factory):
    """identify.json of the window of the whole log (its out folder beside it)."""
    log, _, _ = step_log
    out = tmp_path_factory.mktemp("identwindow_out") / "window"
    assert main(["identify", str(log), "--params", "fins.lift_slope", "--out", str(out),
                 "--no-plots", "--window", ",".join(map(str, WINDOW))]) == 0
    return json.loads((out / "identify.json").read_text()), out


def test_a_window_fits_as_the_log_cut_to_its_rows(step_log, windowed, tmp_path, capsys):
    log, cut, nrows = step_log
    got, out = windowed
    want = _identify(capsys, cut, tmp_path / "cut")
    assert got.pop("logs") == [str(log)] and want.pop("logs") == [str(cut)]
    assert got.pop("window_s") == list(WINDOW)
    assert got["uncertainty"]["samples"] == 6 * nrows  # the window's rows, all of them
    assert json.dumps(got, sort_keys=True) == json.dumps(want, sort_keys=True)  # every bit
    assert ((out / "identified.yaml").read_bytes()
            == (tmp_path / "cut" / "identified.yaml").read_bytes())


@pytest.mark.parametrize("window, match", [
    ("1", r"--window '1': write T0,T1 in seconds"),
    ("1,x", r"--window '1,x': write T0,T1"),
    ("2,1", r"--window '2,1': write T0,T1 in seconds of the log's t_s column, T0 before T1"),
    ("1,1", r"T0 before T1"),
    ("nan,2", r"T0 before T1"),
    ("0,700", r"--window '0,700': spans 700 s; identification takes at most 600 s a log"),
    ("-1,2", r"^--window -1,2: .*step\.csv, line \d+, column 't_s': the window starts at "
             r"-1\.0 s, before the log's first row \(0\.0 s\); allowed: a window within the "
             r"log's times"),
    ("1,5", r"^--window 1,5: .*the window ends at 5\.0 s, after the log's last row \(3\.0 s\); "
            r"allowed: a window within the log's times, 0\.0 to 3\.0 s"),
    ("1,1.05", r"6 data rows in --window 1,1\.05; identification needs at least 10: give a "
               r"longer window"),
])
def test_a_bad_window_is_one_line_naming_the_option(step_log, tmp_path, capsys, window,
                                                    match):
    log, _, _ = step_log
    code = main(["identify", str(log), "--params", "fins.lift_slope", "--out",
                 str(tmp_path / "o"), "--no-plots", f"--window={window}"])
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert code == 2 and "Traceback" not in err and len(lines) == 1, err
    assert re.search(match, lines[0].removeprefix("finrocket-sim: error: ")), lines[0]
    assert not (tmp_path / "o").exists()


def test_the_uncertainty_block_agrees_with_itself(windowed):
    """What identify.json's ``uncertainty`` says, checked against its estimates: the
    method, the samples (6 outputs a row), and per parameter the effective samples, which
    are m var_white / var by definition: so each half-width, over its t quantile (at the
    effective samples less the unknowns for the interval, at the degrees of freedom for
    the white one), gives them back."""
    report, _ = windowed
    unc = report["uncertainty"]
    assert unc["method"] in METHODS and unc["method"] == "newey-west"
    m = unc["samples"]
    assert m == 6 * 221 and report["dof"] == m - 1  # 221 rows, one unknown: no moving start
    assert set(unc["effective_samples"]) == set(report["estimates"])
    for key, est in report["estimates"].items():
        n_eff = unc["effective_samples"][key]
        assert n_eff == est["effective_samples"]
        half, white = est["ci95_half_width"], est["white_ci95_half_width"]
        assert half > 0 and white > 0 and 0 <= est["start_share"] <= 1
        sd = half / stats.t.ppf(0.975, n_eff - 1)
        sd_white = white / stats.t.ppf(0.975, report["dof"])
        assert n_eff == pytest.approx(m * sd_white ** 2 / sd ** 2, rel=1e-9)
        # this log's start is the mean of its rest rows: its error adds to the noise's, so
        # the interval is wider than the white formula's and worth fewer samples than m
        assert est["start_share"] > 0 and n_eff <= m and half >= white
        assert math.isclose(est["ci95"][1] - est["ci95"][0], 2 * half, rel_tol=1e-12)
    (name,) = unc["per_log"]
    assert name == "step" and unc["per_log"][name]["bandwidth_rows"] >= 0
    lag1 = unc["per_log"][name]["residual_lag1"]
    assert set(lag1) == set(OUTPUT_NAMES) and all(-1 <= v <= 1 for v in lag1.values())
