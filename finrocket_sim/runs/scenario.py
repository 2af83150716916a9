"""Scenario files: what to feed a backend (inputs, wind, initial state) and for how long.

A scenario is a YAML mapping; every physical value is written as ``{value: ..., unit: ...}``
(the units a key accepts are listed in ``scenarios/README.md`` and in the error messages).
Angles are degrees (or radians) in the file and radians here, past the edge. Loading
rejects unknown keys, wrong types, wrong units and non-physical values with a
`ScenarioError` that names the file, the key path and the fix.

Time base. Outputs are sampled every ``1 / sample_rate`` seconds, which must be a whole
number of physics steps; the fin commands and the wind are sampled at the same instants
and held in between (zero-order hold, as the rig's computer drives its servos). Sample k
is at ``t_k = k / sample_rate`` for k = 0 ... duration * sample_rate.

Inputs. Each entry of ``inputs`` is one signal s(t) [rad] on a target: a paper channel
(``channel: pitch|yaw|roll``, the fin patterns U_theta = [1 0 -1 0], U_psi = [0 1 0 -1],
U_phi = [1 1 1 1] of Eq. 45) or one fin (``fin: 1..4``). The fin command is the sum
delta(t) = sum_k pattern_k s_k(t).

Wind. The air velocity in tunnel axes (x upstream, y right, z down, the body axes at
trim) is (-(V + u), v, w): V the mean free-stream speed, (u, v, w) the perturbation
(u > 0: faster air), made of a constant part, steps, 1-cosine gusts and seeded
turbulence. Turbulence is a first-order (Dryden-like) filtered white noise per component:
an Ornstein-Uhlenbeck process of standard deviation ``intensity`` [m/s] and correlation
time ``length_scale / V`` [s] (spectrum 2 sigma^2 tau / (1 + (omega tau)^2)), discretised
exactly at the sample period and started from its stationary distribution.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from finrocket_sim.core.errors import UserError
from finrocket_sim.core.names import CHANNELS, CONFIGS
from finrocket_sim.params.schema import Params, load_preset

__all__ = [
    "CONFIGS", "SIGNALS", "Gust", "InitialState", "InputTerm", "Scenario", "ScenarioError",
    "Turbulence", "Wind", "WindStep", "frame_steps", "load_scenario", "scenario_from_dict",
]

SIGNALS = ("step", "doublet", "ramp", "chirp", "table")
SWEEPS = ("logarithmic", "linear")
INTERPOLATIONS = ("linear", "previous")

_DEG = math.pi / 180.0
UNITS: dict[str, dict[str, float]] = {
    "time": {"s": 1.0, "ms": 1e-3},
    "angle": {"deg": _DEG, "rad": 1.0},
    "rate": {"deg/s": _DEG, "rad/s": 1.0},
    "speed": {"m/s": 1.0},
    "length": {"m": 1.0, "mm": 1e-3},
    "frequency": {"Hz": 1.0},
}
_TOP_KEYS = ("name", "description", "preset", "config", "duration", "sample_rate", "seed",
             "inputs", "wind", "initial_state")
_SIGNAL_KEYS = {
    "step": {"amplitude", "start", "stop"},
    "doublet": {"amplitude", "start", "width"},
    "ramp": {"amplitude", "start", "duration"},
    "chirp": {"amplitude", "start", "duration", "f0", "f1", "sweep"},
    "table": {"file", "column", "unit", "interpolation"},
}
_TARGET_KEYS = {"channel", "fin", "signal", "note"}
_FIN_PATTERNS = {f"fin{i + 1}": tuple(float(i == k) for k in range(4)) for i in range(4)}
_REL = 1e-9  # relative tolerance of the "whole multiple" checks


class ScenarioError(UserError, ValueError):
    """A scenario is malformed; the message names the file, the key path and the fix."""


# ---------------------------------------------------------------------------------------
# data
# ---------------------------------------------------------------------------------------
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
    """First-order filtered white noise (see module docstring), (n, 3) [m/s]."""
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
    raw: dict = field(repr=False, compare=False, default_factory=dict)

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
        """(n, 4) commanded fin deflections delta_1..4 [rad] at times t (default: samples)."""
        t = self.times() if t is None else np.asarray(t, dtype=float)
        out = np.zeros((t.size, 4))
        for term in self.inputs:
            out += np.outer(term.values(t), term.pattern)
        return out

    def rngs(self) -> tuple[np.random.Generator, int]:
        """(turbulence generator, IMU noise seed) derived from `seed` (independent streams)."""
        child = np.random.SeedSequence(self.seed).spawn(1)[0]
        return np.random.default_rng(child), self.seed

    def air_velocity(self, t: np.ndarray | None = None) -> np.ndarray:
        """(n, 3) air velocity in tunnel axes [m/s] at the samples (seeded turbulence)."""
        t = self.times() if t is None else np.asarray(t, dtype=float)
        return self.wind.air_velocity(t, self.rngs()[0])

    def mean_air_speed(self) -> float:
        """Time-averaged deterministic free-stream speed over the run [m/s]."""
        return self.wind.mean_speed(self.times())


# ---------------------------------------------------------------------------------------
# loading and validation
# ---------------------------------------------------------------------------------------
def load_scenario(path: str | Path, *, overrides: dict | None = None) -> Scenario:
    """Load and validate a scenario file.

    overrides: dotted key paths to replace before validation, e.g.
    ``{"config": "ideal", "duration.value": 30}`` (validated like the file itself).
    """
    path = Path(path)
    if not path.is_file():
        raise ScenarioError(f"{path}: no such scenario file")
    try:
        raw = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise ScenarioError(f"{path}: not valid YAML: {exc}") from None
    if overrides:
        if not isinstance(raw, dict):
            raise ScenarioError(f"{path}: a scenario is a mapping, got {type(raw).__name__}")
        for key, value in overrides.items():
            _set_dotted(raw, key, value)
    return scenario_from_dict(raw, source=str(path), base_dir=path.parent)


def _set_dotted(raw: dict, dotted: str, value: Any) -> None:
    *head, last = dotted.split(".")
    node = raw
    for k in head:
        node = node.setdefault(k, {})
    node[last] = value


def scenario_from_dict(raw: Any, *, source: str = "<dict>",
                       base_dir: str | Path = ".") -> Scenario:
    """Build and validate a `Scenario` from a mapping (as read from YAML).

    base_dir: folder that relative paths (preset file, CSV tables) are resolved against.
    """
    v = _Validator(source, Path(base_dir))
    if not isinstance(raw, dict):
        raise ScenarioError(f"{source}: a scenario is a mapping of keys "
                            f"({', '.join(_TOP_KEYS)}), got {type(raw).__name__}")
    v.reject_unknown(raw, _TOP_KEYS, "")
    name = v.string(raw, "name", "", required=True)
    description = v.string(raw, "description", "", default="")
    preset = v.string(raw, "preset", "", default="paper")
    params = _load_params(preset, v)
    config = v.choice(raw, "config", "", CONFIGS, default="ideal")
    duration = v.quantity(raw, "duration", "", "time", check="positive", required=True)
    rate = v.quantity(raw, "sample_rate", "", "frequency", check="positive", default=100.0)
    seed = raw.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ScenarioError(f"{source}: 'seed' must be a non-negative integer, got {seed!r}")
    _check_time_base(v, params, duration, rate)
    inputs = v.inputs(raw.get("inputs", []), rate)
    wind = v.wind(raw.get("wind", {}), params.air.speed)
    initial = v.initial(raw.get("initial_state", {}), params, config)
    return Scenario(name=name, description=description, source=source, preset=preset,
                    params=params, config=config, duration=duration, sample_rate=rate,
                    seed=seed, inputs=tuple(inputs), wind=wind, initial=initial, raw=raw)


def _load_params(preset: str, v: _Validator) -> Params:
    if preset.endswith((".yaml", ".yml")) or "/" in preset:
        path = Path(preset)
        if not path.is_absolute():
            path = v.base_dir / path
        return load_preset(path)
    return load_preset(preset)


def _check_time_base(v: _Validator, p: Params, duration: float, rate: float) -> None:
    dt = p.simulation.timestep
    steps = 1.0 / (rate * dt)
    if round(steps) < 1 or abs(steps - round(steps)) > _REL * steps:
        raise ScenarioError(
            f"{v.source}: 'sample_rate' {rate:g} Hz: its period {1e3 / rate:.6g} ms is not a "
            f"whole number of physics steps ({dt * 1e3:g} ms, preset {p.name}); choose a rate "
            f"that divides {1 / dt:g} Hz, e.g. {1 / (max(1, round(steps)) * dt):g} Hz")
    period = round(steps) * dt
    n = duration / period
    if abs(n - round(n)) > _REL * max(n, 1.0):
        raise ScenarioError(
            f"{v.source}: 'duration' {duration:g} s is not a whole number of sample periods "
            f"({period:g} s at sample_rate {rate:g} Hz); use e.g. {round(n) * period:g} s")


class _Validator:
    """Validation helpers that know the file name (for the messages)."""

    def __init__(self, source: str, base_dir: Path):
        self.source = source
        self.base_dir = base_dir

    def err(self, key: str, msg: str) -> ScenarioError:
        return ScenarioError(f"{self.source}: '{key}' {msg}")

    @staticmethod
    def join(path: str, key: str | int) -> str:
        if isinstance(key, int):
            return f"{path}[{key}]"
        return f"{path}.{key}" if path else key

    def reject_unknown(self, d: dict, allowed, path: str) -> None:
        for k in d:
            if k not in allowed:
                where = self.join(path, str(k))
                raise ScenarioError(f"{self.source}: unknown key '{where}'; allowed here: "
                                    f"{', '.join(sorted(allowed))}")

    def mapping(self, raw: Any, path: str) -> dict:
        if raw is None:
            return {}
        if not isinstance(raw, dict):
            raise self.err(path, f"must be a mapping, got {type(raw).__name__} {raw!r}")
        return raw

    def string(self, d: dict, key: str, path: str, *, required: bool = False,
               default: str | None = None) -> str:
        where = self.join(path, key)
        if key not in d:
            if required:
                raise self.err(where, "is missing: give the scenario a name (a string)")
            return default
        val = d[key]
        if not isinstance(val, str) or not val:
            raise self.err(where, f"must be a non-empty string, got {val!r}")
        return val

    def choice(self, d: dict, key: str, path: str, choices, *, default=None):
        where = self.join(path, key)
        if key not in d:
            if default is None:
                raise self.err(where, f"is missing; allowed: {', '.join(choices)}")
            return default
        val = d[key]
        if val not in choices:
            raise self.err(where, f"is {val!r}; allowed: {', '.join(map(str, choices))}")
        return val

    def quantity(self, d: dict, key: str, path: str, kind: str, *, check: str = "any",
                 required: bool = False, default: float | None = None,
                 size: int | None = None, broadcast: bool = False):
        """A ``{value, unit}`` leaf in SI; size: a list of that many numbers."""
        where = self.join(path, key)
        units = UNITS[kind]
        if key not in d:
            if required:
                raise self.err(where, f"is missing; write it as {{value: ..., unit: "
                                      f"{'|'.join(units)}}}")
            return default
        leaf = d[key]
        if not isinstance(leaf, dict) or "value" not in leaf:
            raise self.err(where, f"must be a mapping {{value: ..., unit: {'|'.join(units)}}}, "
                                  f"got {leaf!r}")
        self.reject_unknown(leaf, ("value", "unit", "note"), where)
        unit = leaf.get("unit")
        if unit not in units:
            raise self.err(f"{where}.unit", f"is {unit!r}; allowed for this {kind}: "
                                            f"{', '.join(units)}")
        factor = units[unit]
        value = leaf["value"]
        if size is None:
            if not _is_number(value):
                raise self.err(f"{where}.value", f"must be a finite number, got {value!r}")
            x = float(value) * factor
            self.check(x, check, where, unit, factor)
            return x
        if broadcast and _is_number(value):
            value = [value] * size
        if (not isinstance(value, list) or len(value) != size
                or not all(_is_number(x) for x in value)):
            extra = " (or one number for all)" if broadcast else ""
            raise self.err(f"{where}.value", f"must be a list of {size} finite numbers{extra}, "
                                             f"got {value!r}")
        xs = tuple(float(x) * factor for x in value)
        for x in xs:
            self.check(x, check, where, unit, factor)
        return xs

    def check(self, x: float, check: str, where: str, unit: str, factor: float) -> None:
        ok = {"positive": x > 0, "nonneg": x >= 0, "any": True}[check]
        if not ok:
            need = {"positive": "> 0", "nonneg": ">= 0"}[check]
            raise self.err(where, f"is {x / factor:g} {unit}; it must be {need}")

    # --- inputs ---------------------------------------------------------------------
    def inputs(self, raw: Any, rate: float) -> list[InputTerm]:
        if raw is None:
            return []
        if not isinstance(raw, list):
            raise self.err("inputs", "must be a list of input terms (each with 'signal' and "
                                     "'channel' or 'fin'), got " + type(raw).__name__)
        return [self.input_term(item, f"inputs[{k}]", rate) for k, item in enumerate(raw)]

    def input_term(self, raw: Any, path: str, rate: float) -> InputTerm:
        d = self.mapping(raw, path)
        signal = self.choice(d, "signal", path, SIGNALS)
        self.reject_unknown(d, _TARGET_KEYS | _SIGNAL_KEYS[signal], path)
        has_ch, has_fin = "channel" in d, "fin" in d
        if has_ch == has_fin:
            raise self.err(path, "needs exactly one target: 'channel: pitch|yaw|roll' (the "
                                 "paper's U_theta, U_psi, U_phi) or 'fin: 1|2|3|4'")
        if has_ch:
            target = self.choice(d, "channel", path, tuple(CHANNELS))
            pattern = tuple(float(x) for x in CHANNELS[target][0])
        else:
            fin = d["fin"]
            if fin not in (1, 2, 3, 4) or isinstance(fin, bool):
                raise self.err(self.join(path, "fin"), f"is {fin!r}; allowed: 1, 2, 3, 4")
            target = f"fin{fin}"
            pattern = _FIN_PATTERNS[target]
        kw: dict[str, Any] = {"signal": signal, "target": target, "pattern": pattern}
        if signal == "table":
            kw.update(self.table(d, path))
            return InputTerm(**kw)
        kw["amplitude"] = self.quantity(d, "amplitude", path, "angle", required=True)
        kw["start"] = self.quantity(d, "start", path, "time", check="nonneg", default=0.0)
        if signal == "step":
            stop = self.quantity(d, "stop", path, "time", default=None)
            if stop is not None and stop <= kw["start"]:
                raise self.err(self.join(path, "stop"), f"({stop:g} s) must come after "
                                                        f"'start' ({kw['start']:g} s)")
            kw["stop"] = stop
        elif signal == "doublet":
            kw["width"] = self.quantity(d, "width", path, "time", check="positive",
                                        required=True)
        elif signal in ("ramp", "chirp"):
            kw["duration"] = self.quantity(d, "duration", path, "time", check="positive",
                                           required=True)
        if signal == "chirp":
            kw["f0"] = self.quantity(d, "f0", path, "frequency", check="positive",
                                     required=True)
            kw["f1"] = self.quantity(d, "f1", path, "frequency", check="positive",
                                     required=True)
            kw["sweep"] = self.choice(d, "sweep", path, SWEEPS, default="logarithmic")
            nyq = rate / 2
            for k in ("f0", "f1"):
                if kw[k] >= nyq:
                    raise self.err(self.join(path, k), f"{kw[k]:g} Hz must be below half the "
                                                       f"sample rate ({nyq:g} Hz); lower it or "
                                                       "raise 'sample_rate'")
        return InputTerm(**kw)

    def table(self, d: dict, path: str) -> dict:
        where = self.join(path, "file")
        fname = d.get("file")
        if not isinstance(fname, str) or not fname:
            raise self.err(where, "must name a CSV file (relative to the scenario file) with "
                                  "a header row holding 't_s' and a value column")
        unit = d.get("unit")
        if unit not in UNITS["angle"]:
            raise self.err(self.join(path, "unit"),
                           f"is {unit!r}; give the unit of the table's values: "
                           f"{', '.join(UNITS['angle'])}")
        interp = self.choice(d, "interpolation", path, INTERPOLATIONS, default="linear")
        fpath = Path(fname) if Path(fname).is_absolute() else self.base_dir / fname
        if not fpath.is_file():
            raise self.err(where, f"names {fpath}, which does not exist")
        with fpath.open(newline="") as fh:
            rows = [r for r in csv.reader(fh)]
        rows = [r for r in rows if r and not (len(r) == 1 and not r[0].strip())]
        if len(rows) < 2:
            raise self.err(where, f"({fpath}) needs a header row and at least one data row")
        header = [h.strip() for h in rows[0]]
        if "t_s" not in header:
            raise self.err(where, f"({fpath}) has no 't_s' column (time in seconds); header "
                                  f"is {header}")
        others = [h for h in header if h != "t_s"]
        col = d.get("column")
        if col is None:
            if len(others) != 1:
                raise self.err(self.join(path, "column"),
                               f"is missing and {fpath.name} has {len(others)} value columns "
                               f"({', '.join(others)}); name the one to use")
            col = others[0]
        elif col not in others:
            raise self.err(self.join(path, "column"),
                           f"is {col!r}, not a column of {fpath.name}; choose one of "
                           f"{', '.join(others)}")
        it, iy = header.index("t_s"), header.index(col)
        ts, ys = [], []
        for line, row in enumerate(rows[1:], start=2):
            if len(row) != len(header):
                raise self.err(where, f"({fpath.name}) line {line} has {len(row)} fields, the "
                                      f"header {len(header)}: fill the gap or remove the row")
            for idx, name, out in ((it, "t_s", ts), (iy, col, ys)):
                cell = row[idx].strip()
                try:
                    x = float(cell)
                except ValueError:
                    x = math.nan
                if not cell or not math.isfinite(x):
                    raise self.err(where, f"({fpath.name}) line {line}, column '{name}': "
                                          f"{cell!r} is not a number; fill the gap")
                out.append(x)
            if len(ts) > 1 and ts[-1] <= ts[-2]:
                raise self.err(where, f"({fpath.name}) line {line}: t_s = {ts[-1]:g} does not "
                                      f"increase (previous {ts[-2]:g}); sort the table by time "
                                      "and remove duplicate times")
        factor = UNITS["angle"][unit]
        return {"table_t": tuple(ts), "table_y": tuple(y * factor for y in ys),
                "interpolation": interp, "file": str(fpath)}

    # --- wind -----------------------------------------------------------------------
    def wind(self, raw: Any, preset_speed: float) -> Wind:
        path = "wind"
        d = self.mapping(raw, path)
        self.reject_unknown(d, ("speed", "constant", "steps", "gusts", "turbulence", "note"),
                            path)
        speed = self.quantity(d, "speed", path, "speed", check="positive",
                              default=preset_speed)
        const = self.quantity(d, "constant", path, "speed", size=3,
                              default=(0.0, 0.0, 0.0))
        steps, gusts = [], []
        for k, item in enumerate(self.list_of(d, "steps", path)):
            p = f"{path}.steps[{k}]"
            s = self.mapping(item, p)
            self.reject_unknown(s, ("time", "change", "note"), p)
            steps.append(WindStep(
                time=self.quantity(s, "time", p, "time", check="nonneg", required=True),
                change=self.quantity(s, "change", p, "speed", size=3, required=True)))
        for k, item in enumerate(self.list_of(d, "gusts", path)):
            p = f"{path}.gusts[{k}]"
            g = self.mapping(item, p)
            self.reject_unknown(g, ("start", "duration", "peak", "note"), p)
            gusts.append(Gust(
                start=self.quantity(g, "start", p, "time", check="nonneg", required=True),
                duration=self.quantity(g, "duration", p, "time", check="positive",
                                       required=True),
                peak=self.quantity(g, "peak", p, "speed", size=3, required=True)))
        turb = None
        if d.get("turbulence") is not None:
            p = f"{path}.turbulence"
            t = self.mapping(d["turbulence"], p)
            self.reject_unknown(t, ("intensity", "length_scale", "note"), p)
            turb = Turbulence(
                intensity=self.quantity(t, "intensity", p, "speed", check="nonneg", size=3,
                                        broadcast=True, required=True),
                length_scale=self.quantity(t, "length_scale", p, "length", check="positive",
                                           required=True))
        return Wind(speed=speed, constant=const, steps=tuple(steps), gusts=tuple(gusts),
                    turbulence=turb)

    def list_of(self, d: dict, key: str, path: str) -> list:
        val = d.get(key, [])
        if val is None:
            return []
        if not isinstance(val, list):
            raise self.err(self.join(path, key), f"must be a list, got {type(val).__name__}")
        return val

    # --- initial state --------------------------------------------------------------
    def initial(self, raw: Any, p: Params, config: str) -> InitialState:
        path = "initial_state"
        d = self.mapping(raw, path)
        self.reject_unknown(d, ("euler", "euler_rates", "fins", "note"), path)
        euler = self.quantity(d, "euler", path, "angle", size=3, default=(0.0, 0.0, 0.0))
        rates = self.quantity(d, "euler_rates", path, "rate", size=3, default=(0.0, 0.0, 0.0))
        fins = self.quantity(d, "fins", path, "angle", size=4, default=(0.0,) * 4)
        if config == "rig":
            g, s = p.gimbal, p.servo
            for idx, lim, axis in ((1, g.pitch_limit, "pitch"), (2, g.yaw_limit, "yaw")):
                if abs(euler[idx]) > lim:
                    raise self.err(f"{path}.euler", f"{axis} {math.degrees(euler[idx]):g} deg is "
                                                    f"beyond the rig's travel limit "
                                                    f"{math.degrees(lim):g} deg")
            if any(abs(f) > s.deflection_range for f in fins):
                raise self.err(f"{path}.fins", f"exceeds the servo range "
                                               f"{math.degrees(s.deflection_range):g} deg")
        return InitialState(euler=euler, euler_rates=rates, fins=fins)


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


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
