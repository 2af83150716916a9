"""Task files: each task's settings, reference, reward and randomisation ranges, in YAML.

Every physical value is a ``{value, unit}`` leaf, as in the presets (``note`` and
``source`` may accompany it). ``value`` is a number (fixed) or a list ``[low, high]``
(drawn uniformly per episode from the task's random state). Angles and times are
converted to SI here, at the edge. A mistake raises `TaskFileError` naming the file, the
key path and the fix.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from finrocket_sim.core.errors import UserError
from finrocket_sim.core.units import to_si, units_of
from finrocket_sim.core.yamlio import read_yaml

__all__ = ["RANDOMISE_KEYS", "Range", "TaskFile", "TaskFileError", "load_task_file",
           "task_file_path"]

#: unit kind of a key -> the dimension of the project's units table (core/units.py)
_DIMENSION = {"time": "time", "angle": "angle", "rate": "rate", "speed": "speed",
              "length": "length", "scale": "ratio", "count": "ratio"}

#: the randomisation every task file has: key -> unit kind (see docs/env.md)
RANDOMISE_KEYS: dict[str, str] = {
    "fin_lift_scale": "scale",
    "body_lift_scale": "scale",
    "drag_scale": "scale",
    "air_speed_scale": "scale",
    "friction_scale": "scale",
    "damping_scale": "scale",
    "servo_bandwidth_scale": "scale",
    "imu_noise_scale": "scale",
    "turbulence_intensity": "speed",
    "turbulence_length_scale": "length",
    "gust_count": "count",
    "gust_peak": "speed",
    "gust_duration": "time",
}
INITIAL_KEYS: dict[str, str] = {
    "roll": "angle", "pitch": "angle", "yaw": "angle",
    "roll_rate": "rate", "pitch_rate": "rate", "yaw_rate": "rate",
}
_LEAF_KEYS = {"value", "unit", "note", "source"}


class TaskFileError(UserError, ValueError):
    """A task file (or a load option) is malformed; the message names the key and the fix."""


@dataclass(frozen=True)
class Range:
    """A uniform range [low, high] in SI units (low == high: a fixed value)."""

    low: float
    high: float

    def draw(self, random: np.random.RandomState) -> float:
        """One draw; a fixed value consumes no random numbers."""
        if self.low == self.high:
            return self.low
        return float(random.uniform(self.low, self.high))

    def draw_int(self, random: np.random.RandomState) -> int:
        """An integer drawn uniformly from low..high inclusive."""
        if self.low == self.high:
            return int(self.low)
        return int(random.randint(int(self.low), int(self.high) + 1))


@dataclass(frozen=True)
class TaskFile:
    """A validated task file (SI units).

    time_limit, control_timestep [s]; initial / randomise / reference / reward: key ->
    `Range` (reference and reward keys are the task's own, see `finrocket_sim.envs.tasks`).
    """

    name: str
    description: str
    source: str
    time_limit: float
    control_timestep: float
    initial: dict
    randomise: dict
    reference: dict
    reward: dict


def task_file_path(name: str) -> Path:
    """Path of a shipped task file (``finrocket_sim/envs/<name>.yaml``)."""
    return Path(str(resources.files("finrocket_sim.envs") / f"{name}.yaml"))


def load_task_file(path: str | Path, *, reference_keys: dict[str, str],
                   reward_keys: dict[str, str]) -> TaskFile:
    """Read and validate a task file; reference_keys/reward_keys: key -> unit kind."""
    path = Path(path)
    src = str(path)
    raw = read_yaml(path, what="task file", error=TaskFileError)
    if not isinstance(raw, dict):
        raise TaskFileError(f"{src}: a task file is a mapping, got {type(raw).__name__}")
    top = {"name", "description", "time_limit", "control_timestep", "initial", "randomise",
           "reference", "reward"}
    _reject_unknown(raw, top, src, "")
    for key in top - {"description"}:
        if key not in raw:
            raise TaskFileError(f"{src}: missing key '{key}'")
    time_limit = _fixed(raw["time_limit"], "time", src, "time_limit")
    control_dt = _fixed(raw["control_timestep"], "time", src, "control_timestep")
    return TaskFile(
        name=str(raw["name"]), description=str(raw.get("description", "")).strip(),
        source=src, time_limit=time_limit, control_timestep=control_dt,
        initial=_section(raw, "initial", INITIAL_KEYS, src),
        randomise=_section(raw, "randomise", RANDOMISE_KEYS, src),
        reference=_section(raw, "reference", reference_keys, src),
        reward=_section(raw, "reward", reward_keys, src))


def _reject_unknown(d: dict, allowed, src: str, path: str) -> None:
    for k in d:
        if k not in allowed:
            where = f"{path}.{k}" if path else str(k)
            raise TaskFileError(f"{src}: unknown key '{where}'; allowed here: "
                                f"{', '.join(sorted(allowed))}")


def _section(raw: dict, name: str, keys: dict[str, str], src: str) -> dict:
    d = raw[name]
    if not isinstance(d, dict):
        raise TaskFileError(f"{src}: '{name}' must be a mapping of {{value, unit}} leaves")
    _reject_unknown(d, keys, src, name)
    out = {}
    for key, kind in keys.items():
        if key not in d:
            raise TaskFileError(f"{src}: missing key '{name}.{key}'")
        out[key] = _range(d[key], kind, src, f"{name}.{key}")
    return out


def _factor(leaf: Any, kind: str, src: str, path: str) -> tuple[Any, float]:
    if not isinstance(leaf, dict) or "value" not in leaf or "unit" not in leaf:
        raise TaskFileError(f"{src}: '{path}' must be a mapping {{value: ..., unit: ...}}")
    _reject_unknown(leaf, _LEAF_KEYS, src, path)
    units = ("-",) if kind == "count" else units_of(_DIMENSION[kind])
    if leaf["unit"] not in units:
        raise TaskFileError(f"{src}: '{path}.unit' is {leaf['unit']!r}; allowed: "
                            f"{', '.join(units)}")
    return leaf["value"], to_si(leaf["unit"])


def _number(v: Any, src: str, path: str) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise TaskFileError(f"{src}: '{path}.value' must be a finite number, got {v!r}")
    return float(v)


def _fixed(leaf: Any, kind: str, src: str, path: str) -> float:
    value, factor = _factor(leaf, kind, src, path)
    x = _number(value, src, path) * factor
    if x <= 0:
        raise TaskFileError(f"{src}: '{path}.value' must be > 0, got {value!r}")
    return x


def _range(leaf: Any, kind: str, src: str, path: str) -> Range:
    value, factor = _factor(leaf, kind, src, path)
    if isinstance(value, list):
        if len(value) != 2:
            raise TaskFileError(f"{src}: '{path}.value' must be a number or a list "
                                f"[low, high], got {len(value)} entries")
        low, high = (_number(v, src, path) for v in value)
    else:
        low = high = _number(value, src, path)
    if low > high:
        raise TaskFileError(f"{src}: '{path}.value' [{low:g}, {high:g}]: low must not "
                            "exceed high")
    if kind in ("scale", "count", "speed", "length", "time") and low < 0:
        raise TaskFileError(f"{src}: '{path}.value' must be >= 0, got {low:g}")
    if kind == "count" and (low != int(low) or high != int(high)):
        raise TaskFileError(f"{src}: '{path}.value' must be whole numbers")
    return Range(low * factor, high * factor)
