"""The paper's published stability numbers, reproduced within 1 %."""

from __future__ import annotations

import json
import math

import control
import numpy as np
import pytest

from finrocket_sim.core.step_figures import step_figures
from finrocket_sim.linear import analysis
from finrocket_sim.linear.model import CHANNELS, LinearModel, SisoChannel, linear_model
from finrocket_sim.params import load_preset, paper
from tests.conftest import params_with

REL = 0.01  # the acceptance band: each published number within 1 %


@pytest.fixture(scope="module")
def model():
    return linear_model(load_preset("paper"))


@pytest.mark.parametrize("axis", ["pitch", "yaw", "roll"])
def test_margins_match_paper(model, axis):
    ours = analysis.margins(model.channel(axis))
    ref = paper.MARGINS[axis]
    assert ours.pm_deg == pytest.approx(ref["pm_deg"], rel=REL)
    assert ours.wc_rad_s == pytest.approx(ref["wc_rad_s"], rel=REL)
    assert ours.dm_ms == pytest.approx(ref["dm_ms"], rel=REL)
    if ref["gm_db"] is None:
        assert ours.gm_db is None
    else:
        assert ours.gm_db == pytest.approx(ref["gm_db"], rel=REL)


def test_pitch_has_two_crossovers_and_reports_the_smaller_margin(model):
    m = analysis.margins(model.channel("pitch"))
    assert len(m.crossovers_rad_s) == 2
    assert m.crossovers_rad_s[0] == pytest.approx(0.85, abs=0.01)
    assert m.pm_deg == min(m.pms_deg)


def test_margins_agree_with_python_control_where_it_applies(model):
    # python-control on the inverted reduced channel: its PM is the minimum over crossovers
    for axis in ("pitch", "roll"):
        g = model.channel(axis)
        gm, pm, _, _, wgc, _ = control.stability_margins(-g)
        ours = analysis.margins(g)
        assert pm == pytest.approx(ours.pm_deg, rel=1e-6)
        assert wgc == pytest.approx(ours.wc_rad_s, rel=1e-6)
    # the DC phase crossover, by hand: GM = -20 log10 |G(0)|
    g = model.channel("pitch")
    dc = control.dcgain(g)
    assert dc < 0
    assert analysis.margins(g).gm_db == pytest.approx(-20 * math.log10(abs(dc)), rel=1e-12)
    assert analysis.margins(g).wpc_rad_s == 0.0  # the crossover is at DC itself


def test_roll_rate_and_pitch_settling_checks(model):
    info = analysis.step_information(model)
    rate_10 = abs(math.degrees(info["roll"].dc_gain * math.radians(10)))
    assert rate_10 == pytest.approx(paper.ROLL_RATE_AT_10DEG_DEG_S, rel=REL)
    # "settles in about 13 s": the 2 % settling time is within 10 % of it
    assert info["pitch"].settling_time_s == pytest.approx(paper.PITCH_SETTLING_S, rel=0.10)
    assert info["pitch"].dc_gain < 0  # converges opposite to the input
    assert info["yaw"] == info["yaw"].__class__(**{**info["pitch"].__dict__, "axis": "yaw"})


def test_margins_recomputed_from_printed_matrices_alone(model):
    """The A, B the CLI prints reproduce the margins with nothing but the matrices."""
    from finrocket_sim.cli.analyze import analyze_report

    report = json.loads(json.dumps(analyze_report("paper")))
    rebuilt = LinearModel(A=np.array(report["A"]), B=np.array(report["B"]), speed=np.nan)
    for axis in CHANNELS:
        m = analysis.margins(rebuilt.channel(axis))
        assert m.pm_deg == pytest.approx(report["margins"][axis]["pm_deg"], rel=1e-12)
        assert m.dm_ms == pytest.approx(report["margins"][axis]["dm_ms"], rel=1e-12)


def test_margins_move_with_air_speed_as_physics_says():
    # faster air: stiffer pitch (higher crossover); roll rate per unit input scales with v
    slow = analysis.step_information(linear_model(load_preset("paper"), speed=10.0))
    fast = analysis.step_information(linear_model(load_preset("paper"), speed=20.0))
    assert fast["roll"].dc_gain / slow["roll"].dc_gain == pytest.approx(2.0, rel=1e-12)
    p = params_with({"air.speed": 20.0})
    assert analysis.margins(linear_model(p).channel("pitch")).wc_rad_s > 3.87


# ---- step information against python-control's step_response and step_info ------------
# analysis computes them itself (no python-control import); these hold it to python-control

s = control.tf("s")
STEP_SYSTEMS = [  # (name, system): signs of DC gain, overshoot, undershoot, D != 0
    ("underdamped", 4 / (s**2 + 0.8 * s + 4)),
    ("overdamped, negative", -3 / ((s + 1) * (s + 4))),
    ("non-minimum phase", (1 - s) / ((s + 1) * (s + 2))),
    ("direct feed-through", (s + 3) / (s + 1)),
]


def _siso(sys) -> SisoChannel:
    ss = control.ss(sys)
    return SisoChannel(A=ss.A, B=ss.B, C=ss.C, D=ss.D)


def _channels(model):
    for axis in CHANNELS:
        for output in ("angle", "rate"):
            yield f"{axis} {output}", model.siso_channel(axis, output=output)


def test_step_samples_are_python_controls_step_response(model):
    t = np.arange(0.0, 30.0, 1e-3)
    for name, ch in [*_channels(model), *((n, _siso(g)) for n, g in STEP_SYSTEMS)]:
        ours = analysis.step_samples(ch, t)
        ref = control.step_response(ch.ss(), T=t).outputs.ravel()
        # both the exact hold of a constant input; the doubling recursion and python-control's
        # loop round differently: 1e-12 of the largest value over 30 000 samples
        assert np.max(np.abs(ours - ref)) <= 1e-12 * np.max(np.abs(ref)), name


def test_step_figures_with_its_conventions_are_python_controls_step_info(model):
    t = np.arange(0.0, 30.0, 1e-3)
    for name, ch in [*_channels(model), *((n, _siso(g)) for n, g in STEP_SYSTEMS)]:
        # (the roll angle ramps: its "final value" is the last sample, as python-control's)
        y = control.step_response(ch.ss(), T=t).outputs.ravel()
        f = step_figures(t, y, final="last", crossing="first_sample")
        ref = control.step_info(y, T=t, SettlingTimeThreshold=0.02)
        # the same definitions on the same samples: times are the same samples, values the
        # same arithmetic
        assert (abs(f.peak), f.peak_time_s, f.overshoot_pct, f.rise_time_s,
                f.settling_time_s) == (ref["Peak"], ref["PeakTime"], ref["Overshoot"],
                                       ref["RiseTime"], ref["SettlingTime"]), name


def test_step_information_is_python_controls(model):
    info = analysis.step_information(model)
    for axis in CHANNELS:
        output = "rate" if axis == "roll" else "angle"
        sys = model.channel(axis, output=output)
        t = np.arange(0.0, 8.0 / min(abs(np.linalg.eigvals(sys.A).real)), 1e-3)
        ref = control.step_info(control.step_response(sys, T=t).outputs.ravel(), T=t,
                                SettlingTimeThreshold=0.02)
        ours = info[axis]
        # values: the two responses' round-off (above); times: the same samples
        assert abs(ours.peak) == pytest.approx(ref["Peak"], rel=1e-12)
        assert ours.overshoot_pct == pytest.approx(ref["Overshoot"], rel=1e-12)
        assert (ours.peak_time_s, ours.rise_time_s, ours.settling_time_s) == (
            ref["PeakTime"], ref["RiseTime"], ref["SettlingTime"])
        assert ours.dc_gain == pytest.approx(float(control.dcgain(sys)), rel=1e-12)


def test_plotted_step_response_is_python_controls(model):
    t, y = analysis.step_response(model, "pitch")
    ref = control.step_response(model.channel("pitch"), T=t)
    np.testing.assert_array_equal(t, ref.time)
    # the hold is exact for the step: round-off apart
    np.testing.assert_allclose(y, ref.outputs.ravel(), rtol=0, atol=1e-12)


def test_numpy_channel_is_the_python_control_channel(model):
    for axis in CHANNELS:
        for output in ("angle", "rate"):
            ch, sys = model.siso_channel(axis, output=output), model.channel(axis, output=output)
            for ours, theirs in zip((ch.A, ch.B, ch.C, ch.D), (sys.A, sys.B, sys.C, sys.D),
                                    strict=True):
                np.testing.assert_array_equal(ours, theirs)
            assert sys.isctime() and ch.dt is None
            np.testing.assert_array_equal(np.sort_complex(analysis.poles(model)[axis]),
                                          np.sort_complex(control.poles(model.channel(axis))))
