"""The keys of a parsed document (a preset, scenario, controller, sweep or task file):
one reader, so each rule and its message live in one place.

`KeyReader` reads a mapping with its allowed keys, a choice, a boolean, a whole number in a
range, a plain number in a range, a matrix of bounded numbers, a list of distinct names or
indices, and a period that must be a whole number of physics steps (or of another period).
The ``{value, unit}`` quantities are read by `finrocket_sim.core.units`, with the same
messages. Every mistake is one line of the caller's error kind: ``<file>: '<key path>'
<what is wrong>; <the fix>``, or, for a key the schema does not know, ``<file>: unknown key
'<key path>'; allowed here: <keys>``. A value a message suggests is written with the digits
it needs to pass the same check when typed back (`shortest_text`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import Any

from finrocket_sim.core.errors import UserError

__all__ = ["REQUIRED", "WHOLE_TOLERANCE", "KeyReader", "inside", "shortest_text", "span_text"]


class _Required:
    def __repr__(self) -> str:
        return "REQUIRED"


#: the default of a key that must be given
REQUIRED: Any = _Required()

#: relative tolerance of the whole-multiple check: decimal periods are not exact in binary
#: (0.3 / 0.1 is 2.9999999999999996), and no period a file writes is off by this much
WHOLE_TOLERANCE = 1e-9

_UNITS_SHOWN = {"s": 1.0, "ms": 1e-3}  # how a period may be shown in a message


def _quoted(value: Any) -> str:
    """A value as a message quotes it: its repr, cut short to keep the line short."""
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _shown(value: Any) -> str:
    """A value of the wrong kind as a message quotes it: its type and repr."""
    return f"{type(value).__name__} {_quoted(value)}"


def _same(a: Any, b: Any) -> bool:
    """Equal and of one type: ``true`` is no 1 and ``1.0`` no 1 to a reader."""
    return type(a) is type(b) and a == b


def _listed(names: Iterable[Any]) -> str:
    return ", ".join(sorted(map(str, names)))


class KeyReader:
    """Reads the keys of one parsed document (a preset, scenario, controller, sweep or task
    file); every mistake is one line of `error`: ``<source>: '<key path>' <what is wrong>;
    <the fix>``.

    source: the file, for the messages; None where the values are options rather than
    the keys of a file (``load(time_limit=...)``): a message then names the option alone.
    Key paths join with dots and list indices (``inputs[0].amplitude``; `join`). A reader
    given `default` returns it for an absent key; without one, an absent key is an error.
    """

    def __init__(self, source: str | None, error: type[UserError] = UserError):
        self.source = source
        self.error = error

    @staticmethod
    def join(path: str, key: str | int) -> str:
        """The key path of `key` inside the node at `path` (an int: a list index)."""
        if isinstance(key, int):
            return f"{path}[{key}]"
        return f"{path}.{key}" if path else key

    def err(self, key: str, problem: str) -> UserError:
        """The error for the key at path `key`: ``<source>: '<key>' <problem>``."""
        if self.source is None:
            return self.error(f"{key} {problem}" if key else problem)
        return self.error(f"{self.source}: '{key}' {problem}" if key else
                          f"{self.source}: {problem}")

    def document(self, raw: Any, kind: str, allowed: Iterable[str] | None = None) -> dict:
        """The top of a document: a mapping of `allowed` keys (None: keys checked later)."""
        if not isinstance(raw, dict):
            keys = f" of keys ({_listed(allowed)})" if allowed is not None else ""
            raise self.err("", f"a {kind} is a mapping{keys}, got {_shown(raw)}")
        if allowed is not None:
            self.reject_unknown(raw, allowed, "")
        return raw

    def mapping(self, node: Any, key: str, allowed: Iterable[str] | None = None, *,
                null_is_empty: bool = False) -> dict:
        """The mapping at `key`, of `allowed` keys only (None: any keys).

        null_is_empty: a null (``wind:`` with nothing after it) reads as an empty mapping.
        """
        if node is None and null_is_empty:
            return {}
        if not isinstance(node, dict):
            keys = f" of {_listed(allowed)}" if allowed is not None else ""
            raise self.err(key, f"must be a mapping{keys}, got {_shown(node)}")
        if allowed is not None:
            self.reject_unknown(node, allowed, key)
        return node

    def reject_unknown(self, node: Mapping, allowed: Iterable[str], key: str) -> None:
        """The first key of `node` (at path `key`) that is not `allowed`, as an error that
        lists the allowed ones."""
        allowed = set(allowed)
        for k in node:
            if k not in allowed:
                where = self.join(key, str(k))
                prefix = f"{self.source}: " if self.source is not None else ""
                raise self.error(f"{prefix}unknown key '{where}'; allowed here: "
                                 f"{_listed(allowed)}")

    def choice(self, node: Mapping, key: str, choices: Iterable[Any], *, at: str = "",
               default: Any = REQUIRED, hint: str = "") -> Any:
        """``node[key]``, one of `choices` (in the order messages list them); at: the path
        of `node`; hint: what the choices are, for the message (``units of time``)."""
        where = self.join(at, key)
        choices = tuple(choices)
        listed = ", ".join(map(str, choices)) + (f" ({hint})" if hint else "")
        if key not in node:
            if default is REQUIRED:
                raise self.err(where, f"is missing; allowed: {listed}")
            return default
        value = node[key]
        if not any(_same(value, c) for c in choices):
            raise self.err(where, f"is {_quoted(value)}; allowed: {listed}")
        return value

    def boolean(self, node: Mapping, key: str, *, at: str = "",
                default: Any = REQUIRED) -> bool:
        """``node[key]``, ``true`` or ``false``."""
        where = self.join(at, key)
        if key not in node:
            if default is REQUIRED:
                raise self.err(where, "is missing; give true or false")
            return default
        value = node[key]
        if not isinstance(value, bool):
            raise self.err(where, f"is {_quoted(value)}; it must be true or false")
        return value

    def integer(self, node: Mapping, key: str, *, at: str = "", lo: int | None = None,
                hi: int | None = None, default: Any = REQUIRED, why: str = "") -> int:
        """``node[key]``, a whole number in lo .. hi (None: no bound on that side); why: the
        reason for the range, for the message."""
        where = self.join(at, key)
        span = ("" if lo is None and hi is None else f" >= {lo}" if hi is None else
                f" <= {hi}" if lo is None else f" from {lo} to {hi}")
        span += f" ({why})" if why else ""
        if key not in node:
            if default is REQUIRED:
                raise self.err(where, f"is missing; give a whole number{span}")
            return default
        value = node[key]
        if (isinstance(value, bool) or not isinstance(value, int)
                or (lo is not None and value < lo) or (hi is not None and value > hi)):
            raise self.err(where, f"is {_quoted(value)}; it must be a whole number{span}")
        return value

    def number(self, node: Mapping, key: str, *, at: str = "", lo: float | None = None,
               hi: float | None = None, lo_open: bool = False, hi_open: bool = False,
               unit: str = "", why: str = "", default: Any = REQUIRED) -> float:
        """``node[key]``, a finite plain number (not a bool, not a string) in lo .. hi, as a
        float; lo_open / hi_open: that end is excluded; unit: how the message writes the
        range (the number is in it); why: the reason for the range, for the message."""
        where = self.join(at, key)
        span = span_text(lo, hi, lo_open=lo_open, hi_open=hi_open, unit=unit)
        if key not in node:
            if default is REQUIRED:
                raise self.err(where, f"is missing; give a number{span}")
            return default
        value = node[key]
        if not _finite(value) or not _inside(float(value), lo, hi, lo_open, hi_open):
            why_text = f" ({why})" if why else ""
            got = (_number_text(value) + (f" {unit}" if unit else "") if _finite(value)
                   else _quoted(value))
            raise self.err(where, f"is {got}; it must be a finite number{span}{why_text}")
        return float(value)

    def matrix(self, node: Mapping, key: str, *, at: str = "", max_abs: float,
               why: str = "", default: Any = REQUIRED) -> tuple[tuple[float, ...], ...]:
        """``node[key]``: a list of rows of equal length, each a list of finite numbers of
        magnitude <= max_abs (why: the reason for the bound, for the message), as a tuple
        of tuples of floats; ``[]`` is the empty matrix."""
        where = self.join(at, key)
        shape = "a list of rows, each a list of numbers ([[1, 0], [0, 1]])"
        if key not in node:
            if default is REQUIRED:
                raise self.err(where, f"is missing; give {shape}")
            return default
        rows = node[key]
        if not isinstance(rows, list) or not all(isinstance(r, list) for r in rows):
            raise self.err(where, f"is {_quoted(rows)}; it must be {shape}")
        widths = {len(r) for r in rows}
        if len(widths) > 1:
            raise self.err(where, f"has rows of {', '.join(map(str, sorted(widths)))} numbers;"
                                  " every row must have as many")
        why_text = f" ({why})" if why else ""
        for i, row in enumerate(rows):
            for j, x in enumerate(row):
                if not _finite(x) or abs(x) > max_abs:
                    raise self.err(f"{where}[{i}][{j}]",
                                   f"is {_quoted(x)}; every entry must be a finite number "
                                   f"from {-max_abs:g} to {max_abs:g}{why_text}")
        return tuple(tuple(float(x) for x in row) for row in rows)

    def names(self, node: Mapping, key: str, allowed: Sequence[str], *, at: str = "",
              default: Any = REQUIRED) -> tuple[str, ...]:
        """``node[key]``: a list of distinct names, each one of `allowed` (a name given twice
        would be one signal read twice, or one output written twice)."""
        where = self.join(at, key)
        listed = ", ".join(allowed)
        if key not in node:
            if default is REQUIRED:
                raise self.err(where, f"is missing; give a list of names from {listed}")
            return default
        value = node[key]
        if not isinstance(value, list):
            raise self.err(where, f"is {_quoted(value)}; it must be a list of names from "
                                  f"{listed}")
        for i, name in enumerate(value):
            if not isinstance(name, str) or name not in allowed:
                raise self.err(self.join(where, i), f"is {_quoted(name)}; allowed: {listed}")
            if name in value[:i]:
                raise self.err(self.join(where, i),
                               f"is {name!r} again (also at {where}[{value.index(name)}]); "
                               "give each name once")
        return tuple(value)

    def indices(self, node: Mapping, key: str, size: int, *, at: str = "",
                default: Any = REQUIRED) -> tuple[int, ...]:
        """``node[key]``: a list of distinct whole numbers from 0 to size - 1."""
        where = self.join(at, key)
        span = f"from 0 to {size - 1}" if size > 0 else "(there is nothing to index: give [])"
        if key not in node:
            if default is REQUIRED:
                raise self.err(where, f"is missing; give a list of whole numbers {span}")
            return default
        value = node[key]
        if not isinstance(value, list):
            raise self.err(where, f"is {_quoted(value)}; it must be a list of whole numbers "
                                  f"{span}")
        for i, k in enumerate(value):
            if isinstance(k, bool) or not isinstance(k, int) or not 0 <= k < size:
                raise self.err(self.join(where, i), f"is {_quoted(k)}; it must be a whole "
                                                    f"number {span}")
            if k in value[:i]:
                raise self.err(self.join(where, i), f"is {k} again; give each index once")
        return tuple(value)

    def whole_steps(self, period: float, step: float, *, key: str,
                    step_name: str = "physics step", unit: str = "s", rate: bool = False,
                    at_least: int = 1, fix: str | None = None) -> int:
        """period / step [s / s] as a whole number n >= at_least, or an error saying what
        to change.

        The period of `key` must be a whole number of steps (of the physics or of another
        period, `step_name`); unit: ``s`` or ``ms``, how the message shows the periods;
        rate: the key gives a rate (1 / period), and the message speaks of rates; fix: what
        to change, for the message (default: the nearest period, or rate, that fits, written
        with the digits it needs to pass this check when typed back).
        """
        if not (math.isfinite(step) and step > 0):
            raise ValueError(f"the {step_name} must be a finite time > 0, got {step!r}")
        f = _UNITS_SHOWN[unit]
        step_text = f"{step / f:.6g} {unit}"
        n = period / step if math.isfinite(period) and period >= 0 else math.nan
        if math.isfinite(n):
            if round(n) >= at_least and abs(n - round(n)) <= WHOLE_TOLERANCE * max(n, 1.0):
                return int(round(n))
            whole = max(at_least, round(n))
        else:  # a period that is no time: the nearest that fits is the shortest
            whole = max(at_least, 1)
        if fix is None:
            fit = (lambda x: self._fits(1 / x, step, whole)) if rate else (
                lambda x: self._fits(x * f, step, whole))
            shown = shortest_text(1 / (whole * step) if rate else whole * step / f, fit)
            fix = (f"choose a rate whose period is a multiple of {step_text}, e.g. {shown} Hz"
                   if rate else f"give a multiple of {step_text}, e.g. {shown} {unit}")
        what = (f"{1 / period:.6g} Hz: its period {period / f:.6g} {unit}" if rate
                else f"{period / f:.6g} {unit}")
        raise self.err(key, f"{what} is not a whole multiple of the {step_name} "
                            f"({step_text}); {fix}")

    @staticmethod
    def _fits(period: float, step: float, n: int) -> bool:
        """Whether `period` passes `whole_steps` as n steps, with a tenth of the tolerance
        to spare (a suggested value is no borderline case)."""
        m = period / step
        return math.isfinite(m) and abs(m - n) <= 0.1 * WHOLE_TOLERANCE * max(m, 1.0)


def shortest_text(x: float, accepted: Callable[[float], bool]) -> str:
    """`x` written with the fewest significant digits (6 at least) whose number is still
    `accepted`: a value a message suggests must pass the check it is suggested for when the
    user types it back (333.333 Hz is not 1 / 3 ms to a tolerance of 1e-9; 333.3333333 is).
    At each number of digits the nearest decimal is tried first, then its neighbours (the
    end of a range rounded inwards)."""
    if x == 0 or not math.isfinite(x):
        return f"{x:g}"
    exponent = math.floor(math.log10(abs(x)))
    for digits in range(6, 18):
        unit = 10.0 ** (exponent - digits + 1)
        near = round(x / unit)
        for k in (near, near + 1, near - 1):
            text = f"{k * unit:.{digits}g}"
            if accepted(float(text)):
                return text
    return repr(float(x))


def _number_text(x: float) -> str:
    """A number as a message writes it: short (``1e+09``) where that is exact, else all its
    digits."""
    short = f"{x:g}"
    return short if float(short) == x else repr(x)


def _finite(value: Any) -> bool:
    """A finite int or float that is not a bool (YAML's ``true`` is no number)."""
    return (isinstance(value, (int, float)) and not isinstance(value, bool)
            and math.isfinite(value))


def _inside(x: float, lo: float | None, hi: float | None, lo_open: bool, hi_open: bool) -> bool:
    return ((lo is None or (x > lo if lo_open else x >= lo))
            and (hi is None or (x < hi if hi_open else x <= hi)))


def span_text(lo: float | None, hi: float | None, *, lo_open: bool = False,
              hi_open: bool = False, unit: str = "", scale: float = 1.0) -> str:
    """A range as a message writes it: `` > 0``, `` from 0 to 10 s``, `` > 0 and <= 1 s``.

    lo, hi: the ends of the checked value (None: no end there); scale: the factor from the
    written unit to the checked one (the ends are shown as lo / scale, hi / scale). A closed
    end is written with the digits that keep it inside the range, so that the end a
    message names is accepted when typed back.
    """
    u = f" {unit}" if unit else ""

    def end(x: float, is_open: bool) -> str:
        shown = x / scale
        return f"{shown:g}" if is_open else shortest_text(
            shown, lambda v: _inside(v * scale, lo, hi, lo_open, hi_open))

    if lo is None and hi is None:
        return ""
    if hi is None:
        return f" {'>' if lo_open else '>='} {end(lo, lo_open)}{u}"
    if lo is None:
        return f" {'<' if hi_open else '<='} {end(hi, hi_open)}{u}"
    if not lo_open and not hi_open:
        return f" from {end(lo, False)} to {end(hi, False)}{u}"
    return (f" {'>' if lo_open else '>='} {end(lo, lo_open)} and "
            f"{'<' if hi_open else '<='} {end(hi, hi_open)}{u}")


def inside(x: float, lo: float | None, hi: float | None, *, lo_open: bool = False,
           hi_open: bool = False) -> bool:
    """Whether x lies in the range of `span_text` (None: no end there)."""
    return _inside(x, lo, hi, lo_open, hi_open)
