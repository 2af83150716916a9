"""Task files: each task's settings, reference, reward and randomisation ranges, in YAML.

Every physical value is a ``{value, unit}`` leaf, as in the presets (``note`` and
``source`` may accompany it). ``value`` is a number (fixed) or a list ``[low, high]``
(drawn uniformly per episode from the task's random state). Angles and times are
converted to SI here, at the edge. A mistake raises `TaskFileError` naming the file, the
key path and the fix.
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from finrocket_sim.core.errors import UserError
from finrocket_sim.core.key_reader import KeyReader
from finrocket_sim.core.units import parse_quantities, parse_quantity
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
#: the unit kinds whose values cannot be negative
_NONNEGATIVE = ("scale", "count", "speed", "length", "time")
#: the free-text keys a leaf may carry beside value and unit
_COMMENT_KEYS = ("note", "source")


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
    rd = KeyReader(src, TaskFileError)
    top = ("name", "description", "time_limit", "control_timestep", "initial", "randomise",
           "reference", "reward")
    rd.document(raw, "task file", top)
    for key in top:
        if key not in raw and key != "description":
            raise rd.err(key, f"is missing; a task file gives {', '.join(top)}")
    time_limit = _fixed(raw["time_limit"], "time", rd, "time_limit")
    control_dt = _fixed(raw["control_timestep"], "time", rd, "control_timestep")
    return TaskFile(
        name=str(raw["name"]), description=str(raw.get("description", "")).strip(),
        source=src, time_limit=time_limit, control_timestep=control_dt,
        initial=_section(raw, "initial", INITIAL_KEYS, rd),
        randomise=_section(raw, "randomise", RANDOMISE_KEYS, rd),
        reference=_section(raw, "reference", reference_keys, rd),
        reward=_section(raw, "reward", reward_keys, rd))


def _section(raw: dict, name: str, keys: dict[str, str], rd: KeyReader) -> dict:
    d = rd.mapping(raw[name], name, keys)
    out = {}
    for key, kind in keys.items():
        if key not in d:
            raise rd.err(f"{name}.{key}", "is missing; give it as {value, unit}")
        out[key] = _range(d[key], kind, rd, f"{name}.{key}")
    return out


def _leaf_options(kind: str, rd: KeyReader, path: str, check: str) -> dict:
    """The unit parser's options for a leaf of a unit kind (a count is in '-' only)."""
    return dict(source=rd.source, key=path, check=check, error=rd.error,
                units=("-",) if kind == "count" else None, comment_keys=_COMMENT_KEYS)


def _fixed(leaf: Any, kind: str, rd: KeyReader, path: str) -> float:
    return parse_quantity(leaf, _DIMENSION[kind], **_leaf_options(kind, rd, path, "positive"))


def _range(leaf: Any, kind: str, rd: KeyReader, path: str) -> Range:
    """A leaf whose value is a number or a list [low, high]."""
    check = "nonneg" if kind in _NONNEGATIVE else "any"
    options = _leaf_options(kind, rd, path, check)
    if isinstance(leaf, dict) and isinstance(leaf.get("value"), list):
        low, high = parse_quantities(leaf, _DIMENSION[kind], size=2, **options)
    else:
        low = high = parse_quantity(leaf, _DIMENSION[kind], **options)
    if low > high:
        raise rd.err(f"{path}.value", f"is {leaf['value']!r}; low must not exceed high")
    if kind == "count" and (low != int(low) or high != int(high)):
        raise rd.err(f"{path}.value", f"is {leaf['value']!r}; it must be whole numbers")
    return Range(low, high)
