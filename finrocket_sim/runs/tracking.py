"""How well a closed loop tracks its references: figures per axis, against the reference.

For each tracked signal (``ref_<signal>`` and the true ``<signal>`` columns of a closed-loop
trajectory, `finrocket_sim.runs.closed_loop`): the reference's last change is found (the
last sample where it differs from the one before; a ramp's end, a step's time), and with
Delta = final reference - reference before that change:

- ``reference_final``, ``reference_change``, ``change_time_s``;
- ``peak``: the response's extreme after the change in the direction of Delta;
- ``overshoot_pct``: how far the peak goes beyond the final reference, in % of |Delta|;
- ``settling_time_s``: from the change until the error stays within 2 % of |Delta|
  (interpolated between the samples; null if the last sample is outside);
- ``steady_state``: the mean of the response over the last 10 % of the record, and
  ``steady_state_error`` = final reference - steady state;
- ``max_abs_error``, ``rms_error``: of the tracking error after the change (over the whole
  record when the reference never changes: regulation, where only these and the steady
  state are defined).
"""

from __future__ import annotations

import math

import numpy as np

from finrocket_sim.core.trajectory import Trajectory

__all__ = ["AXIS_OF", "SETTLING_BAND", "settling_time", "tracking_figures", "tracking_summary"]

#: the summary's axis of each tracked signal
AXIS_OF = {"theta": "pitch", "psi": "yaw", "phi": "roll", "phidot": "roll"}
SETTLING_BAND = 0.02
_TAIL = 0.1  # steady state: the last 10 % of the record, as the step figures


def tracking_figures(t: np.ndarray, ref: np.ndarray, y: np.ndarray) -> dict:
    """The figures of the module docstring for one signal (its own unit)."""
    t, ref, y = (np.asarray(a, dtype=float) for a in (t, ref, y))
    changed = np.nonzero(ref[1:] != ref[:-1])[0]
    tail = t >= t[0] + (1 - _TAIL) * (t[-1] - t[0])
    steady = float(np.mean(y[tail]))
    out = {"reference_final": float(ref[-1]), "steady_state": steady,
           "steady_state_error": float(ref[-1] - steady)}
    if changed.size == 0:
        e = ref - y
        out.update(reference_change=0.0, change_time_s=None, peak=float(y[np.argmax(np.abs(y))]),
                   overshoot_pct=None, settling_time_s=None,
                   max_abs_error=float(np.max(np.abs(e))), rms_error=_rms(e))
        return out
    i0 = int(changed[-1]) + 1
    delta = float(ref[-1] - ref[i0 - 1])
    t0 = float(t[i0])
    seg_t, seg_y = t[i0:], y[i0:]
    e = ref[i0:] - seg_y
    out.update(reference_change=delta, change_time_s=t0, max_abs_error=float(np.max(np.abs(e))),
               rms_error=_rms(e))
    if delta == 0.0:  # the last change returned to the same value: no step to measure
        out.update(peak=None, overshoot_pct=None, settling_time_s=None)
        return out
    sgn = math.copysign(1.0, delta)
    k = int(np.argmax(sgn * seg_y))
    peak = float(seg_y[k])
    out["peak"] = peak
    out["overshoot_pct"] = max(0.0, sgn * (peak - ref[-1])) / abs(delta) * 100.0
    out["settling_time_s"] = settling_time(seg_t, np.abs(seg_y - ref[-1]),
                                       SETTLING_BAND * abs(delta), t0)
    return out


def _rms(e: np.ndarray) -> float:
    return float(np.sqrt(np.mean(e**2)))


def settling_time(t: np.ndarray, err: np.ndarray, band: float, t0: float) -> float | None:
    """Time from t0 after which err stays within band (crossing interpolated)."""
    outside = np.nonzero(err > band)[0]
    if outside.size == 0:
        return 0.0
    j = int(outside[-1])
    if j == err.size - 1:
        return None
    frac = (err[j] - band) / (err[j] - err[j + 1])
    return float(t[j] + frac * (t[j + 1] - t[j]) - t0)


def tracking_summary(traj: Trajectory) -> dict:
    """axis -> figures (plus ``signal`` and ``unit``) for every tracked signal of a
    closed-loop trajectory (``ref_*`` columns); {} for an open-loop one."""
    out = {}
    for name in traj.names:
        if not name.startswith("ref_"):
            continue
        col = name.removeprefix("ref_")
        signal = col.rsplit("_deg", 1)[0]
        entry = {"signal": col, "unit": traj.unit(col)}
        entry.update(tracking_figures(traj.t, traj[name], traj[col]))
        out[AXIS_OF[signal]] = entry
    return out
