"""The safety limits every fin command passes before it is sent to the rig."""

from __future__ import annotations

import math

import numpy as np

from finrocket_sim.rig.drive.options import DriveConfigError, DriveOptions
from finrocket_sim.rig.protocol import FIN_ANGLE_LIMIT_DEG

__all__ = ["CommandLimiter"]


class CommandLimiter:
    """Deflection and slew limits applied to every command before it is sent.

    Args:
        max_deflection_rad: |delta_i| <= this [rad].
        max_rate_rad_s: Slew limit [rad/s]; per cycle the command moves at most
            ``max_rate_rad_s * period_s`` from the previous one sent.
        period_s: Nominal cycle period [s].

    The first command slews from neutral (the rig starts with its fins centred
    by its watchdog).
    """

    def __init__(self, max_deflection_rad: float, max_rate_rad_s: float, period_s: float):
        if not (math.isfinite(max_deflection_rad) and 0 < max_deflection_rad <= math.pi / 2):
            raise DriveConfigError(
                f"max deflection {math.degrees(max_deflection_rad)!r} deg: allowed 0 < x <= 90 deg"
            )
        if not (math.isfinite(max_rate_rad_s) and max_rate_rad_s > 0):
            raise DriveConfigError(
                f"max fin rate {math.degrees(max_rate_rad_s)!r} deg/s: allowed > 0"
            )
        self.max_deflection_rad = float(max_deflection_rad)
        self.max_rate_rad_s = float(max_rate_rad_s)
        self.max_step_rad = self.max_rate_rad_s * float(period_s)
        self.last = np.zeros(4)
        self.clipped = 0  # commands changed by the deflection limit
        self.slewed = 0  # commands changed by the slew limit

    @classmethod
    def for_drive(cls, params, options: DriveOptions) -> CommandLimiter:
        """The limiter of a drive: the preset's servo limits unless the options set them.

        The deflection limit is at most 90 deg, the protocol's bound on a COMMAND.
        """
        o = options
        lim = o.max_deflection_rad
        if lim is None:
            lim = params.servo.deflection_range
        rate = o.max_rate_rad_s if o.max_rate_rad_s is not None else params.servo.rate_limit
        return cls(min(lim, math.radians(FIN_ANGLE_LIMIT_DEG)), rate, 1.0 / o.rate_hz)

    def __call__(self, u_rad: np.ndarray) -> np.ndarray:
        """The limited command [rad] for a requested one (4,) [rad].

        Raises:
            ValueError: If the request is not 4 finite numbers.
        """
        u = np.asarray(u_rad, dtype=float).reshape(-1)
        if u.shape != (4,) or not np.all(np.isfinite(u)):
            raise ValueError(f"fin command must be 4 finite angles, got {u_rad!r}")
        lim = self.max_deflection_rad
        c = np.clip(u, -lim, lim)
        if np.any(c != u):
            self.clipped += 1
        # only a step past the limit is changed: last + (c - last) is not always c in
        # floating point, and a command within the limit is sent exactly as asked
        step = c - self.last
        over = np.abs(step) > self.max_step_rad
        s = np.where(over, self.last + np.copysign(self.max_step_rad, step), c)
        if np.any(over):
            self.slewed += 1
        self.last = s
        return s.copy()

    def neutral(self) -> np.ndarray:
        """Record that neutral was commanded (no slew limit: centring is the safe state)."""
        self.last = np.zeros(4)
        return self.last.copy()
