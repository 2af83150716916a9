"""Input signals: one signal s(t) [rad] on a fin pattern (a paper channel or one fin).

The fin command is the sum delta(t) = sum_k pattern_k s_k(t) over a scenario's terms.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["INTERPOLATIONS", "SIGNALS", "SWEEPS", "InputTerm"]

SIGNALS = ("step", "doublet", "ramp", "chirp", "table")
SWEEPS = ("logarithmic", "linear")
INTERPOLATIONS = ("linear", "previous")


@dataclass(frozen=True)
class InputTerm:
    """One input signal s(t) [rad] on a target fin pattern.

    target: ``pitch``, ``yaw``, ``roll`` or ``fin1`` ... ``fin4``; pattern: (4,) the fin
    pattern the signal multiplies. Times [s], frequencies [Hz], amplitude [rad].
    """

    signal: str
    target: str
    pattern: tuple
    amplitude: float = 0.0
    start: float = 0.0
    stop: float | None = None
    width: float | None = None
    duration: float | None = None
    f0: float | None = None
    f1: float | None = None
    sweep: str = "logarithmic"
    table_t: tuple = ()
    table_y: tuple = ()
    interpolation: str = "linear"
    file: str | None = None

    def values(self, t: np.ndarray) -> np.ndarray:
        """s(t) [rad] at times t [s] (any shape)."""
        t = np.asarray(t, dtype=float)
        tau = t - self.start
        a = self.amplitude
        if self.signal == "step":
            on = tau >= 0
            if self.stop is not None:
                on &= t < self.stop
            return np.where(on, a, 0.0)
        if self.signal == "doublet":
            w = self.width
            return np.where((tau >= 0) & (tau < w), a, np.where((tau >= w) & (tau < 2 * w),
                                                                -a, 0.0))
        if self.signal == "ramp":
            return a * np.clip(tau / self.duration, 0.0, 1.0)
        if self.signal == "chirp":
            big_t = self.duration
            x = np.clip(tau, 0.0, big_t)
            if self.sweep == "linear":
                phase = 2 * math.pi * (self.f0 * x + (self.f1 - self.f0) * x**2 / (2 * big_t))
            else:
                k = self.f1 / self.f0
                if abs(k - 1.0) < 1e-12:
                    phase = 2 * math.pi * self.f0 * x
                else:
                    phase = 2 * math.pi * self.f0 * big_t / math.log(k) * (k ** (x / big_t) - 1)
            return np.where((tau >= 0) & (tau <= big_t), a * np.sin(phase), 0.0)
        if self.signal == "table":
            tt, yy = np.asarray(self.table_t), np.asarray(self.table_y)
            if self.interpolation == "linear":
                return np.interp(t, tt, yy)
            idx = np.clip(np.searchsorted(tt, t, side="right") - 1, 0, tt.size - 1)
            return yy[idx]
        raise AssertionError(self.signal)  # pragma: no cover - validated at load
