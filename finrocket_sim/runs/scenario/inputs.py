"""Signals of time: one shape s(t) (step, doublet, ramp, chirp, table), used twice.

`SignalShape` is the one implementation of the shapes. An `InputTerm` puts a shape on a fin
pattern (a paper channel or one fin) [rad]: the fin command is the sum
delta(t) = sum_k pattern_k s_k(t) over a scenario's terms. A `ReferenceTerm` puts a shape
on a signal a controller tracks (theta, psi [rad], phi [rad] or phidot [rad/s]); terms on
the same signal add.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["INTERPOLATIONS", "SIGNALS", "SWEEPS", "TRACKS", "InputTerm", "ReferenceTerm",
           "SignalShape"]

SIGNALS = ("step", "doublet", "ramp", "chirp", "table")
SWEEPS = ("logarithmic", "linear")
INTERPOLATIONS = ("linear", "previous")
#: what a reference may track (the scenario's spelling) -> the tracked signal's name
TRACKS = {"pitch": "theta", "yaw": "psi", "roll_rate": "phidot", "roll_angle": "phi"}


@dataclass(frozen=True, kw_only=True)
class SignalShape:
    """One signal s(t) in SI units: times [s], frequencies [Hz], amplitude and table values
    in the unit of what the signal drives."""

    signal: str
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
        """s(t) at times t [s] (any shape)."""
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


@dataclass(frozen=True, kw_only=True)
class InputTerm(SignalShape):
    """A signal [rad] on a target fin pattern.

    target: ``pitch``, ``yaw``, ``roll`` or ``fin1`` ... ``fin4``; pattern: (4,) the fin
    pattern the signal multiplies.
    """

    target: str
    pattern: tuple


@dataclass(frozen=True, kw_only=True)
class ReferenceTerm(SignalShape):
    """A reference signal on a tracked signal ``target`` (a value of `TRACKS`: theta, psi,
    phi [rad] or phidot [rad/s])."""

    target: str

    def __post_init__(self):
        if self.target not in TRACKS.values():
            raise ValueError(f"a reference tracks one of {', '.join(TRACKS.values())}, "
                             f"not {self.target!r}")
        if self.signal not in SIGNALS:
            raise ValueError(f"a reference signal is one of {', '.join(SIGNALS)}")
        if self.signal == "doublet" and not (self.width and self.width > 0):
            raise ValueError("a doublet reference needs a width > 0 s")
        if self.signal in ("ramp", "chirp") and not (self.duration and self.duration > 0):
            raise ValueError(f"a {self.signal} reference needs a duration > 0 s")


def reference_values(references, names, t: np.ndarray) -> dict:
    """name -> (n,) summed reference values at times t, for every name in `names` (0 where
    no term tracks it); ValueError for a term on a signal not in `names`."""
    t = np.asarray(t, dtype=float)
    out = {n: np.zeros(t.size) for n in names}
    for ref in references:
        if ref.target not in out:
            raise ValueError(f"no reference on {ref.target} can be tracked here; the tracked "
                             f"signals are {', '.join(names)}")
        out[ref.target] = out[ref.target] + ref.values(t)
    return out
