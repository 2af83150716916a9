"""Tunnel air: the mean free-stream speed and its perturbation (constant part, steps,
1-cosine gusts and seeded first-order turbulence), in tunnel axes.

The air velocity in tunnel axes (x upstream, y right, z down, the body axes at trim) is
(-(V + u), v, w). Turbulence is a first-order (Dryden-like) filtered white noise per
component: an Ornstein-Uhlenbeck process of standard deviation ``intensity`` [m/s] and
correlation time ``length_scale / V`` [s] (spectrum 2 sigma^2 tau / (1 + (omega tau)^2)),
discretised exactly at the sample period and started from its stationary distribution.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["Gust", "Turbulence", "Wind", "WindStep"]


@dataclass(frozen=True)
class WindStep:
    """A step change of the wind perturbation (u, v, w) [m/s] at `time` [s]."""

    time: float
    change: tuple


@dataclass(frozen=True)
class Gust:
    """A 1-cosine gust: (u, v, w) = peak (1 - cos(2 pi (t - start)/duration)) / 2 [m/s]."""

    start: float
    duration: float
    peak: tuple


@dataclass(frozen=True)
class Turbulence:
    """First-order (Dryden-like) turbulence: intensity (3,) rms [m/s], length_scale [m]."""

    intensity: tuple
    length_scale: float


@dataclass(frozen=True)
class Wind:
    """Tunnel air: mean speed V [m/s] and the perturbation (u, v, w) [m/s] in tunnel axes."""

    speed: float
    constant: tuple = (0.0, 0.0, 0.0)
    steps: tuple = ()
    gusts: tuple = ()
    turbulence: Turbulence | None = None

    @property
    def varies(self) -> bool:
        """True when the wind changes in time (steps, gusts or turbulence)."""
        return bool(self.steps or self.gusts or self.turbulence is not None)

    @property
    def has_crossflow(self) -> bool:
        """True when any part of the wind has a lateral (v) or vertical (w) component."""
        vecs = [self.constant] + [s.change for s in self.steps] + [g.peak for g in self.gusts]
        if self.turbulence is not None:
            vecs.append((0.0, *self.turbulence.intensity[1:]))
        return any(abs(x[1]) > 0 or abs(x[2]) > 0 for x in vecs)

    def deterministic(self, t: np.ndarray) -> np.ndarray:
        """(n, 3) perturbation (u, v, w) [m/s] without turbulence at times t [s]."""
        t = np.asarray(t, dtype=float)
        out = np.tile(np.asarray(self.constant, dtype=float), (t.size, 1))
        for s in self.steps:
            out += np.outer(t >= s.time, s.change)
        for g in self.gusts:
            tau = t - g.start
            shape = np.where((tau >= 0) & (tau <= g.duration),
                             0.5 * (1 - np.cos(2 * math.pi * tau / g.duration)), 0.0)
            out += np.outer(shape, g.peak)
        return out

    def perturbation(self, t: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """(n, 3) perturbation (u, v, w) [m/s] on a uniform grid t [s], turbulence included."""
        out = self.deterministic(t)
        if self.turbulence is not None and t.size:
            out += _ou_noise(t, self.turbulence, self.mean_speed(t), rng)
        return out

    def mean_speed(self, t: np.ndarray) -> float:
        """Time-average of the deterministic free-stream speed V + u over the grid t [m/s]."""
        return float(self.speed + np.mean(self.deterministic(t)[:, 0]))

    def air_velocity(self, t: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """(n, 3) air velocity in tunnel axes (x upstream, y right, z down) [m/s]."""
        pert = self.perturbation(t, rng)
        return np.column_stack([-(self.speed + pert[:, 0]), pert[:, 1], pert[:, 2]])


def _ou_noise(t: np.ndarray, turb: Turbulence, speed: float,
              rng: np.random.Generator) -> np.ndarray:
    """First-order filtered white noise (see the module docstring), (n, 3) [m/s]."""
    n = t.size
    sigma = np.asarray(turb.intensity, dtype=float)
    tau = turb.length_scale / max(speed, 1e-9)
    dt = float(t[1] - t[0]) if n > 1 else 0.0
    a = math.exp(-dt / tau)
    b = math.sqrt(max(0.0, 1.0 - a * a))
    e = rng.standard_normal((n, 3))
    out = np.empty((n, 3))
    out[0] = sigma * e[0]
    for k in range(1, n):
        out[k] = a * out[k - 1] + b * sigma * e[k]
    return out
