"""Step-response characteristics with python-control's definitions, on sampled data.

See `step_info` for where they differ from ``control.step_info`` by design.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from finrocket_sim.compare.arrays import as_1d, as_time, finite_scalar, same_length
from finrocket_sim.compare.metrics import steady_state

__all__ = ["StepInfo", "step_info"]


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
    tt = as_time("t", t, min_size=2)
    yy = as_1d("y", y, min_size=2)
    same_length(t=tt, y=yy)
    yf = steady_state(tt, yy) if y_final is None else finite_scalar("y_final", y_final)
    if yf == 0.0:
        raise ValueError("step_info: y_final is zero; relative figures are undefined")
    band = finite_scalar("settling_band", settling_band)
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
