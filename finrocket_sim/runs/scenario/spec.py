"""The validated scenario (SI units), its initial state, and the frame time base.

A closed-loop scenario also holds a controller (a `finrocket_sim.control.interface.Controller`,
kept as a prototype: every run takes its own fresh copy, `Scenario.new_controller`) and the
reference signals it tracks; its ``inputs`` are then disturbances added to the controller's
fin command.

Outputs are sampled every ``1 / sample_rate`` seconds, a whole number of physics steps;
the fin commands and the wind are sampled at the same instants and held in between
(zero-order hold, as the rig's computer drives its servos). Sample k is at
``t_k = k / sample_rate`` for k = 0 ... duration * sample_rate.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any

import numpy as np

from finrocket_sim.params.schema import Params
from finrocket_sim.runs.scenario.inputs import reference_values
from finrocket_sim.runs.scenario.wind import Wind

__all__ = ["InitialState", "Scenario", "frame_steps"]


@dataclass(frozen=True)
class InitialState:
    """Initial gimbal angles (phi, theta, psi) [rad], their rates [rad/s], fin angles [rad]."""

    euler: tuple = (0.0, 0.0, 0.0)
    euler_rates: tuple = (0.0, 0.0, 0.0)
    fins: tuple = (0.0, 0.0, 0.0, 0.0)


@dataclass(frozen=True)
class Scenario:
    """A validated scenario, SI units (see the module docstring and scenarios/README.md).

    duration [s], sample_rate [Hz]; `params` is the resolved preset.
    """

    name: str
    description: str
    source: str
    preset: str
    params: Params = field(repr=False)
    config: str
    duration: float
    sample_rate: float
    seed: int
    inputs: tuple
    wind: Wind
    initial: InitialState
    controller: Any = field(default=None, repr=False, compare=False)
    references: tuple = ()
    raw: dict = field(repr=False, compare=False, default_factory=dict)
    # one uncertain rig's draws (a sweep's run; a scenario file leaves them at the preset's):
    aero_scales: tuple = (1.0, 1.0, 1.0)  # fin lift, body lift, drag coefficient scales [-]
    fin_bias: tuple = (0.0, 0.0, 0.0, 0.0)  # servo zero error of each fin [rad]
    computation_delay: float | None = None  # measurement to servo [s]; None: the controller's
    imu_seed: int | None = None  # the IMU noise's seed; None: `seed`

    @property
    def closed_loop(self) -> bool:
        """True when a controller flies the scenario (its inputs are disturbances)."""
        return self.controller is not None

    def new_controller(self):
        """A fresh copy of the scenario's controller (reset), for one run."""
        if self.controller is None:
            raise ValueError(f"scenario '{self.name}' has no controller")
        ctl = copy.deepcopy(self.controller)
        ctl.reset()
        return ctl

    @property
    def tracked(self) -> tuple:
        """The signals the controller tracks (theta, psi, phi or phidot); () open loop."""
        return () if self.controller is None else tuple(self.controller.law.reference_names)

    def reference_values(self, t: np.ndarray | None = None) -> dict:
        """name -> (n,) reference [rad or rad/s] of every tracked signal at times t."""
        t = self.times() if t is None else np.asarray(t, dtype=float)
        return reference_values(self.references, self.tracked, t)

    @property
    def timestep(self) -> float:
        """Physics time step of the preset [s]."""
        return self.params.simulation.timestep

    @property
    def steps_per_sample(self) -> int:
        """Physics steps per output sample."""
        return round(1.0 / (self.sample_rate * self.timestep))

    @property
    def sample_period(self) -> float:
        """Output sample period [s] (a whole number of physics steps)."""
        return self.steps_per_sample * self.timestep

    @property
    def n_samples(self) -> int:
        """Samples k = 0 ... duration * sample_rate."""
        return round(self.duration / self.sample_period) + 1

    @property
    def total_steps(self) -> int:
        """Physics steps from t = 0 to t = duration."""
        return (self.n_samples - 1) * self.steps_per_sample

    def times(self) -> np.ndarray:
        """(n,) sample times t_k = k * sample_period [s]."""
        return np.arange(self.n_samples) * self.sample_period

    def fin_commands(self, t: np.ndarray | None = None) -> np.ndarray:
        """(n, 4) commanded fin deflections delta_1..4 [rad] at times t (default: samples);
        in a closed-loop scenario the disturbance added to the controller's command."""
        t = self.times() if t is None else np.asarray(t, dtype=float)
        out = np.zeros((t.size, 4))
        for term in self.inputs:
            out += np.outer(term.values(t), term.pattern)
        return out

    def rngs(self) -> tuple[np.random.Generator, int]:
        """(turbulence generator, IMU noise seed) derived from `seed` (independent streams)."""
        child = np.random.SeedSequence(self.seed).spawn(1)[0]
        return np.random.default_rng(child), self.seed if self.imu_seed is None else self.imu_seed

    def air_velocity(self, t: np.ndarray | None = None) -> np.ndarray:
        """(n, 3) air velocity in tunnel axes [m/s] at the samples (seeded turbulence)."""
        t = self.times() if t is None else np.asarray(t, dtype=float)
        return self.wind.air_velocity(t, self.rngs()[0])

    def mean_air_speed(self) -> float:
        """Time-averaged deterministic free-stream speed over the run [m/s]."""
        return self.wind.mean_speed(self.times())


def frame_steps(duration: float, fps: float, timestep: float) -> tuple[np.ndarray, np.ndarray]:
    """Frame indices k = 0 ... floor(duration fps) and the physics step nearest k / fps.

    Integer arithmetic on exact fractions (each number is first rounded to a fraction with
    a denominator below 1e9): frame k shows the state after n_k = round(k / (fps dt))
    steps, at t = n_k dt, within half a time step of k / fps. Returns (k, n_k).
    """
    fr = Fraction(fps).limit_denominator(10**9)
    dt = Fraction(timestep).limit_denominator(10**9)
    dur = Fraction(duration).limit_denominator(10**9)
    if fr <= 0:
        raise ValueError(f"fps must be > 0, got {fps}")
    last = math.floor(dur * fr)
    k = np.arange(last + 1)
    steps = np.array([round(Fraction(int(i)) / (fr * dt)) for i in k], dtype=np.int64)
    return k, steps
