"""Units: the one table of unit spellings and their factors to SI, and the one parser of
the ``{value: ..., unit: ...}`` leaves that presets, scenarios, controller, sweep and task
files are written in.

Every unit belongs to a dimension (``angle``, ``time``, ...); a key of a file accepts
the units of its dimension, and the parser multiplies the value by the unit's factor, so
that everything past the file edge is SI (radians, seconds, metres). The messages of the
parser name the file, the key path and the units the key accepts (they are those of
`finrocket_sim.core.key_reader.KeyReader`, which checks a leaf's keys and its unit).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

from finrocket_sim.core.errors import UserError
from finrocket_sim.core.key_reader import REQUIRED, KeyReader, inside, span_text

__all__ = ["UNITS", "dimension_of", "is_number", "parse_quantities", "parse_quantity",
           "read_unit", "to_si", "units_of"]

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


def read_unit(node: Mapping, dimension: str, *, source: str | None, key: str,
              error: type[UserError] = UserError, units: Sequence[str] | None = None,
              default: Any = REQUIRED, hint: str | None = None) -> tuple[str, float]:
    """(spelling, factor to SI) of the ``unit`` key of the mapping at `key` (a leaf, a
    table, a distribution).

    units: the spellings the key accepts (default: every unit of `dimension`); default:
    the spelling an absent ``unit`` stands for (default: it must be given); hint: what the
    spellings are, for the message (default: ``units of <dimension>`` when they are all
    of the dimension's).
    """
    accepted = units_of(dimension) if units is None else tuple(units)
    if hint is None:
        hint = f"units of {dimension}" if accepted == units_of(dimension) else ""
    unit = KeyReader(source, error).choice(node, "unit", accepted, at=key, default=default,
                                           hint=hint)
    return unit, to_si(unit)


def _unpack(leaf: Any, dimension: str, *, source: str, key: str, error: type[UserError],
            tags: Mapping[str, Sequence[str]], units: Sequence[str] | None,
            comment_keys: Sequence[str]) -> tuple[Any, str, float]:
    """Check a leaf's shape, keys, unit and tags; return (raw value, unit, factor to SI)."""
    reader = KeyReader(source, error)
    accepted = units_of(dimension) if units is None else tuple(units)
    if not isinstance(leaf, dict) or "value" not in leaf:
        tag_text = "".join(f", {t}: {'|'.join(c)}" for t, c in tags.items())
        raise reader.err(key, f"must be a mapping {{value: ..., unit: "
                              f"{'|'.join(accepted)}{tag_text}}}, got {leaf!r}")
    reader.reject_unknown(leaf, ("value", "unit", *tags, *comment_keys), key)
    unit, factor = read_unit(leaf, dimension, source=source, key=key, error=error,
                             units=units)
    for tag, choices in tags.items():
        reader.choice(leaf, tag, choices, at=key)
    return leaf["value"], unit, factor


def _range(check: str, lo: float | None, hi: float | None) -> tuple:
    """(lo, hi, lo_open, hi_open) [SI] of a check narrowed by the bounds lo, hi."""
    if check == "positive" and (lo is None or lo <= 0):
        return 0.0, hi, True, False
    if check == "nonneg" and (lo is None or lo < 0):
        return 0.0, hi, False, False
    if check == "negative" and (hi is None or hi >= 0):
        return lo, 0.0, False, True
    if check == "unit_interval":
        return max(0.0, lo or 0.0), min(1.0, 1.0 if hi is None else hi), False, False
    return lo, hi, False, False


def _checked(x: float, unit: str, factor: float, check: str, reason: str, *, source: str,
             key: str, error: type[UserError], lo: float | None = None,
             hi: float | None = None) -> float:
    si = float(x) * factor
    why = f" ({reason})" if reason else ""
    if lo is None and hi is None:
        if not _satisfies(si, check):
            raise KeyReader(source, error).err(key, f"is {float(x):g} {unit}; it must be "
                                                    f"{CHECKS[check]}{why}")
        return si
    a, b, a_open, b_open = _range(check, lo, hi)
    if not (_satisfies(si, check) and inside(si, a, b, lo_open=a_open, hi_open=b_open)):
        # the range in the file's unit, each closed end written so that it passes when
        # typed back
        span = span_text(a, b, lo_open=a_open, hi_open=b_open, unit=unit, scale=factor)
        raise KeyReader(source, error).err(key, f"is {float(x):g} {unit}; it must be"
                                                f"{span}{why}")
    return si


def parse_quantity(leaf: Any, dimension: str, *, source: str, key: str, check: str = "any",
                   reason: str = "", lo: float | None = None, hi: float | None = None,
                   error: type[UserError] = UserError,
                   tags: Mapping[str, Sequence[str]] | None = None,
                   units: Sequence[str] | None = None,
                   comment_keys: Sequence[str] = ("note",)) -> float:
    """One number in SI from a ``{value: x, unit: u}`` leaf of `dimension`.

    source: the file (for the message); key: the leaf's key path (``fins.area``);
    check: a name of `CHECKS` the SI value must satisfy (reason: why, for the message);
    lo, hi: inclusive bounds of the SI value besides the check (None: none; the message
    then states the whole range in the file's unit);
    tags: further required keys of the leaf and the values each allows
    (``{"source": ("paper", ...)}``); units: the spellings the leaf may use (default:
    every unit of `dimension`); comment_keys: keys the leaf may hold as free text;
    error: the error kind to raise.
    """
    tags = tags or {}
    value, unit, factor = _unpack(leaf, dimension, source=source, key=key, error=error,
                                  tags=tags, units=units, comment_keys=comment_keys)
    if not is_number(value):
        raise KeyReader(source, error).err(f"{key}.value", f"must be a finite number, got "
                                                           f"{value!r}")
    return _checked(value, unit, factor, check, reason, source=source, key=key, error=error,
                    lo=lo, hi=hi)


def parse_quantities(leaf: Any, dimension: str, *, source: str, key: str,
                     size: int | None = None, broadcast: bool = False, check: str = "any",
                     reason: str = "", lo: float | None = None, hi: float | None = None,
                     error: type[UserError] = UserError,
                     tags: Mapping[str, Sequence[str]] | None = None,
                     units: Sequence[str] | None = None,
                     comment_keys: Sequence[str] = ("note",)) -> tuple[float, ...]:
    """A tuple of numbers in SI from a ``{value: [x, ...], unit: u}`` leaf.

    size: the number of values required (None: any number); broadcast: one number stands
    for `size` equal ones. The other arguments as in `parse_quantity`.
    """
    tags = tags or {}
    value, unit, factor = _unpack(leaf, dimension, source=source, key=key, error=error,
                                  tags=tags, units=units, comment_keys=comment_keys)
    if broadcast and size is not None and is_number(value):
        value = [value] * size
    if (not isinstance(value, list) or (size is not None and len(value) != size)
            or not all(is_number(x) for x in value)):
        count = f"{size} " if size is not None else ""
        extra = " (or one number for all)" if broadcast else ""
        raise KeyReader(source, error).err(f"{key}.value", f"must be a list of {count}finite "
                                                           f"numbers{extra}, got {value!r}")
    return tuple(_checked(x, unit, factor, check, reason, source=source, key=f"{key}[{i}]",
                          error=error, lo=lo, hi=hi) for i, x in enumerate(value))
