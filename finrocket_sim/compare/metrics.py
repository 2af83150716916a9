"""Model-versus-reference error and fit figures (paper Sec. V-B, Eqs. 48-50).

Pure functions on 1-D numpy arrays. ``Y`` is the reference (experiment / HILS
or the nonlinear simulator), ``Ŷ`` the model under test (SILS, the linear
model). Every function works in the units of the signals it is given (deg,
deg/s, rad, ...); times are in seconds and frequencies in rad/s. Fit
percentages are in percent.

The paper's Eqs. (49)-(50) are garbled in the available text; the fits here
are reconstructed from the published figures:

* ``fit_low  = 100 (1 - |e_p| / |Y_p|)`` (reproduces the published low fits
  within rounding),
* ``fit_mean = 100 (1 - |e_m| / |Y_s|)`` (plausible, unverifiable: ``Y_s`` is
  not published).

Every function raises ``ValueError`` on non-1-D input, mismatched lengths,
empty arrays or non-finite (NaN / inf) values (`arrays`). Step-response
figures are in `stepinfo` (`finrocket_sim.core.step_figures`), resampling onto
a common grid in `resample`, the frequency response in `freqresp`.
"""

from __future__ import annotations

import numpy as np

from finrocket_sim.compare.arrays import as_1d, as_time, finite_scalar, same_length
from finrocket_sim.core.step_figures import tail_mean

__all__ = [
    "error",
    "fit_low",
    "fit_mean",
    "nrmse_fit",
    "peak_error",
    "peak_value",
    "rms_error",
    "steady_state",
]


def _scaled_norm(x: np.ndarray) -> float:
    """Euclidean norm computed as ``m * ||x / m||`` (no overflow/underflow)."""
    m = float(np.max(np.abs(x))) if x.size else 0.0
    if m == 0.0:
        return 0.0
    return m * float(np.sqrt(np.sum((x / m) ** 2)))


# --------------------------------------------------------------------------
# error signal and its scalar summaries (Eq. 48, Table 1)
# --------------------------------------------------------------------------
def error(y_model, y_ref) -> np.ndarray:
    """Error signal of the model against the reference (paper Eq. 48).

    Args:
        y_model: Model / SILS output ``Ŷ(t)``, 1-D, [signal units].
        y_ref: Reference / experiment output ``Y(t)`` on the same time grid,
            1-D, [signal units].

    Returns:
        ``e(t) = Ŷ(t) - Y(t)`` [signal units]. Positive where the model is
        above the reference.

    Raises:
        ValueError: On non-1-D, empty, non-finite or length-mismatched input.
    """
    ym = as_1d("y_model", y_model)
    yr = as_1d("y_ref", y_ref)
    same_length(y_model=ym, y_ref=yr)
    return ym - yr


def peak_error(e) -> float:
    """Absolute maximum peak error ``e_p = max_t |e(t)|``.

    Args:
        e: Error signal, 1-D, [signal units].

    Returns:
        ``e_p`` >= 0 [signal units].

    Raises:
        ValueError: On non-1-D, empty or non-finite input.
    """
    a = as_1d("e", e)
    return float(np.max(np.abs(a)))


def rms_error(e) -> float:
    """Root-mean-square error ``e_m = sqrt(mean(e^2))`` (per sample).

    The mean is over samples, not a time integral: use a uniform grid (see
    :func:`to_common_grid`) if a time-weighted RMS is intended. Computed as
    ``m * sqrt(mean((e/m)^2))`` with ``m = max|e|``, which cannot overflow
    and guarantees ``e_m <= e_p`` exactly in floating point.

    Args:
        e: Error signal, 1-D, [signal units].

    Returns:
        ``e_m`` >= 0 [signal units].

    Raises:
        ValueError: On non-1-D, empty or non-finite input.
    """
    a = as_1d("e", e)
    m = float(np.max(np.abs(a)))
    if m == 0.0:
        return 0.0
    return m * float(np.sqrt(np.mean((a / m) ** 2)))


def peak_value(y) -> float:
    """Peak ``Y_p``: the signed sample of largest magnitude.

    Args:
        y: Signal, 1-D, [signal units].

    Returns:
        ``y[argmax |y|]`` [signal units], keeping its sign (a negative-going
        step gives a negative peak). On ties the first occurrence wins.

    Raises:
        ValueError: On non-1-D, empty or non-finite input.
    """
    a = as_1d("y", y)
    return float(a[int(np.argmax(np.abs(a)))])


def steady_state(t, y, *, window_s: float | None = None) -> float:
    """Steady-state value ``Y_s``: mean of ``y`` over the final window.

    Choice: the paper does not say how ``Y_s`` was taken; this is the step
    figures' final value (`finrocket_sim.core.step_figures.tail_mean`), with
    the checks of this module. A mean over the end of the record (rather than
    the last sample) averages out sensor noise and part of a residual
    oscillation. The window holds every sample with ``t >= t_end - window_s``,
    so it always holds at least the last sample.

    Args:
        t: Sample times, 1-D, strictly increasing [s].
        y: Signal on ``t``, 1-D, [signal units].
        window_s: Window length [s], ``0 <= window_s <= t_end - t0``. Default
            ``None``: the last 10 % of the record duration (only the last
            sample for a one-sample record).

    Returns:
        Mean of ``y`` over the window [signal units].

    Raises:
        ValueError: On bad arrays, or a negative window or one longer than the
            record.
    """
    tt = as_time("t", t)
    yy = as_1d("y", y)
    same_length(t=tt, y=yy)
    if window_s is not None:
        w = finite_scalar("window_s", window_s)
        duration = float(tt[-1] - tt[0])
        if w < 0:
            raise ValueError(f"window_s must be >= 0, got {w}")
        if w > duration * (1 + 1e-12) + 1e-12:
            raise ValueError(f"window_s = {w} s is longer than the record ({duration} s)")
    return tail_mean(tt, yy, window_s)


# --------------------------------------------------------------------------
# fit percentages
# --------------------------------------------------------------------------
def fit_low(e_p: float, y_p: float) -> float:
    """Low (peak-based) fit ``100 (1 - |e_p| / |Y_p|)`` [%].

    Reconstruction of the paper's garbled Eq. (49) (module docstring); it
    reproduces the published 61.2 / 30.4 / 9.4 % within the rounding of the
    published ``e_p`` and ``Y_p``.

    Args:
        e_p: Peak error (:func:`peak_error`) [signal units].
        y_p: Reference peak (:func:`peak_value`) [same units].

    Returns:
        Fit in percent; 100 for a perfect match, negative when the peak error
        exceeds the reference peak.

    Raises:
        ValueError: If ``y_p`` is zero or either argument is not finite.
    """
    ep = finite_scalar("e_p", e_p)
    yp = finite_scalar("y_p", y_p)
    if yp == 0.0:
        raise ValueError("fit_low: reference peak y_p is zero; the fit is undefined")
    return 100.0 * (1.0 - abs(ep) / abs(yp))


def fit_mean(e_m: float, y_s: float) -> float:
    """Mean (RMS-based) fit ``100 (1 - |e_m| / |Y_s|)`` [%].

    A plausible reconstruction of the paper's garbled Eq. (50); it cannot be
    checked against the paper because ``Y_s`` is not published.

    Args:
        e_m: RMS error (:func:`rms_error`) [signal units].
        y_s: Reference steady state (:func:`steady_state`) [same units].

    Returns:
        Fit in percent.

    Raises:
        ValueError: If ``y_s`` is zero or either argument is not finite.
    """
    em = finite_scalar("e_m", e_m)
    ys = finite_scalar("y_s", y_s)
    if ys == 0.0:
        raise ValueError("fit_mean: reference steady state y_s is zero; the fit is undefined")
    return 100.0 * (1.0 - abs(em) / abs(ys))


def nrmse_fit(y_ref, y_model) -> float:
    """NRMSE fit ``100 (1 - ||y - ŷ|| / ||y - mean(y)||)`` [%].

    The fit reported by MATLAB's ``compare`` (goodness of fit, NRMSE). Both
    signals must be on the same time grid (see :func:`to_common_grid`).
    Initial conditions are NOT estimated: both signals are assumed to start
    from the same known state, as our simulations do. This differs from
    ``compare``'s default, which estimates the model's initial condition to
    best fit the data and so can report a higher fit.

    Args:
        y_ref: Reference / measured output ``y``, 1-D, [signal units].
        y_model: Model output ``ŷ`` on the same grid, 1-D, [signal units].

    Returns:
        Fit in percent: 100 for identical signals, 0 for a model no better
        than the reference's mean, negative (unbounded) for worse; never
        above 100.

    Raises:
        ValueError: On bad arrays, or a constant reference (zero denominator).
    """
    yr = as_1d("y_ref", y_ref)
    ym = as_1d("y_model", y_model)
    same_length(y_ref=yr, y_model=ym)
    if np.ptp(yr) == 0.0:
        raise ValueError(
            "nrmse_fit: reference y_ref is constant, so ||y - mean(y)|| = 0 and the "
            "NRMSE fit is undefined"
        )
    den = _scaled_norm(yr - np.mean(yr))
    if den == 0.0:  # pragma: no cover - guarded by the ptp check above
        raise ValueError("nrmse_fit: ||y_ref - mean(y_ref)|| is zero")
    return 100.0 * (1.0 - _scaled_norm(yr - ym) / den)
