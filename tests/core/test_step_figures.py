"""The step figures against closed forms (second-order overshoot and peak time, first-order
rise and settling, a ramp's crossings) and against python-control's ``step_info``."""

from __future__ import annotations

import math

import control
import numpy as np
import pytest

from finrocket_sim.core.step_figures import settling_time, step_figures, tail_mean


def second_order(t, wn, zeta):
    """Unit step response of wn^2 / (s^2 + 2 zeta wn s + wn^2), zeta < 1 (closed form)."""
    wd = wn * math.sqrt(1 - zeta**2)
    return 1 - np.exp(-zeta * wn * t) * (np.cos(wd * t) + zeta * wn / wd * np.sin(wd * t))


def overshoot_pct(zeta):
    return 100 * math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2))


WN, ZETA, DT = 2.0, 0.3, 5e-3
T2 = np.arange(0.0, 15.0 + DT / 2, DT)


# ---- closed forms ------------------------------------------------------------------------

@pytest.mark.parametrize("gain", [1.0, -0.91])
@pytest.mark.parametrize("conventions", [{}, {"crossing": "first_sample"}, {"initial": 0.0}])
def test_second_order_overshoot_and_peak_time(gain, conventions):
    y = gain * second_order(T2, WN, ZETA)
    f = step_figures(T2, y, final=gain, **conventions)
    # the peak sample lies within dt/2 of t_p = pi / wd, where y'' = -wn^2 Mp: the sampled
    # peak is low by at most 0.5 wn^2 Mp (dt/2)^2 of |gain| (x 1.01 for the cubic term)
    mp = overshoot_pct(ZETA) / 100
    assert f.overshoot_pct == pytest.approx(overshoot_pct(ZETA),
                                            abs=1.01 * 100 * 0.5 * WN**2 * mp * (DT / 2) ** 2)
    assert abs(f.peak_time_s - math.pi / (WN * math.sqrt(1 - ZETA**2))) <= DT / 2
    assert math.copysign(1, f.peak) == math.copysign(1, gain)
    assert f.final == gain


TAU = 0.5
T1 = np.arange(0.0, 10.0 + 0.005, 0.01)
LAG = 1 - np.exp(-T1 / TAU)


def test_first_order_rise_and_settling_interpolated():
    # the chord of a concave (or, for the error, convex) exponential crosses a level late,
    # by at most dt^2 |y''| / (8 y') = dt^2 / (8 tau): 2.5e-5 s here
    late = 0.01**2 / (8 * TAU)
    for f in (step_figures(T1, LAG, final=1.0), step_figures(T1, LAG, final=1.0, initial=0.0)):
        assert f.rise_time_s == pytest.approx(TAU * math.log(9), abs=late)
        assert TAU * math.log(50) <= f.settling_time_s <= TAU * math.log(50) + late
        assert f.overshoot_pct == 0.0


def test_first_order_rise_and_settling_first_sample():
    # each crossing is the first sample at or past it: late by [0, dt)
    f = step_figures(T1, LAG, final=1.0, crossing="first_sample")
    assert abs(f.rise_time_s - TAU * math.log(9)) < 0.01
    assert TAU * math.log(50) <= f.settling_time_s < TAU * math.log(50) + 0.01
    assert f.settling_time_s == pytest.approx(round(f.settling_time_s / 0.01) * 0.01, abs=1e-12)


def test_ramp_crossings_interpolated_and_first_sample():
    # y = min(t / 2, 1) on a 0.25 s grid (the kink at 2 s a sample): the interpolation of a
    # straight line is exact, so the 10 % and 90 % levels are reached at 0.2 and 1.8 s and
    # the 2 % band entered at 1.96 s (round-off only: 1e-12); the first samples past them
    # are 0.25, 2.0 and 2.0 s
    t = np.arange(0.0, 6.0, 0.25)
    y = np.minimum(t / 2, 1.0)
    f = step_figures(t, y, final=1.0)
    assert f.rise_time_s == pytest.approx(1.6, abs=1e-12)
    assert f.settling_time_s == pytest.approx(1.96, abs=1e-12)
    g = step_figures(t, y, final=1.0, crossing="first_sample")
    assert (g.rise_time_s, g.settling_time_s) == (1.75, 2.0)


def test_step_between_levels_from_t0():
    # a ramp from 2 to 5 starting at t0 = 1 s, slope 3/2 per s; before t0 a spike that would
    # be the peak of the whole record: rise 0.8 * 3 / 1.5 = 1.6 s, band 2 % of the change
    # (0.06) entered at 0.98 * 2 = 1.96 s after t0, peak 5 at 2 s after t0 (first sample of
    # the hold)
    t = np.arange(0.0, 8.0, 0.25)
    y = np.where(t < 1.0, 2.0, np.minimum(2.0 + 1.5 * (t - 1.0), 5.0))
    y[1] = 50.0
    f = step_figures(t, y, t0=1.0, initial=2.0, final=5.0)
    assert f.rise_time_s == pytest.approx(1.6, abs=1e-12)
    assert f.settling_time_s == pytest.approx(1.96, abs=1e-12)
    assert (f.peak, f.peak_time_s, f.overshoot_pct) == (5.0, 2.0, 0.0)


def test_peak_and_overshoot_conventions():
    # a step from 10 to 20 that undershoots to -30 first and peaks at 22: from 0 (python-
    # control) the peak is the largest magnitude, the overshoot (22 - 20) / 20 = 10 %; as a
    # change from 10 the peak is the extreme upward, the overshoot (22 - 20) / 10 = 20 %
    t = np.arange(6.0)
    y = np.array([10.0, -30.0, 22.0, 20.0, 20.0, 20.0])
    pc = step_figures(t, y, final=20.0)
    assert (pc.peak, pc.peak_time_s) == (-30.0, 1.0)
    assert pc.overshoot_pct == pytest.approx(10.0, rel=1e-15)
    ch = step_figures(t, y, final=20.0, initial=10.0)
    assert (ch.peak, ch.peak_time_s) == (22.0, 2.0)
    assert ch.overshoot_pct == pytest.approx(20.0, rel=1e-15)


def test_band_edge_closed_from_zero_open_for_a_change():
    # |y - 1| = 0.25 = band exactly at t = 1 (all exact binary fractions): python-control's
    # closed band counts it outside, the open band of a change inside
    t = np.arange(5.0)
    y = np.array([0.0, 1.25, 1.0, 1.0, 1.0])
    assert step_figures(t, y, final=1.0, band=0.25, crossing="first_sample").settling_time_s == 2
    assert step_figures(t, y, final=1.0, band=0.25, crossing="first_sample",
                        initial=0.0).settling_time_s == 1


def test_final_value_conventions():
    t = np.arange(11.0)  # 0..10 s: the last 10 % are t >= 9 s, the samples 9 and 10
    y = np.ones(11)
    y[9], y[10] = 2.0, 4.0
    assert tail_mean(t, y) == 3.0
    assert tail_mean(t, y, window_s=0.0) == 4.0
    assert step_figures(t, y).final == 3.0
    assert step_figures(t, y, final="last").final == 4.0
    assert step_figures(t, y, final=2.5).final == 2.5


def test_undefined_figures_are_nan():
    t = np.linspace(0.0, 1.0, 11)
    f = step_figures(t, 0.5 * t, final=1.0)  # reaches 50 %: no 90 % level, never settles
    assert math.isnan(f.rise_time_s) and math.isnan(f.settling_time_s)
    inside = step_figures(t, np.ones(11), final=1.0, t0=t[3])  # never outside the band
    assert inside.settling_time_s == 0.0 and inside.rise_time_s == 0.0
    err = np.array([3.0, 2.0, 0.5, 0.5])
    assert settling_time(np.arange(4.0), err, 1.0) == pytest.approx(1 + 1 / 1.5, abs=1e-15)
    assert math.isnan(settling_time(np.arange(4.0), err[::-1], 1.0))


def test_bad_conventions_raise():
    t = np.arange(4.0)
    y = np.array([0.0, 1.0, 1.0, 1.0])
    for kwargs, match in (({"crossing": "midpoint"}, "crossing"), ({"final": "mean"}, "final"),
                          ({"final": 0.0}, "zero"), ({"final": 2.0, "initial": 2.0}, "zero"),
                          ({"band": 0.0}, "band"), ({"rise": (0.9, 0.1)}, "rise"),
                          ({"t0": 5.0}, "t0")):
        with pytest.raises(ValueError, match=match):
            step_figures(t, y, **kwargs)
    with pytest.raises(ValueError, match="shapes"):
        step_figures(t, y[:3])


# ---- python-control ----------------------------------------------------------------------

@pytest.mark.parametrize("gain", [1.0, -0.91])
def test_python_controls_conventions_are_its_step_info(gain):
    """final="last", crossing="first_sample" is ``control.step_info`` on the same samples:
    the same samples are picked and the same arithmetic done, so the figures are equal
    (python-control reports |peak|)."""
    y = gain * second_order(T2, WN, ZETA)
    f = step_figures(T2, y, final="last", crossing="first_sample")
    ref = control.step_info(y, T=T2)
    assert (abs(f.peak), f.peak_time_s, f.final, f.overshoot_pct, f.rise_time_s,
            f.settling_time_s) == (ref["Peak"], ref["PeakTime"], ref["SteadyStateValue"],
                                   ref["Overshoot"], ref["RiseTime"], ref["SettlingTime"])


def test_interpolated_crossings_are_within_a_sample_of_python_controls():
    """Interpolated crossings lie in the interval before python-control's first sample
    past them: each crossing within [0, dt) of it, so rise and settling times within dt;
    peak and overshoot are the same samples and arithmetic."""
    y = -0.91 * second_order(T2, WN, ZETA)
    f = step_figures(T2, y, final=-0.91)
    ref = control.step_info(y, T=T2, yfinal=-0.91)
    assert (abs(f.peak), f.peak_time_s, f.overshoot_pct) == (ref["Peak"], ref["PeakTime"],
                                                             ref["Overshoot"])
    assert abs(f.rise_time_s - ref["RiseTime"]) < DT
    assert 0 <= ref["SettlingTime"] - f.settling_time_s < DT
