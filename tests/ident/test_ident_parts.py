"""The identification's parts: parameter keys, the statistics, the simulation of a log,
the identified preset, and the command line's handling of bad input."""

from __future__ import annotations

import argparse

import numpy as np
import pytest
import yaml
from scipy import stats

from finrocket_sim.cli import identify as identify_cli
from finrocket_sim.core.errors import UserError, exit_code
from finrocket_sim.ident import load_log, resolve_parameters
from finrocket_sim.ident.parameters import cases_for
from finrocket_sim.ident.statistics import uncertainty
from finrocket_sim.params import load_preset
from tests.ident.logs import synthetic_log


@pytest.fixture(scope="module")
def paper():
    return load_preset("paper")


def _run(argv):
    ap = argparse.ArgumentParser()
    identify_cli.register(ap.add_subparsers(dest="command"))
    return identify_cli.run(ap.parse_args(["identify", *argv]))


# --- parameters --------------------------------------------------------------------
def test_keys_resolve_to_si_values_and_units(paper):
    free = resolve_parameters(["fins.lift_slope", "gimbal.roll.coulomb", "scale.drag",
                               "air.speed"], paper)
    got = {f.key: (f.initial, f.unit, f.kind) for f in free}
    assert got["fins.lift_slope"] == (paper.fins.lift_slope, "1/rad", "model")
    assert got["gimbal.roll.coulomb"] == (paper.gimbal.roll.coulomb, "N m", "model")
    assert got["scale.drag"] == (1.0, "-", "scale")
    assert got["air.speed"] == (paper.air.speed, "m/s", "wind")
    # the sliding friction may not pass the (fixed) static friction
    assert free[1].upper == paper.gimbal.roll.static


@pytest.mark.parametrize("key, words", [
    ("fins.lift_slop", "unknown parameter"),
    ("gimbal.roll", "unknown parameter"),
    ("servo.rate_limit", "slew limit"),
    ("parts.race_mass", "CM off the pivot"),
    ("imu.gyro_noise", "IMU output model"),
])
def test_bad_keys_are_user_errors(paper, key, words):
    with pytest.raises(UserError, match=words):
        resolve_parameters([key], paper)


def test_lift_slope_case_keeps_the_table_on_the_lift_line(paper):
    (case,) = cases_for(resolve_parameters(["fins.lift_slope"], paper), paper,
                        np.array([[3.0]]))
    f = case.params.fins
    assert f.stall_cl[0] / f.stall_alpha[0] == pytest.approx(3.0, rel=1e-12)
    assert f.stall_cl[1:] == paper.fins.stall_cl[1:]


# --- statistics --------------------------------------------------------------------
def test_intervals_match_the_closed_form_of_a_straight_line_fit():
    """For y = a + b x + noise, textbook regression gives se(b) = s / sqrt(sum (x - mean)^2)
    with s^2 = RSS / (m - 2)."""
    rng = np.random.default_rng(3)
    x = np.linspace(0, 10, 50)
    y = 2.0 + 0.5 * x + rng.normal(0, 0.3, x.size)
    jac = np.column_stack([np.ones_like(x), x])
    coef, *_ = np.linalg.lstsq(jac, y, rcond=None)
    res = jac @ coef - y
    u = uncertainty(jac, res, np.ones(2))
    s = np.sqrt(res @ res / (x.size - 2))
    se_b = s / np.sqrt(np.sum((x - x.mean()) ** 2))
    assert u.ci95[1] == pytest.approx(stats.t.ppf(0.975, x.size - 2) * se_b, rel=1e-10)
    # the correlation of intercept and slope: -mean(x) / sqrt(mean(x^2))
    assert u.correlation[0, 1] == pytest.approx(-x.mean() / np.sqrt(np.mean(x**2)),
                                                rel=1e-10)


def test_intervals_cover_the_truth_95_percent_of_the_time():
    """Monte Carlo over 2000 noise draws of a linear problem: coverage 95 % +- 1 % (the
    binomial spread of 2000 draws is 0.5 %)."""
    rng = np.random.default_rng(7)
    x = np.linspace(-1, 1, 30)
    jac = np.column_stack([np.ones_like(x), x, x**2])
    truth = np.array([1.0, -2.0, 0.5])
    scale = np.array([2.0, 1.0, 0.5])  # scaled parameters: value = scale * z
    hits = 0
    for _ in range(2000):
        y = jac @ truth + rng.normal(0, 0.1, x.size)
        js = jac * scale
        z, *_ = np.linalg.lstsq(js, y, rcond=None)
        u = uncertainty(js, js @ z - y, scale)
        hits += np.sum(np.abs(z * scale - truth) <= u.ci95)
    assert hits / 6000 == pytest.approx(0.95, abs=0.01)


# --- the simulation of a log -------------------------------------------------------
@pytest.fixture(scope="module")
def paper_log(tmp_path_factory):
    """A short synthetic log of the unchanged preset (pitch step)."""
    d = tmp_path_factory.mktemp("identparts")
    out = synthetic_log(d / "step.csv", seconds=1.5, rate_hz=100, start_s=0.3)
    return out


def test_the_preset_reproduces_its_own_log_to_the_noise(paper, paper_log):
    """The model over the log's commands leaves only the IMU's white noise: per channel
    the residual's deviation is the preset's noise within the chi-square spread of 150
    samples (+-12 % at three deviations) plus the initial state's averaging error."""
    from finrocket_sim.ident.simulate import simulate_log

    log = load_log(paper_log)
    (case,) = cases_for(resolve_parameters(["scale.drag"], paper), paper, np.array([[1.0]]))
    out = simulate_log(log, [case], paper)[0]
    e = out - log.outputs
    sigma = np.array([paper.imu.attitude_noise] * 3 + [paper.imu.gyro_noise] * 3)
    assert np.std(e[1:], axis=0) == pytest.approx(sigma, rel=0.15)


def test_identify_writes_a_loadable_identified_preset(paper_log, tmp_path, capsys):
    out = tmp_path / "out"
    assert _run([str(paper_log), "--params", "fins.lift_slope", "--out", str(out),
                 "--no-plots", "--json"]) == 0
    report = yaml.safe_load(capsys.readouterr().out)  # JSON is YAML
    est = report["estimates"]["fins.lift_slope"]
    assert set(est) >= {"value", "unit", "initial", "ci95"}
    assert est["ci95"][0] <= est["value"] <= est["ci95"][1]
    assert set(report) >= {"fit_before", "fit_after", "cost_before", "cost_after"}
    ident = load_preset(out / "identified.yaml")
    assert ident.fins.lift_slope == pytest.approx(est["value"], rel=1e-12)
    doc = yaml.safe_load((out / "identified.yaml").read_text())
    assert doc["fins"]["lift_slope"]["source"] == "identified"
    assert "step" in doc["fins"]["lift_slope"]["note"]


@pytest.mark.parametrize("argv, words", [
    (["--params", "fins.lift_slope"], "at least one rig log"),
    (["LOG"], "needs --params"),
    (["LOG", "--params", "fins.nope"], "unknown parameter 'fins.nope'"),
    (["LOG", "--params", "fins.lift_slope", "--bounds", "fins.lift_slope=1"], "KEY=LOW:HIGH"),
    (["LOG", "--params", "fins.lift_slope", "--bounds", "fins.lift_slope=5:9"],
     "outside its bounds"),
    (["/nonexistent/log.csv", "--params", "fins.lift_slope"], "cannot read the rig log"),
])
def test_bad_input_is_one_line_with_exit_code_2(paper_log, argv, words, tmp_path):
    argv = [str(paper_log) if a == "LOG" else a for a in argv]
    with pytest.raises(UserError, match=words) as info:
        _run([*argv, "--out", str(tmp_path / "o"), "--no-plots"])
    assert "\n" not in str(info.value)
    assert exit_code(info.value) == 2


def test_a_file_that_is_not_a_rig_log_is_a_user_error(tmp_path):
    bad = tmp_path / "x.csv"
    bad.write_text("t,theta\n0,1\n")
    with pytest.raises(UserError, match="x.csv"):
        load_log(bad)
