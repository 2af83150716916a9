"""Model-versus-reference comparison metrics (paper Sec. V-B, Eqs. 48-50).

Pure functions on 1-D numpy arrays. ``Y`` is the reference (experiment / HILS
or the nonlinear simulator), ``Ŷ`` the model under test (SILS, the linear
model). Every function works in the units of the signals it is given (deg,
deg/s, rad, ...); times are in seconds and frequencies in rad/s. Fit
percentages are in percent.

The paper's Eqs. (49)-(50) are garbled in the available text; the fits here
follow the reconstruction in ``shared/paper/NOTES.md``:

* ``fit_low  = 100 (1 - |e_p| / |Y_p|)`` (reproduces the published low fits
  within rounding),
* ``fit_mean = 100 (1 - |e_m| / |Y_s|)`` (plausible, unverifiable: ``Y_s`` is
  not published).

Every function raises ``ValueError`` on non-1-D input, mismatched lengths,
empty arrays or non-finite (NaN / inf) values.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import signal

__all__ = [
    "FrequencyResponseEstimate",
    "StepInfo",
    "error",
    "fit_low",
    "fit_mean",
    "frequency_response_estimate",
    "nrmse_fit",
    "peak_error",
    "peak_value",
    "rms_error",
    "steady_state",
    "step_info",
    "to_common_grid",
]


# --------------------------------------------------------------------------
# validation helpers
# --------------------------------------------------------------------------
def _as_1d(name: str, x, *, min_size: int = 1) -> np.ndarray:
    """Return ``x`` as a finite 1-D float array or raise ``ValueError``."""
    a = np.asarray(x, dtype=float)
    if a.ndim != 1:
        raise ValueError(f"{name} must be a 1-D array, got shape {a.shape}")
    if a.size < min_size:
        raise ValueError(f"{name} needs at least {min_size} sample(s), got {a.size}")
    if not np.all(np.isfinite(a)):
        bad = int(np.count_nonzero(~np.isfinite(a)))
        raise ValueError(f"{name} contains {bad} non-finite value(s) (NaN or inf)")
    return a


def _same_length(**arrays: np.ndarray) -> None:
    sizes = {k: v.size for k, v in arrays.items()}
    if len(set(sizes.values())) != 1:
        desc = ", ".join(f"{k}: {n}" for k, n in sizes.items())
        raise ValueError(f"arrays must have the same length ({desc})")


def _as_time(name: str, t, *, min_size: int = 1) -> np.ndarray:
    """Return ``t`` as a finite, strictly increasing 1-D float array."""
    a = _as_1d(name, t, min_size=min_size)
    if a.size > 1 and not np.all(np.diff(a) > 0):
        raise ValueError(f"{name} must be strictly increasing")
    return a


def _finite_scalar(name: str, x) -> float:
    v = float(x)
    if not np.isfinite(v):
        raise ValueError(f"{name} must be finite, got {v}")
    return v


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
    ym = _as_1d("y_model", y_model)
    yr = _as_1d("y_ref", y_ref)
    _same_length(y_model=ym, y_ref=yr)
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
    a = _as_1d("e", e)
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
    a = _as_1d("e", e)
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
    a = _as_1d("y", y)
    return float(a[int(np.argmax(np.abs(a)))])


def steady_state(t, y, *, window_s: float | None = None) -> float:
    """Steady-state value ``Y_s``: mean of ``y`` over the final window.

    Choice: the paper does not say how ``Y_s`` was taken. A mean over the end
    of the record (rather than the last sample) averages out sensor noise and
    part of a residual oscillation. The window holds every sample with
    ``t >= t_end - window_s``, so it always holds at least the last sample.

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
    tt = _as_time("t", t)
    yy = _as_1d("y", y)
    _same_length(t=tt, y=yy)
    duration = float(tt[-1] - tt[0])
    if window_s is None:
        w = 0.1 * duration
    else:
        w = _finite_scalar("window_s", window_s)
        if w < 0:
            raise ValueError(f"window_s must be >= 0, got {w}")
        if w > duration * (1 + 1e-12) + 1e-12:
            raise ValueError(f"window_s = {w} s is longer than the record ({duration} s)")
    mask = tt >= tt[-1] - w
    return float(np.mean(yy[mask]))


# --------------------------------------------------------------------------
# fit percentages
# --------------------------------------------------------------------------
def fit_low(e_p: float, y_p: float) -> float:
    """Low (peak-based) fit ``100 (1 - |e_p| / |Y_p|)`` [%].

    Reconstruction of the paper's garbled Eq. (49) (see NOTES.md); it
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
    ep = _finite_scalar("e_p", e_p)
    yp = _finite_scalar("y_p", y_p)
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
    em = _finite_scalar("e_m", e_m)
    ys = _finite_scalar("y_s", y_s)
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
    yr = _as_1d("y_ref", y_ref)
    ym = _as_1d("y_model", y_model)
    _same_length(y_ref=yr, y_model=ym)
    if np.ptp(yr) == 0.0:
        raise ValueError(
            "nrmse_fit: reference y_ref is constant, so ||y - mean(y)|| = 0 and the "
            "NRMSE fit is undefined"
        )
    den = _scaled_norm(yr - np.mean(yr))
    if den == 0.0:  # pragma: no cover - guarded by the ptp check above
        raise ValueError("nrmse_fit: ||y_ref - mean(y_ref)|| is zero")
    return 100.0 * (1.0 - _scaled_norm(yr - ym) / den)


# --------------------------------------------------------------------------
# step response characteristics
# --------------------------------------------------------------------------
@dataclass(frozen=True)
class StepInfo:
    """Step-response characteristics (see :func:`step_info`).

    Attributes:
        peak: Signed sample of largest magnitude [signal units]; its magnitude
            is python-control's ``Peak``.
        peak_time_s: Time of the (first) largest-magnitude sample [s].
        steady_state: Final value ``y_final`` the other figures refer to
            [signal units].
        overshoot_pct: Overshoot beyond ``y_final``, in percent of
            ``|y_final|``; 0 when there is none.
        rise_time_s: Time from the first reach of ``rise[0]*y_final`` to the
            first reach of ``rise[1]*y_final`` [s]; NaN if not reached.
        settling_time_s: Time after which ``|y - y_final|`` stays below
            ``settling_band*|y_final|`` [s]; NaN if the last sample is
            still outside the band.
    """

    peak: float
    peak_time_s: float
    steady_state: float
    overshoot_pct: float
    rise_time_s: float
    settling_time_s: float


def _first_reach(t: np.ndarray, y: np.ndarray, level: float, sgn: float) -> float:
    """First time the linearly interpolated ``sgn*y`` reaches ``sgn*level``."""
    idx = np.nonzero(sgn * (y - level) >= 0)[0]
    if idx.size == 0:
        return float("nan")
    i = int(idx[0])
    if i == 0:
        return float(t[0])
    frac = (level - y[i - 1]) / (y[i] - y[i - 1])
    return float(t[i - 1] + frac * (t[i] - t[i - 1]))


def step_info(
    t,
    y,
    *,
    y_final: float | None = None,
    settling_band: float = 0.02,
    rise: tuple[float, float] = (0.1, 0.9),
) -> StepInfo:
    """Step-response characteristics with python-control's definitions.

    Definitions follow ``control.step_info`` (0.10): the step starts from 0
    (subtract the initial value first for an offset step); rise time from
    ``rise[0]*y_final`` to ``rise[1]*y_final``; settling time is when
    ``|y - y_final|`` last leaves ``settling_band*|y_final|``; overshoot is
    ``100 (max(sign(y_final) y) - |y_final|) / |y_final|``, clipped at 0; all
    of them work for a negative-going step (sign(y_final) < 0).

    Differences from ``control.step_info`` on sampled data, by design:

    * rise and settling crossings are located by linear interpolation between
      samples (python-control takes the first sample past the threshold), so
      they differ from python-control's by less than one sample interval;
    * ``peak`` keeps its sign (python-control reports ``|peak|``);
    * the default ``y_final`` is :func:`steady_state` (mean over the last
      10 % of the record), not the last sample, to be robust to noise;
    * thresholds that are never reached give NaN instead of an exception.

    Args:
        t: Sample times, 1-D, strictly increasing, >= 2 samples [s].
        y: Step response on ``t``, 1-D [signal units].
        y_final: Steady-state value [signal units]; default
            ``steady_state(t, y)``.
        settling_band: Relative settling band (fraction of ``|y_final|``).
        rise: Lower and upper rise-time fractions of ``y_final``.

    Returns:
        A :class:`StepInfo`.

    Raises:
        ValueError: On bad arrays, a zero or non-finite ``y_final``, a
            non-positive band or invalid rise fractions.
    """
    tt = _as_time("t", t, min_size=2)
    yy = _as_1d("y", y, min_size=2)
    _same_length(t=tt, y=yy)
    yf = steady_state(tt, yy) if y_final is None else _finite_scalar("y_final", y_final)
    if yf == 0.0:
        raise ValueError("step_info: y_final is zero; relative figures are undefined")
    band = _finite_scalar("settling_band", settling_band)
    if band <= 0:
        raise ValueError(f"settling_band must be > 0, got {band}")
    lo, hi = (float(v) for v in rise)
    if not (0.0 <= lo < hi):
        raise ValueError(f"rise fractions must satisfy 0 <= lo < hi, got {rise}")

    sgn = float(np.sign(yf))
    yf_abs = abs(yf)

    # peak (sample-based, as python-control)
    ipk = int(np.argmax(np.abs(yy)))

    # overshoot
    overshoot = max(0.0, 100.0 * (float(np.max(sgn * yy)) - yf_abs) / yf_abs)

    # rise time
    rise_time = _first_reach(tt, yy, hi * yf, sgn) - _first_reach(tt, yy, lo * yf, sgn)

    # settling time: last exit from the band, interpolated towards the band edge
    thr = band * yf_abs
    outside = np.nonzero(np.abs(yy - yf) >= thr)[0]
    if outside.size == 0:
        settling = float(tt[0])
    elif outside[-1] == yy.size - 1:
        settling = float("nan")
    else:
        k = int(outside[-1])
        edge = yf + np.sign(yy[k] - yf) * thr
        frac = (yy[k] - edge) / (yy[k] - yy[k + 1])
        settling = float(tt[k] + frac * (tt[k + 1] - tt[k]))

    return StepInfo(
        peak=float(yy[ipk]),
        peak_time_s=float(tt[ipk]),
        steady_state=float(yf),
        overshoot_pct=float(overshoot),
        rise_time_s=float(rise_time),
        settling_time_s=settling,
    )


# --------------------------------------------------------------------------
# frequency response from a chirp run
# --------------------------------------------------------------------------
@dataclass(frozen=True)
class FrequencyResponseEstimate:
    """Empirical frequency response (see :func:`frequency_response_estimate`).

    Attributes:
        w: Angular frequencies [rad/s], ascending unless requested otherwise.
        H: Complex H1 estimate ``Y/U`` [output units / input units].
        mag_db: ``20 log10 |H|`` [dB].
        phase_deg: Phase of ``H``, unwrapped along the estimator's native
            frequency grid starting from its lowest non-zero bin [deg].
        coherence: Magnitude-squared coherence between u and y, in [0, 1].
    """

    w: np.ndarray
    H: np.ndarray
    mag_db: np.ndarray
    phase_deg: np.ndarray
    coherence: np.ndarray


def frequency_response_estimate(
    t, u, y, freqs_rad_s=None, *, nperseg: int | None = None
) -> FrequencyResponseEstimate:
    """H1 estimate of the frequency response from an input/output record.

    ``H1(w) = P_uy(w) / P_uu(w)``: Welch cross-spectral density of input and
    output over the input auto-spectral density (``scipy.signal.csd`` /
    ``scipy.signal.welch``, Hann window, 50 % overlap, mean detrend), with
    the magnitude-squared coherence from ``scipy.signal.coherence`` on the
    same segments. H1 is unbiased by output noise that is uncorrelated with
    the input; trust it only where the coherence is close to 1 (inside the
    band the chirp excites). The DC bin is dropped.

    Args:
        t: Sample times, uniform spacing (relative spread < 1e-6), strictly
            increasing [s].
        u: Input (e.g. a chirp fin command), 1-D [input units].
        y: Output on the same grid, 1-D [output units].
        freqs_rad_s: Optional frequencies [rad/s] to return the estimate at:
            magnitude (dB), unwrapped phase and coherence are linearly
            interpolated from the native grid; each must lie inside the
            native band ``[2 pi fs/nperseg, pi fs]``. Default: the native
            Welch grid without DC.
        nperseg: Welch segment length in samples. Default: the largest power
            of two <= n/8 (at least 8), i.e. about 15 half-overlapping
            segments; the frequency resolution is ``2 pi fs / nperseg``.

    Returns:
        A :class:`FrequencyResponseEstimate`.

    Raises:
        ValueError: On bad arrays, non-uniform sampling, a too short record,
            a constant input or requested frequencies outside the band.
    """
    tt = _as_time("t", t, min_size=16)
    uu = _as_1d("u", u)
    yy = _as_1d("y", y)
    _same_length(t=tt, u=uu, y=yy)
    dt = np.diff(tt)
    dt_mean = float(np.mean(dt))
    if np.max(np.abs(dt - dt_mean)) > 1e-6 * dt_mean:
        raise ValueError("frequency_response_estimate: t must be uniformly sampled")
    if np.ptp(uu) == 0.0:
        raise ValueError("frequency_response_estimate: input u is constant (no excitation)")
    fs = 1.0 / dt_mean
    n = tt.size
    if nperseg is None:
        nperseg = max(8, 2 ** int(np.floor(np.log2(n / 8))))
    nperseg = int(nperseg)
    if not 8 <= nperseg <= n:
        raise ValueError(f"nperseg must be in [8, {n}], got {nperseg}")

    kw = dict(fs=fs, window="hann", nperseg=nperseg, detrend="constant")
    f, p_uu = signal.welch(uu, **kw)
    _, p_uy = signal.csd(uu, yy, **kw)  # conj(U) * Y, so P_uy / P_uu = Y / U
    _, coh = signal.coherence(uu, yy, **kw)
    keep = f > 0
    f, p_uu, p_uy, coh = f[keep], p_uu[keep], p_uy[keep], coh[keep]
    with np.errstate(divide="ignore", invalid="ignore"):
        h = p_uy / p_uu
        mag_db = 20.0 * np.log10(np.abs(h))
    phase_deg = np.degrees(np.unwrap(np.angle(h)))
    w = 2.0 * np.pi * f

    if freqs_rad_s is not None:
        wq = _as_1d("freqs_rad_s", freqs_rad_s)
        tol = 1e-9 * w[-1]
        if np.any(wq < w[0] - tol) or np.any(wq > w[-1] + tol):
            raise ValueError(
                f"freqs_rad_s must lie in the estimated band [{w[0]:.6g}, {w[-1]:.6g}] rad/s"
            )
        mag_db = np.interp(wq, w, mag_db)
        phase_deg = np.interp(wq, w, phase_deg)
        coh = np.interp(wq, w, coh)
        h = 10.0 ** (mag_db / 20.0) * np.exp(1j * np.radians(phase_deg))
        w = wq

    return FrequencyResponseEstimate(
        w=np.asarray(w, dtype=float),
        H=np.asarray(h, dtype=complex),
        mag_db=np.asarray(mag_db, dtype=float),
        phase_deg=np.asarray(phase_deg, dtype=float),
        coherence=np.asarray(coh, dtype=float),
    )


# --------------------------------------------------------------------------
# resampling
# --------------------------------------------------------------------------
def to_common_grid(t_ref, t, y, *, atol_s: float = 1e-9) -> np.ndarray:
    """Linearly interpolate ``y(t)`` onto the reference grid ``t_ref``.

    No extrapolation: every ``t_ref`` must lie in ``[t[0], t[-1]]`` up to
    ``atol_s``; points within the tolerance outside take the end value.

    Args:
        t_ref: Target times, 1-D, finite (any order) [s].
        t: Source sample times, 1-D, strictly increasing [s].
        y: Source samples on ``t``, 1-D [signal units].
        atol_s: Allowed overhang of ``t_ref`` beyond ``[t[0], t[-1]]`` [s].

    Returns:
        ``y`` interpolated at ``t_ref`` [signal units].

    Raises:
        ValueError: On bad arrays, or ``t_ref`` reaching outside the source
            span by more than ``atol_s``.
    """
    tr = _as_1d("t_ref", t_ref)
    ts = _as_time("t", t)
    ys = _as_1d("y", y)
    _same_length(t=ts, y=ys)
    tol = _finite_scalar("atol_s", atol_s)
    if tol < 0:
        raise ValueError(f"atol_s must be >= 0, got {tol}")
    lo, hi = float(np.min(tr)), float(np.max(tr))
    if lo < ts[0] - tol or hi > ts[-1] + tol:
        raise ValueError(
            f"to_common_grid: t_ref spans [{lo:.9g}, {hi:.9g}] s, outside the source "
            f"record [{ts[0]:.9g}, {ts[-1]:.9g}] s by more than atol_s = {tol:g} s "
            "(no extrapolation)"
        )
    return np.interp(tr, ts, ys)
