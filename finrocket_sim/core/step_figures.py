"""Step-response figures: peak, overshoot, rise time, settling time, final value.

One definition, `step_figures`, for the step figures of the run summaries and open-loop
sweeps (`compare.stepinfo.step_info`: the defaults), the closed-loop sweeps (the reference
amplitude as the final value, times from the step), the tracking figures (`runs.tracking`:
a step between two reference levels) and the linear model's step information
(`linear.analysis`: python-control's conventions). Where they differ is a convention, and
every convention is a keyword; `step_figures` says what each option means and which are
python-control's (``control.step_info``, 0.10).

Arrays are taken as given: no check of finiteness or monotonicity here (the compare layer's
`step_info` does those); a NaN in the response makes the figures it reaches NaN.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["CROSSINGS", "TAIL_FRACTION", "StepFigures", "settling_time", "step_figures",
           "tail_mean"]

#: how a rise or settling crossing is located between the samples
CROSSINGS = ("interpolated", "first_sample")
#: the final window of `tail_mean`: the last 10 % of the record
TAIL_FRACTION = 0.1


@dataclass(frozen=True)
class StepFigures:
    """The figures of one step response (see `step_figures`); NaN where undefined.

    Attributes:
        peak: The peak sample, signed [signal units].
        peak_time_s: Its time [s].
        final: The final value the other figures refer to [signal units].
        overshoot_pct: How far the response goes beyond ``final``, in percent; 0 when it
            does not.
        rise_time_s: From the first reach of the lower rise level to the first reach of
            the upper one [s]; NaN if a level is never reached.
        settling_time_s: When the response enters the settling band for good [s]; NaN if
            the last sample is outside the band.
    """

    peak: float
    peak_time_s: float
    final: float
    overshoot_pct: float
    rise_time_s: float
    settling_time_s: float


def tail_mean(t, y, window_s: float | None = None) -> float:
    """Mean of ``y`` over the samples with ``t >= t[-1] - window_s`` (at least the last one).

    The steady state of a record: the mean over its end averages out sensor noise and part
    of a residual oscillation, which the last sample alone does not. Default window: the
    last `TAIL_FRACTION` (10 %) of the record's duration.
    """
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    w = TAIL_FRACTION * float(t[-1] - t[0]) if window_s is None else float(window_s)
    return float(np.mean(y[t >= t[-1] - w]))


def settling_time(t, err, band: float, *, crossing: str = "interpolated") -> float:
    """When an error magnitude ``err`` (>= 0) enters the open band ``err <= band`` for good.

    The last sample with ``err > band`` and the next one bound the entry: ``"interpolated"``
    takes the straight line of ``err`` between them, ``"first_sample"`` the next sample.
    Returns a time on ``t`` [s]: ``t[0]`` if ``err`` is never outside, NaN if its last
    sample is.
    """
    t = np.asarray(t, dtype=float)
    err = np.asarray(err, dtype=float)
    outside = np.nonzero(err > band)[0]
    if outside.size == 0:
        return float(t[0])
    k = int(outside[-1])
    if k == err.size - 1:
        return math.nan
    if crossing == "first_sample":
        return float(t[k + 1])
    frac = (err[k] - band) / (err[k] - err[k + 1])
    return float(t[k] + frac * (t[k + 1] - t[k]))


def _closed_band_settling(t, y, final: float, band: float, crossing: str) -> float:
    """python-control's settling: entry into the closed band |y - final| < band |final| for
    good; t[0] if never outside, NaN if the last sample is outside."""
    if crossing == "first_sample":  # python-control's own form of the test
        outside = np.nonzero(np.abs(y / final - 1) >= band)[0]
    else:
        outside = np.nonzero(np.abs(y - final) >= band * abs(final))[0]
    if outside.size == 0:
        return float(t[0])
    k = int(outside[-1])
    if k == y.size - 1:
        return math.nan
    if crossing == "first_sample":
        return float(t[k + 1])
    # the response's straight line through the band edge it leaves by
    edge = final + np.sign(y[k] - final) * (band * abs(final))
    frac = (y[k] - edge) / (y[k] - y[k + 1])
    return float(t[k] + frac * (t[k + 1] - t[k]))


def _first_reach(t, y, level: float, sgn: float, crossing: str) -> float:
    """First time ``sgn * y`` reaches ``sgn * level`` (NaN if never): that sample, or the
    straight line between it and the one before."""
    idx = np.nonzero(sgn * (y - level) >= 0)[0]
    if idx.size == 0:
        return math.nan
    i = int(idx[0])
    if crossing == "first_sample" or i == 0:
        return float(t[i])
    frac = (level - y[i - 1]) / (y[i] - y[i - 1])
    return float(t[i - 1] + frac * (t[i] - t[i - 1]))


def step_figures(
    t,
    y,
    *,
    final: str | float = "tail_mean",
    initial: float | None = None,
    t0: float | None = None,
    crossing: str = "interpolated",
    band: float = 0.02,
    rise: tuple[float, float] = (0.1, 0.9),
) -> StepFigures:
    """Peak, overshoot, rise and settling time of a step response y(t).

    Conventions (python-control's ``control.step_info`` on sampled data is
    ``final="last", crossing="first_sample"`` with the other defaults; it reports the
    peak's magnitude):

    * ``final``, the value the response settles to: ``"tail_mean"`` (default): `tail_mean`,
      the mean over the last 10 % of the whole record, robust to noise; ``"last"``: the
      last sample (python-control's); a number: a reference value.
    * ``initial``, where the step starts from: ``None`` (default): python-control's step
      from 0: the peak is the sample of largest magnitude, overshoot and band are
      fractions of ``|final|``, and the band is closed (outside while
      ``|y - final| >= band |final|``). A number: a step from that level, as a reference
      change: the change is ``final - initial``, the peak is the extreme in its direction,
      overshoot and band are fractions of ``|change|``, and the band is open (outside
      while ``|y - final| > band |change|``, `settling_time`). With ``initial=0`` the two
      give the same figures up to rounding, except: the peak of a response whose largest
      excursion goes against the step; a sample exactly on the band edge; an interpolated
      settling crossing between two samples on either side of ``final`` (the error's
      line and the response's line cross the band at different times).
    * ``crossing``, how rise and settling crossings fall between samples:
      ``"interpolated"`` (default): on the straight line between the two samples that
      bound them (the response through the rise level or the band edge; with ``initial``
      given, the error magnitude ``|y - final|`` through the band), which moves them
      continuously with the data; ``"first_sample"``: the first sample past the level,
      the first one inside the band for good (python-control's).
    * ``t0``, when the step is: ``None`` (default): every sample, times as they are on
      ``t`` (python-control's). A number: only the samples at ``t >= t0``, and the peak
      and settling times are reported from ``t0`` (the crossings are found on ``t``, then
      ``t0`` is subtracted).
    * ``band``: the settling band, a fraction (default 0.02: 2 %).
    * ``rise``: the rise levels, fractions of the step (default 10 % to 90 %).

    Figures: ``peak`` keeps its sign; ``overshoot_pct`` is ``max(0, sgn (y_max - final))``
    in percent of ``|final|`` (or of ``|change|``), ``y_max`` the extreme in the step's
    direction ``sgn``; ``rise_time_s`` runs between the first reaches of
    ``initial + rise[i] * change``; ``settling_time_s`` is when ``|y - final|`` enters the
    band for good, the first sample time if it never leaves it. Undefined figures are NaN:
    a rise level never reached, a last sample outside the band (python-control would raise
    on the first, and gives NaN on the second).

    Args:
        t: Sample times, 1-D, increasing [s].
        y: The response on ``t``, 1-D [signal units].

    Returns:
        A `StepFigures`.

    Raises:
        ValueError: On arrays of different shapes or no samples from ``t0`` on, an unknown
            convention, a non-positive band, rise levels not ``0 <= lo < hi``, or a zero
            step (``final`` equal to ``initial``, or 0).
    """
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    if t.ndim != 1 or t.shape != y.shape or t.size == 0:
        raise ValueError(f"step figures need two 1-D arrays of one length, got shapes "
                         f"{t.shape} and {y.shape}")
    if crossing not in CROSSINGS:
        raise ValueError(f"crossing must be one of {CROSSINGS}, got {crossing!r}")
    if not (math.isfinite(band) and band > 0):
        raise ValueError(f"band must be > 0, got {band}")
    lo, hi = (float(v) for v in rise)
    if not (0.0 <= lo < hi):
        raise ValueError(f"rise fractions must satisfy 0 <= lo < hi, got {rise}")
    if isinstance(final, str):
        if final not in ("tail_mean", "last"):
            raise ValueError(f"final must be 'tail_mean', 'last' or a number, got {final!r}")
        final = tail_mean(t, y) if final == "tail_mean" else float(y[-1])
    final = float(final)
    start = 0.0 if initial is None else float(initial)
    change = final - start
    if change == 0.0 or math.isnan(change):
        raise ValueError(f"step figures: the step from {start:g} to {final:g} is zero; "
                         "relative figures are undefined")
    shift = 0.0 if t0 is None else float(t0)
    if t0 is not None:
        keep = t >= shift
        t, y = t[keep], y[keep]
        if t.size == 0:
            raise ValueError(f"step figures: no sample at or after t0 = {shift:g} s")

    sgn = math.copysign(1.0, change)
    j = int(np.argmax(sgn * y))  # the extreme in the step's direction
    excess = sgn * (y[j] - final)
    if initial is None:
        k = int(np.argmax(np.abs(y)))
        # python-control's arithmetic: 100 (max(sgn y) - |final|) / |final|
        overshoot = max(0.0, 100.0 * excess / abs(change))
        settle = _closed_band_settling(t, y, final, band, crossing)
    else:
        k = j
        # the same figure rounded in the order the tracking figures always were
        overshoot = max(0.0, excess) / abs(change) * 100.0
        settle = settling_time(t, np.abs(y - final), band * abs(change), crossing=crossing)
    rise_time = (_first_reach(t, y, start + hi * change, sgn, crossing)
                 - _first_reach(t, y, start + lo * change, sgn, crossing))
    return StepFigures(peak=float(y[k]), peak_time_s=float(t[k] - shift), final=final,
                       overshoot_pct=float(overshoot), rise_time_s=rise_time,
                       settling_time_s=settle - shift)
