"""The comparison figures (metrics, stepinfo, resample, freqresp): hand-computed cases, the
paper's numbers and scipy.signal filters."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
from scipy import signal

from finrocket_sim.compare import freqresp as fr
from finrocket_sim.compare import metrics as m
from finrocket_sim.compare import resample, stepinfo

# --------------------------------------------------------------------------
# e, e_p, e_m (Eq. 48)
# --------------------------------------------------------------------------


def test_error_is_model_minus_reference():
    y_model = [1.0, 2.0, 4.0]
    y_ref = [1.5, 2.0, 3.0]
    np.testing.assert_array_equal(m.error(y_model, y_ref), [-0.5, 0.0, 1.0])


def test_peak_and_rms_error_hand_computed():
    e = np.array([3.0, -4.0, 0.0, 1.0])
    assert m.peak_error(e) == 4.0  # |-4|
    # sqrt((9 + 16 + 0 + 1) / 4) = sqrt(6.5)
    assert m.rms_error(e) == pytest.approx(math.sqrt(6.5), rel=1e-15)
    assert m.rms_error([0.0, 0.0]) == 0.0
    assert m.rms_error([-2.0]) == 2.0


def test_rms_error_does_not_overflow():
    assert m.rms_error([1e300, -1e300]) == pytest.approx(1e300, rel=1e-15)


def test_peak_value_keeps_sign():
    assert m.peak_value([0.0, 1.0, -3.0, 2.0]) == -3.0
    assert m.peak_value([0.0, 12.5, -1.0]) == 12.5
    assert m.peak_value([2.0, -2.0]) == 2.0  # first occurrence on a tie


def test_steady_state_default_window_is_last_ten_percent():
    t = np.arange(11.0)  # 0..10 s: last 10 % is t >= 9 s -> samples 9 and 10
    y = np.zeros(11)
    y[9], y[10] = 2.0, 4.0
    assert m.steady_state(t, y) == pytest.approx(3.0)
    assert m.steady_state(t, y, window_s=0.0) == 4.0  # at least the last sample
    assert m.steady_state(t, y, window_s=0.5) == 4.0
    assert m.steady_state(t, y, window_s=10.0) == pytest.approx(6.0 / 11.0)
    assert m.steady_state([0.0], [7.0]) == 7.0
    with pytest.raises(ValueError, match="longer than the record"):
        m.steady_state(t, y, window_s=11.0)
    with pytest.raises(ValueError, match=">= 0"):
        m.steady_state(t, y, window_s=-1.0)


# --------------------------------------------------------------------------
# fit_low against the paper's table (Sec. V-B)
# --------------------------------------------------------------------------
# The paper gives e_p and Y_p to 0.1 (roll Y_p = 1483 deg/s to 1), and the fit
# itself to 0.1 %. With half-steps de (e_p) and dy (Y_p), first-order
# propagation through 100 (1 - e_p/Y_p) bounds the effect of the input rounding:
#     |d fit| <= 100 (dy e_p / Y_p^2 + de / Y_p)    (brief: de = dy = 0.05).
# The published fit is in addition rounded to 0.1 %, which adds 0.05.
# Measured residuals |fit_low - published| (see report):
#   pitch 60.80 vs 61.2 -> 0.40 <= bound 0.557 (inside the input bound alone)
#   yaw   30.61 vs 30.4 -> 0.21 <= bound 0.864
#   roll   9.40 vs  9.4 -> 0.0002 <= bound 0.034 (dy = 0.5: Y_p printed to 1)
# All three lie inside the input-rounding bound even without the 0.05
# allowance for the fit's own rounding, so that tighter bound is asserted.
PAPER_LOW_FITS = [
    # (name, e_p, de, Y_p, dy, published fit %)
    ("pitch", 4.9, 0.05, 12.5, 0.05, 61.2),
    ("yaw", 6.8, 0.05, 9.8, 0.05, 30.4),
    ("roll", 1343.6, 0.05, 1483.0, 0.5, 9.4),
]


@pytest.mark.parametrize(("name", "e_p", "de", "y_p", "dy", "published"), PAPER_LOW_FITS)
def test_fit_low_reproduces_paper_within_rounding(name, e_p, de, y_p, dy, published):
    fit = m.fit_low(e_p, y_p)
    bound = 100.0 * (dy * e_p / y_p**2 + de / y_p)
    residual = abs(fit - published)
    assert residual <= bound, f"{name}: |{fit:.3f} - {published}| = {residual:.3f} > {bound:.3f}"
    # Exact check over the rounding box (the fit is monotone in e_p and Y_p,
    # so the extremes sit at corners): the published value is attainable.
    corners = [m.fit_low(e_p + a, y_p + b) for a in (-de, de) for b in (-dy, dy)]
    assert min(corners) <= published <= max(corners)


def test_fit_low_values_hand_computed():
    assert m.fit_low(4.9, 12.5) == pytest.approx(60.8)
    assert m.fit_low(6.8, 9.8) == pytest.approx(100.0 * 3.0 / 9.8)
    assert m.fit_low(0.0, 5.0) == 100.0
    assert m.fit_low(-1.0, -4.0) == pytest.approx(75.0)  # magnitudes are used
    assert m.fit_low(8.0, 4.0) == pytest.approx(-100.0)


def test_fit_mean_hand_computed():
    # Y_s is not published: only hand-made cases, never backed out of the paper.
    assert m.fit_mean(1.0, 4.0) == pytest.approx(75.0)
    assert m.fit_mean(0.5, -2.0) == pytest.approx(75.0)
    assert m.fit_mean(0.0, 3.0) == 100.0
    e = m.error([1.0, 3.0], [2.0, 2.0])  # [-1, 1] -> e_m = 1
    assert m.fit_mean(m.rms_error(e), 10.0) == pytest.approx(90.0)


@pytest.mark.parametrize("func", [m.fit_low, m.fit_mean])
def test_fits_reject_zero_reference(func):
    with pytest.raises(ValueError, match="zero"):
        func(1.0, 0.0)
    with pytest.raises(ValueError, match="finite"):
        func(float("nan"), 1.0)


# --------------------------------------------------------------------------
# nrmse_fit
# --------------------------------------------------------------------------


def test_nrmse_fit_identical_is_100():
    y = np.sin(np.linspace(0, 3, 50))
    assert m.nrmse_fit(y, y.copy()) == 100.0


def test_nrmse_fit_mean_model_is_0():
    y = np.array([0.0, 1.0, 2.0, 3.0])
    assert m.nrmse_fit(y, np.full(4, 1.5)) == pytest.approx(0.0, abs=1e-12)


def test_nrmse_fit_hand_computed():
    y = np.array([0.0, 1.0, 2.0, 3.0])  # y - mean = [-1.5, -.5, .5, 1.5], norm sqrt(5)
    y_hat = y + np.array([1.0, 0.0, 0.0, 0.0])  # ||y - y_hat|| = 1
    assert m.nrmse_fit(y, y_hat) == pytest.approx(100.0 * (1.0 - 1.0 / math.sqrt(5.0)))


@pytest.mark.parametrize("c", [0.25, -0.5, 2.0])
def test_nrmse_fit_scaled_error(c):
    y = np.cos(np.linspace(0, 7, 200)) + 0.3
    y_hat = y + c * (y - np.mean(y))  # error norm = |c| * ||y - mean(y)||
    assert m.nrmse_fit(y, y_hat) == pytest.approx(100.0 * (1.0 - abs(c)), abs=1e-10)


def test_nrmse_fit_constant_reference_raises():
    with pytest.raises(ValueError, match="constant"):
        m.nrmse_fit([0.1, 0.1, 0.1], [0.0, 0.1, 0.2])


# --------------------------------------------------------------------------
# step_info: the step figures' defaults (tests/core/test_step_figures.py holds
# them to closed forms and python-control)
# --------------------------------------------------------------------------


def test_step_info_default_final_value_and_unsettled():
    t = np.linspace(0.0, 10.0, 1001)
    y = 1.0 - np.exp(-t / 0.5)  # settled well before 9 s
    info = stepinfo.step_info(t, y)
    assert info.final == pytest.approx(m.steady_state(t, y))
    assert info.overshoot_pct == pytest.approx(0.0, abs=1e-5)  # mean of window < last sample
    # 10-90 % rise of a first-order lag: tau ln 9; settling (2 %): tau ln 50
    assert info.rise_time_s == pytest.approx(0.5 * math.log(9.0), abs=1e-4)
    assert info.settling_time_s == pytest.approx(0.5 * math.log(50.0), abs=1e-4)
    ramp = stepinfo.step_info(t, t, y_final=5.0)  # still rising at the end
    assert math.isnan(ramp.settling_time_s)
    assert dataclasses.is_dataclass(info)
    with pytest.raises(dataclasses.FrozenInstanceError):
        info.peak = 0.0  # type: ignore[misc]
    with pytest.raises(ValueError, match="zero"):
        stepinfo.step_info(t, y, y_final=0.0)


# --------------------------------------------------------------------------
# frequency_response_estimate
# --------------------------------------------------------------------------
# A log chirp 0.02 -> 5 Hz over 180 s at 50 Hz, starting at u = 0 (phi = -90
# deg) and tapered at both ends (Tukey, 5 %), then 20 s at rest in which the
# filters ring down (decay times 0.5 s and 1.2 s). The input is held over each
# sample (lsim with zero-order hold), as a fin command is. Such a record holds
# the whole linear convolution, so the DFT ratio must be the sampled system's
# frequency response exactly (its ZOH discretisation, times the half-sample
# advance the estimator applies): rtol 1e-9 leaves room for FFT rounding over
# 1e4 samples and the exp(-17) tail left at the end (measured 1e-12). Against
# the continuous filter the estimate carries the hold's own magnitude droop
# -20 log10 sinc(w dt / 2) (<= 0.036 dB in the band checked, 2 f0 .. f1/2);
# 0.005 dB more and 0.2 deg are for the aliases above the Nyquist frequency
# (measured 0.0004 dB and 0.06 deg for the slowly rolling-off first order).
FS, T_END, T_CHIRP, F0, F1 = 50.0, 200.0, 180.0, 0.02, 5.0
FILTERS = {
    "first_order_tau_0.5s": ([1.0], [0.5, 1.0]),
    "second_order_negative": ([-0.91 * 2.83**2], [1.0, 2 * 0.3 * 2.83, 2.83**2]),
}


def _chirp_run(num, den, noise=0.0):
    t = np.arange(0.0, T_END, 1.0 / FS)
    on = t < T_CHIRP
    u = np.where(on, signal.chirp(t, f0=F0, t1=T_CHIRP, f1=F1, method="logarithmic",
                                  phi=-90), 0.0)
    u[on] *= signal.windows.tukey(int(on.sum()), 0.05)
    _, y, _ = signal.lsim((num, den), u, t, interp=False)
    if noise:
        y = y + noise * np.random.default_rng(1).standard_normal(y.size)
    return t, u, y


@pytest.mark.parametrize("name", list(FILTERS))
def test_frequency_response_estimate_matches_filter(name):
    num, den = FILTERS[name]
    t, u, y = _chirp_run(num, den)
    dt = 1.0 / FS
    est = fr.frequency_response_estimate(t, u, y)
    dw = 2 * np.pi / (t.size * dt)  # the record's resolution: one DFT bin
    np.testing.assert_allclose(est.w / dw, np.round(est.w / dw), atol=1e-9)
    assert np.all(np.diff(est.w) > 0) and est.w[0] > 0
    np.testing.assert_allclose(est.mag_db, 20 * np.log10(np.abs(est.H)))
    numd, dend, _ = signal.cont2discrete((num, den), dt, method="zoh")
    _, hd = signal.freqz(numd.ravel(), dend, worN=est.w * dt)
    np.testing.assert_allclose(est.H, hd * np.exp(1j * est.w * dt / 2), rtol=1e-9)
    sel = (est.w >= 2 * np.pi * 2 * F0) & (est.w <= 2 * np.pi * F1 / 2)
    assert sel.sum() > 30
    _, hc = signal.freqs(num, den, worN=est.w[sel])
    droop = -20 * np.log10(np.sinc(est.w[sel] * dt / (2 * np.pi)))
    dmag = est.mag_db[sel] - 20 * np.log10(np.abs(hc))
    assert np.all(np.abs(dmag) <= droop + 0.005)
    dph = est.phase_deg[sel] - np.degrees(np.unwrap(np.angle(hc)))
    dph -= 360.0 * np.round(np.median(dph) / 360.0)  # unwrap branch
    assert np.max(np.abs(dph)) <= 0.2


def test_frequency_response_estimate_level_and_requested_freqs():
    num, den = FILTERS["first_order_tau_0.5s"]
    t, u, y = _chirp_run(num, den, noise=1e-3)
    est = fr.frequency_response_estimate(t, u, y)
    assert np.all(est.level >= 0.05)  # the default min_level
    assert est.w[0] < 2 * np.pi * 2 * F0 and est.w[-1] > 2 * np.pi * F1 / 2
    assert est.w[-1] < 2 * np.pi * 1.5 * F1  # nothing excited there: no bin kept
    # 1e-3 output noise against a unit chirp: measured <= 0.007 dB, 0.1 deg at these
    wq = np.array([0.5, 2.0, 8.0])  # rad/s; corner at 2 rad/s -> -3.01 dB, -45 deg
    q = fr.frequency_response_estimate(t, u, y, wq)
    np.testing.assert_array_equal(q.w, wq)
    _, h = signal.freqs(num, den, worN=wq)
    np.testing.assert_allclose(q.mag_db, 20 * np.log10(np.abs(h)), atol=0.2)
    np.testing.assert_allclose(q.phase_deg, np.degrees(np.angle(h)), atol=2.0)
    with pytest.raises(ValueError, match="band"):
        fr.frequency_response_estimate(t, u, y, [0.01])
    with pytest.raises(ValueError, match="uniformly"):
        t2 = t.copy()
        t2[5] += 1e-3
        fr.frequency_response_estimate(t2, u, y)
    with pytest.raises(ValueError, match="constant"):
        fr.frequency_response_estimate(t, np.zeros_like(u), y)


# --------------------------------------------------------------------------
# to_common_grid
# --------------------------------------------------------------------------


def test_to_common_grid_interpolates_linearly():
    t = np.array([0.0, 1.0, 3.0])
    y = np.array([0.0, 2.0, 6.0])  # y = 2 t
    t_ref = np.array([0.0, 0.5, 2.0, 3.0])
    np.testing.assert_allclose(resample.to_common_grid(t_ref, t, y), 2 * t_ref)


def test_to_common_grid_refuses_extrapolation():
    t = np.array([0.0, 1.0, 2.0])
    y = np.array([1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="no extrapolation"):
        resample.to_common_grid([0.0, 2.1], t, y)
    with pytest.raises(ValueError, match="no extrapolation"):
        resample.to_common_grid([-0.1, 1.0], t, y)
    # within tolerance: clamped to the end value
    out = resample.to_common_grid([2.0 + 5e-10], t, y)
    assert out[0] == 3.0
    out = resample.to_common_grid([2.05], t, y, atol_s=0.1)
    assert out[0] == 3.0


# --------------------------------------------------------------------------
# input validation
# --------------------------------------------------------------------------


def test_validation_errors():
    with pytest.raises(ValueError, match="same length"):
        m.error([1.0, 2.0], [1.0])
    with pytest.raises(ValueError, match="non-finite"):
        m.error([1.0, float("nan")], [1.0, 2.0])
    with pytest.raises(ValueError, match="1-D"):
        m.peak_error(np.zeros((2, 2)))
    with pytest.raises(ValueError, match="at least"):
        m.rms_error([])
    with pytest.raises(ValueError, match="non-finite"):
        m.nrmse_fit([1.0, 2.0], [1.0, float("inf")])
    with pytest.raises(ValueError, match="increasing"):
        m.steady_state([0.0, 2.0, 1.0], [1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="same length"):
        resample.to_common_grid([0.0], [0.0, 1.0], [1.0])
    with pytest.raises(ValueError, match="same length"):
        stepinfo.step_info([0.0, 1.0, 2.0], [0.0, 1.0])
    # the step figures take arrays as given; step_info checks them as every figure here
    with pytest.raises(ValueError, match="non-finite"):
        stepinfo.step_info([0.0, 1.0, 2.0], [0.0, float("nan"), 1.0])
    with pytest.raises(ValueError, match="at least 2"):
        stepinfo.step_info([0.0], [1.0])
    with pytest.raises(ValueError, match="increasing"):
        stepinfo.step_info([0.0, 2.0, 1.0], [0.0, 1.0, 1.0])


# --------------------------------------------------------------------------
# properties
# --------------------------------------------------------------------------
_finite = st.floats(-1e100, 1e100, allow_nan=False, allow_infinity=False, allow_subnormal=False)
_arrays = hnp.arrays(np.float64, st.integers(2, 40), elements=_finite)


@settings(max_examples=200, deadline=None)
@given(data=st.data(), y=_arrays)
def test_property_nrmse_fit_at_most_100(data, y):
    assume(np.ptp(y) > 0)
    y_hat = data.draw(hnp.arrays(np.float64, y.size, elements=_finite))
    assert m.nrmse_fit(y, y_hat) <= 100.0


@settings(max_examples=300, deadline=None)
@given(
    e=hnp.arrays(
        np.float64,
        st.integers(1, 60),
        elements=st.floats(-1e300, 1e300, allow_nan=False, allow_infinity=False),
    )
)
def test_property_rms_at_most_peak(e):
    assert m.rms_error(e) <= m.peak_error(e)
