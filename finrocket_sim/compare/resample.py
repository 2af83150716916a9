"""Resampling a record onto another's sample times (linear, no extrapolation)."""

from __future__ import annotations

import numpy as np

from finrocket_sim.compare.arrays import as_1d, as_time, finite_scalar, same_length

__all__ = ["to_common_grid"]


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
    tr = as_1d("t_ref", t_ref)
    ts = as_time("t", t)
    ys = as_1d("y", y)
    same_length(t=ts, y=ys)
    tol = finite_scalar("atol_s", atol_s)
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
