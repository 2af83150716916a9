"""The compared axes: the signal each is judged by and its channel input from the fins.

Per axis the table is taken on the angle for pitch (``theta_deg``) and yaw (``psi_deg``)
and on the rate for roll (``phidot_deg_s``), as the paper does (the roll angle grows
without bound). The channel input u is the paper's Eq. 45 projection of the four
commanded fins onto the axis's fin pattern.
"""

from __future__ import annotations

import numpy as np

from finrocket_sim.core.names import CHANNELS, STEP_SIGNAL
from finrocket_sim.core.trajectory import Trajectory

__all__ = ["AXES", "EXCITED", "TABLE_SIGNAL", "channel_input", "commanded_axes"]

AXES = ("pitch", "yaw", "roll")
#: the signal of each axis in the table: the angle for pitch and yaw, the rate for roll
TABLE_SIGNAL = dict(STEP_SIGNAL)
#: below this (in the signal's unit, deg or deg/s) an input or reference counts as still
EXCITED = 1e-6


def channel_input(traj: Trajectory, axis: str) -> np.ndarray | None:
    """The paper's channel input u [deg] from the commanded fins (None without them).

    u is the least-squares projection of delta onto the channel's fin pattern (Eq. 45):
    pitch (d1 - d3)/2, yaw (d2 - d4)/2, roll (d1 + d2 + d3 + d4)/4.
    """
    names = [f"delta{i}_deg" for i in range(1, 5)]
    if not all(n in traj for n in names):
        return None
    d = np.column_stack([traj[n] for n in names])
    pattern = CHANNELS[axis][0]
    return d @ pattern / float(pattern @ pattern)


def commanded_axes(traj: Trajectory) -> list[str]:
    """Axes whose channel input is non-zero; without fin columns, axes whose signal moves."""
    out = []
    for axis in AXES:
        u = channel_input(traj, axis)
        if u is None:
            y = traj[TABLE_SIGNAL[axis]] if TABLE_SIGNAL[axis] in traj else None
            if y is not None and np.ptp(y) >= EXCITED:
                out.append(axis)
        elif np.max(np.abs(u)) >= EXCITED:
            out.append(axis)
    return out
