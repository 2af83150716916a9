"""Floquet multipliers of the spinning closed loop (finrocket_sim/runs/floquet.py).

Quick: on the ``ideal`` rig with no fin bias (the same at every roll angle) the
finite-difference monodromy's multipliers are the control/spin.py model's, and the step
study's error estimate is small; the report is plain JSON. Slow: on ``rig`` with fin zero
errors of +-1 deg, the largest multiplier predicts the measured decay of a 1 deg pitch
disturbance within 10 %.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from finrocket_sim.control.files import load_controller
from finrocket_sim.core.shipped import shipped
from finrocket_sim.params.presets import load_preset
from finrocket_sim.runs import floquet

RATE = math.radians(720.0)  # 0.5 s a turn: 50 samples of the 100 Hz LQR


@pytest.fixture(scope="module")
def lqr():
    p = load_preset("paper")
    return load_controller(shipped("controllers") / "lqr.yaml", p), p


@pytest.fixture(scope="module")
def symmetric(lqr):
    """The ideal rig, no fin bias: the report at the default step and half of it."""
    ctl, p = lqr
    case = floquet.SpinCase(ctl, p, RATE, fin_bias=(0.0, 0.0, 0.0, 0.0), config="ideal")
    return case, floquet.step_study(case)


def _matched(a: np.ndarray, b: np.ndarray) -> float:
    """Largest distance from a value of a to the nearest of b (both ways)."""
    return max(max(float(np.min(np.abs(b - z))) for z in a),
               max(float(np.min(np.abs(a - z))) for z in b))


def test_symmetric_rig_matches_the_spin_model(symmetric):
    """The spin model's (closed-loop transition per sample)^N against the monodromy by
    finite differences of the nonlinear loop: two routes, one linear and time-invariant in
    the roll-resolved frame, one a flight. Measured 8e-6 apart at 720 deg/s; the bound
    1e-4 leaves room for the orbit not quite settled (its closure after 2 s, 7e-4 scaled,
    moves the linearization point) and is 1000 x below what the model without the
    resolver's lag is off by (0.105), 100 x below the paper's analytic plant (9e-3)."""
    case, study = symmetric
    fd = study["multipliers"]
    model = floquet.spin_model_multipliers(case)
    assert model.size == fd["others"].size  # the roll angle is the one extra state
    assert _matched(fd["others"], model) < 1e-4
    # the roll angle alone is neutral: nothing in a roll-rate loop sees it jump
    assert abs(fd["roll_phase"] - 1.0) < 1e-6
    assert 0.3 < abs(fd["largest"]) < 0.9  # a loop that damps, and not trivially


def test_step_study_on_the_symmetric_rig(symmetric):
    """Central differences on a smooth map: halving the step moves the multipliers by
    3/4 of the O(h^2) error, measured 2.3e-9 at the default 1e-4 (error estimate 3e-9);
    the bound 1e-6 is 300 x that and 100 x below the spin-model bound above, and a
    one-sided difference, whose O(h) error halves with the step (a change near 1e-4 x the
    map's curvature), would not pass it."""
    _, study = symmetric
    assert study["error_estimate"] < 1e-6
    assert study["max_change"] > 0.0  # the two steps were flown apart


def test_whole_period_and_a_settled_orbit_required(lqr):
    ctl, p = lqr
    case = floquet.SpinCase(ctl, p, math.radians(700.0))
    with pytest.raises(ValueError, match="whole number"):
        case.period_samples  # noqa: B018 (the property raises)
    assert floquet.SpinCase(ctl, p, math.radians(1200.0)).period_samples == 30
    with pytest.raises(ValueError, match="settle"):
        floquet.SpinCase(ctl, p, RATE, settle=0.0)


def test_report_is_plain_json(lqr, monkeypatch, symmetric):
    """floquet_report's figures are plain floats and lists (the CLI dumps them as they
    are); the flights are the fixture's, handed in through the study it calls."""
    ctl, p = lqr
    case, study = symmetric
    monkeypatch.setattr(floquet, "step_study", lambda c, step: study)
    r = floquet.floquet_report(ctl, p, RATE, fin_bias=case.fin_bias, config="ideal")
    back = json.loads(json.dumps(r))
    assert back == r
    assert r["period_samples"] == 50 and r["period_s"] == pytest.approx(0.5)
    assert r["largest_magnitude"] == pytest.approx(abs(study["multipliers"]["largest"]))
    assert r["predicted_decay_per_period"] == r["largest_magnitude"]
    assert len(r["multipliers"]["re"]) == len(r["states"]) - 1
    assert r["fin_bias_deg"] == [0.0, 0.0, 0.0, 0.0] and r["stable"]


def test_entry_point_prints_the_figures(lqr, monkeypatch, symmetric, capsys):
    """``python -m finrocket_sim.runs.floquet``: the report's figures, printed (the
    report itself from the fixture's flights, as above)."""
    _, study = symmetric
    monkeypatch.setattr(floquet, "step_study", lambda c, step: study)
    assert floquet.main(["--rate", "720", "--config", "ideal", "--bias", "0", "0", "0",
                         "0"]) == 0
    out = capsys.readouterr().out
    assert "period 0.5 s (50 samples)" in out
    assert f"largest |multiplier| {abs(study['multipliers']['largest']):.4f}" in out


@pytest.mark.slow
@pytest.mark.parametrize("rate_deg_s", [720.0, 1200.0])
def test_largest_multiplier_predicts_the_measured_decay(lqr, rate_deg_s):
    """The check of docs/floquet.md on the nonlinear rig (friction, servo slew, stall, IMU
    noise) with fin zero errors of +-1 deg: the envelope of a 1 deg pitch disturbance
    decays per roll period as the largest Floquet multiplier says, within 10 %.

    Measured: 720 deg/s, |lambda| 0.458, decay 0.479 fitted over 15 periods, 4.4 % apart;
    1200 deg/s, 0.790 and 0.799, 1.2 %. Why 10 %: the bearings' dry friction makes the map
    piecewise smooth, and |lambda| moves by 1 to 2 % with the step (0.453 to 0.465 over
    steps 2.5e-5 to 1e-3 at 720 deg/s; 0.790 to 0.808 at 1200); the envelope beats (at
    720 deg/s the two largest pairs, 0.46 and 0.44, turn 66 deg apart per period) and fits
    over a single beat range from 0.43 to 0.48. The symmetric ideal rig's multiplier
    (0.544 at 720 deg/s) is 13.6 % from the rig's measured decay and would fail."""
    ctl, p = lqr
    case = floquet.SpinCase(ctl, p, math.radians(rate_deg_s))
    predicted = abs(floquet.multipliers(floquet.monodromy(case))["largest"])
    measured = floquet.measure_decay(case)["envelope"]["decay_per_period"]
    assert predicted < 1.0
    assert abs(measured - predicted) / predicted < 0.10, (predicted, measured)
