"""Units: the one table of unit spellings and their factors to SI, and the one parser of
the ``{value: ..., unit: ...}`` leaves that presets and scenarios are written in.

Every unit belongs to a dimension (``angle``, ``time``, ...); a key of a file accepts
the units of its dimension, and the parser multiplies the value by the unit's factor, so
that everything past the file edge is SI (radians, seconds, metres). The messages of the
parser name the file, the key path and the units the key accepts.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

from finrocket_sim.core.errors import UserError

__all__ = ["UNITS", "dimension_of", "is_number", "parse_quantities", "parse_quantity",
           "to_si", "units_of"]

_DEG = math.pi / 180.0

#: unit spelling -> (dimension, factor to the dimension's SI unit, the one with factor 1);
#: messages list a dimension's spellings in this order (degrees first, as people write them)
UNITS: dict[str, tuple[str, float]] = {
    "s": ("time", 1.0),
    "ms": ("time", 1e-3),
    "deg": ("angle", _DEG),
    "rad": ("angle", 1.0),
    "deg/s": ("rate", _DEG),
    "rad/s": ("rate", 1.0),
    "Hz": ("frequency", 1.0),
    "m": ("length", 1.0),
    "mm": ("length", 1e-3),
    "m^2": ("area", 1.0),
    "mm^2": ("area", 1e-6),
    "kg": ("mass", 1.0),
    "g": ("mass", 1e-3),
    "kg/m^3": ("density", 1.0),
    "m/s": ("speed", 1.0),
    "1/rad": ("per angle", 1.0),
    "1/deg": ("per angle", 1.0 / _DEG),
    "-": ("ratio", 1.0),
    "%": ("ratio", 0.01),
    "1/s": ("per time", 1.0),
    "s^2": ("time squared", 1.0),
    "rad s": ("angle time", 1.0),
    "deg s": ("angle time", _DEG),
    "N m": ("torque", 1.0),
    "N m s/rad": ("rotational damping", 1.0),
    "N m/rad": ("rotational stiffness", 1.0),
    "kg m^2": ("inertia", 1.0),
}

#: what a value must satisfy, and how a message says it
CHECKS: dict[str, str] = {
    "positive": "> 0",
    "nonneg": ">= 0",
    "negative": "< 0",
    "unit_interval": "between 0 and 1",
    "any": "",
}


def dimension_of(unit: str) -> str:
    """The dimension of a unit spelling (``deg`` -> ``angle``); KeyError if unknown."""
    return UNITS[unit][0]


def units_of(dimension: str) -> tuple[str, ...]:
    """The spellings a key of this dimension accepts, in the order messages list them."""
    names = [u for u, (dim, _) in UNITS.items() if dim == dimension]
    if not names:
        raise KeyError(f"no units of dimension {dimension!r}")
    return tuple(names)


def to_si(unit: str) -> float:
    """Factor that turns a value in `unit` into the dimension's SI unit (``ms`` -> 1e-3)."""
    return UNITS[unit][1]


def is_number(v: Any) -> bool:
    """A finite int or float that is not a bool (YAML's ``true`` is no number)."""
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _satisfies(x: float, check: str) -> bool:
    return {"positive": x > 0, "nonneg": x >= 0, "negative": x < 0,
            "unit_interval": 0 <= x <= 1, "any": True}[check]


def _unpack(leaf: Any, dimension: str, *, source: str, key: str, error: type[UserError],
            tags: Mapping[str, Sequence[str]]) -> tuple[Any, str, float]:
    """Check a leaf's shape, unit and tags; return (raw value, unit, factor to SI)."""
    allowed = units_of(dimension)
    if not isinstance(leaf, dict) or "value" not in leaf:
        tag_text = "".join(f", {t}: {'|'.join(c)}" for t, c in tags.items())
        raise error(f"{source}: '{key}' must be a mapping {{value: ..., unit: "
                    f"{'|'.join(allowed)}{tag_text}}}, got {leaf!r}")
    known = ("value", "unit", *tags, "note")
    for k in leaf:
        if k not in known:
            raise error(f"{source}: unknown key '{key}.{k}'; allowed here: "
                        f"{', '.join(sorted(known))}")
    unit = leaf.get("unit")
    if unit not in allowed:
        raise error(f"{source}: '{key}.unit' is {unit!r}; allowed: {', '.join(allowed)} "
                    f"(units of {dimension})")
    for tag, choices in tags.items():
        if leaf.get(tag) not in choices:
            raise error(f"{source}: '{key}.{tag}' is {leaf.get(tag)!r}; allowed: "
                        f"{', '.join(choices)}")
    return leaf["value"], unit, to_si(unit)


def _checked(x: float, unit: str, factor: float, check: str, reason: str, *, source: str,
             key: str, error: type[UserError]) -> float:
    si = float(x) * factor
    if not _satisfies(si, check):
        why = f" ({reason})" if reason else ""
        raise error(f"{source}: '{key}' is {float(x):g} {unit}; it must be {CHECKS[check]}{why}")
    return si


def parse_quantity(leaf: Any, dimension: str, *, source: str, key: str, check: str = "any",
                   reason: str = "", error: type[UserError] = UserError,
                   tags: Mapping[str, Sequence[str]] | None = None) -> float:
    """One number in SI from a ``{value: x, unit: u}`` leaf of `dimension`.

    source: the file (for the message); key: the leaf's key path (``fins.area``);
    check: a name of `CHECKS` the SI value must satisfy (reason: why, for the message);
    tags: further required keys of the leaf and the values each allows
    (``{"source": ("paper", ...)}``); error: the error kind to raise.
    """
    tags = tags or {}
    value, unit, factor = _unpack(leaf, dimension, source=source, key=key, error=error,
                                  tags=tags)
    if not is_number(value):
        raise error(f"{source}: '{key}.value' must be a finite number, got {value!r}")
    return _checked(value, unit, factor, check, reason, source=source, key=key, error=error)


def parse_quantities(leaf: Any, dimension: str, *, source: str, key: str,
                     size: int | None = None, broadcast: bool = False, check: str = "any",
                     reason: str = "", error: type[UserError] = UserError,
                     tags: Mapping[str, Sequence[str]] | None = None) -> tuple[float, ...]:
    """A tuple of numbers in SI from a ``{value: [x, ...], unit: u}`` leaf.

    size: the number of values required (None: any number); broadcast: one number stands
    for `size` equal ones. The other arguments as in `parse_quantity`.
    """
    tags = tags or {}
    value, unit, factor = _unpack(leaf, dimension, source=source, key=key, error=error,
                                  tags=tags)
    if broadcast and size is not None and is_number(value):
        value = [value] * size
    if (not isinstance(value, list) or (size is not None and len(value) != size)
            or not all(is_number(x) for x in value)):
        count = f"{size} " if size is not None else ""
        extra = " (or one number for all)" if broadcast else ""
        raise error(f"{source}: '{key}.value' must be a list of {count}finite numbers{extra}, "
                    f"got {value!r}")
    return tuple(_checked(x, unit, factor, check, reason, source=source, key=f"{key}[{i}]",
                          error=error) for i, x in enumerate(value))
