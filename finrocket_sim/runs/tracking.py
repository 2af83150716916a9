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

Peak, overshoot and settling time are `finrocket_sim.core.step_figures.step_figures` for a
step from the reference before the change to the final reference, at the change's time.
"""

from __future__ import annotations

import math

import numpy as np

from finrocket_sim.core import step_figures as sf
from finrocket_sim.core.trajectory import Trajectory

__all__ = ["AXIS_OF", "SETTLING_BAND", "settling_time", "tracking_figures", "tracking_summary"]

#: the summary's axis of each tracked signal
AXIS_OF = {"theta": "pitch", "psi": "yaw", "phi": "roll", "phidot": "roll"}
SETTLING_BAND = 0.02
_TAIL = sf.TAIL_FRACTION  # steady state: the last 10 % of the record, as the step figures


def tracking_figures(t: np.ndarray, ref: np.ndarray, y: np.ndarray) -> dict:
    """The figures of the module docstring for one signal (its own unit)."""
    t, ref, y = (np.asarray(a, dtype=float) for a in (t, ref, y))
    changed = np.nonzero(ref[1:] != ref[:-1])[0]
    # the window measured from the start: where 90 % of the duration is a sample time, it
    # can round to hold one sample less than `sf.tail_mean`'s t >= t[-1] - 0.1 (t[-1] - t[0]);
    # kept so that recorded steady states stay the same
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
    e = ref[i0:] - y[i0:]
    out.update(reference_change=delta, change_time_s=t0, max_abs_error=float(np.max(np.abs(e))),
               rms_error=_rms(e))
    if delta == 0.0:  # the last change returned to the same value: no step to measure
        out.update(peak=None, overshoot_pct=None, settling_time_s=None)
        return out
    f = sf.step_figures(t, y, t0=t0, initial=float(ref[i0 - 1]), final=float(ref[-1]),
                        band=SETTLING_BAND)
    out.update(peak=f.peak, overshoot_pct=f.overshoot_pct,
               settling_time_s=None if math.isnan(f.settling_time_s) else f.settling_time_s)
    return out


def _rms(e: np.ndarray) -> float:
    return float(np.sqrt(np.mean(e**2)))


def settling_time(t: np.ndarray, err: np.ndarray, band: float, t0: float) -> float | None:
    """Time from t0 after which the error magnitude err stays within band (crossing
    interpolated, `finrocket_sim.core.step_figures.settling_time`); t[0] - t0 if it never
    leaves the band, None if its last sample is outside."""
    s = sf.settling_time(t, err, band) - t0
    return None if math.isnan(s) else s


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
