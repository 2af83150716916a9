"""The one reader of the YAML files the project reads (presets, scenarios, and the like).

Stricter than ``yaml.safe_load``, so that a mistake in a file is an error and not a
silently different value:

- a key given twice in one mapping is an error (PyYAML keeps the last one);
- numbers, booleans and nulls resolve as YAML 1.2 writes them: ``1e9`` and ``-1e-3`` are
  floats (YAML 1.1 wants a dot), ``010`` is ten (not octal eight), ``1:30`` is a string
  (not the sexagesimal 90), and only ``true``/``false`` are booleans (not ``yes``/``no``);
- anchors and aliases (``&a`` / ``*a``) are refused: a file spells out its values, and a
  nest of aliases cannot expand into an exponentially large document;
- reading is guarded: a missing path, a directory, a file over `MAX_BYTES`, an empty file,
  bytes that are not UTF-8 text, binary data, or nesting deeper than `MAX_DEPTH` each give
  a one-line `UserError` naming the file, in time bounded by the size limit.

`KeyReader` reads the keys of a parsed document: a mapping with its allowed keys, a choice,
a boolean, a whole number in a range, and a period that must be a whole number of physics
steps (or of another period). The ``{value, unit}`` quantities are read by
`finrocket_sim.core.units`, with the same messages. Every mistake is one line of the
caller's error kind: ``<file>: '<key path>' <what is wrong>; <the fix>``, or, for a key
the schema does not know, ``<file>: unknown key '<key path>'; allowed here: <keys>``.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import yaml
from yaml.composer import ComposerError
from yaml.constructor import ConstructorError

from finrocket_sim.core.errors import UserError

__all__ = ["MAX_BYTES", "MAX_DEPTH", "REQUIRED", "WHOLE_TOLERANCE", "KeyReader", "StrictLoader",
           "decode_text", "parse_yaml", "read_bytes", "read_yaml"]

#: largest file read [bytes]: far above any preset or scenario (a few kB), and small enough
#: that the pure-Python parser gets through it in seconds (about 4 s for 1 MB of mappings)
MAX_BYTES = 1_000_000
#: deepest nesting of mappings and sequences (a preset needs 4)
MAX_DEPTH = 64

_BOOL = ("tag:yaml.org,2002:bool", re.compile(r"^(?:true|True|TRUE|false|False|FALSE)$"),
         "tTfF")
_INT = ("tag:yaml.org,2002:int", re.compile(r"^(?:[-+]?[0-9]+|0o[0-7]+|0x[0-9a-fA-F]+)$"),
        "-+0123456789")
_FLOAT = ("tag:yaml.org,2002:float",
          re.compile(r"""^(?:[-+]?(?:\.[0-9]+|[0-9]+(?:\.[0-9]*)?)(?:[eE][-+]?[0-9]+)?
                        |[-+]?\.(?:inf|Inf|INF)
                        |\.(?:nan|NaN|NAN))$""", re.X),
          "-+.0123456789")
# characters no text file holds (tab, line feed and carriage return are text)
_CONTROL = re.compile(r"[\x00-\x08\x0b\x0c\x0e-\x1f\x7f]")
_REPLACED = {_BOOL[0], _INT[0], _FLOAT[0]}


class StrictLoader(yaml.SafeLoader):
    """SafeLoader with YAML 1.2 scalars, no duplicate keys, no aliases, bounded depth."""

    # YAML 1.1's bool/int/float resolvers out, YAML 1.2 core schema's in (ints before
    # floats, so that "10" stays an int)
    yaml_implicit_resolvers = {
        ch: [(tag, rx) for tag, rx in resolvers if tag not in _REPLACED]
        for ch, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()
    }

    def __init__(self, stream):
        super().__init__(stream)
        self._depth = 0

    def compose_node(self, parent, index):
        event = self.peek_event()
        if isinstance(event, yaml.AliasEvent) or event.anchor is not None:
            raise ComposerError(None, None, "anchors and aliases (&name, *name) are not "
                                            "allowed: write each value out", event.start_mark)
        self._depth += 1
        try:
            if self._depth > MAX_DEPTH:
                raise ComposerError(None, None, f"nested deeper than {MAX_DEPTH} levels",
                                    event.start_mark)
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1

    def construct_mapping(self, node, deep=False):
        if isinstance(node, yaml.MappingNode):
            seen: dict[Any, Any] = {}
            for key_node, _ in node.value:
                if key_node.tag == "tag:yaml.org,2002:merge":
                    raise ConstructorError(None, None, "merge keys (<<) are not allowed: "
                                                       "write each key out", key_node.start_mark)
                key = self.construct_object(key_node, deep=True)
                try:
                    first = seen.get(key)
                except TypeError:
                    continue  # unhashable: the base class reports it
                if first is not None:
                    raise ConstructorError(
                        None, None, f"key {key!r} is given twice (first on line "
                                    f"{first.line + 1}); keep one", key_node.start_mark)
                seen[key] = key_node.start_mark
        return super().construct_mapping(node, deep=deep)

    def construct_yaml_int(self, node):
        text = self.construct_scalar(node)
        sign, digits = (-1, text[1:]) if text[0] == "-" else (1, text.lstrip("+"))
        base = {"0o": 8, "0x": 16}.get(digits[:2], 10)
        try:
            return sign * int(digits[2:] if base != 10 else digits, base)
        except ValueError:  # more digits than Python converts (int_max_str_digits)
            raise ConstructorError(None, None, f"integer with {len(digits)} digits is too "
                                               "long", node.start_mark) from None


for _tag, _rx, _first in (_BOOL, _INT, _FLOAT):
    StrictLoader.add_implicit_resolver(_tag, _rx, list(_first))
StrictLoader.add_constructor("tag:yaml.org,2002:int", StrictLoader.construct_yaml_int)


def _one_line(exc: yaml.YAMLError) -> str:
    """A PyYAML error as one line: what is wrong and where."""
    if isinstance(exc, yaml.MarkedYAMLError):
        what = ": ".join(x for x in (exc.context, exc.problem) if x) or "syntax error"
        mark = exc.problem_mark or exc.context_mark
        where = f" (line {mark.line + 1}, column {mark.column + 1})" if mark else ""
        return f"{what}{where}"
    return " ".join(str(exc).split())


def parse_yaml(text: str, *, source: str = "<string>", error: type[UserError] = UserError) -> Any:
    """The document in `text` (see the module docstring); source names it in messages."""
    binary = _CONTROL.search(text)
    if binary:
        raise error(f"{source}: holds binary data (control character "
                    f"0x{ord(binary.group()):02x} at character {binary.start()}), not YAML text")
    if not text.strip():
        raise error(f"{source}: is empty; expected a YAML document")
    loader = StrictLoader(text)
    try:
        doc = loader.get_single_data()
    except yaml.YAMLError as exc:
        raise error(f"{source}: not valid YAML: {_one_line(exc)}") from None
    except RecursionError:  # belt and braces: MAX_DEPTH stops nesting long before this
        raise error(f"{source}: not valid YAML: nested too deeply") from None
    finally:
        loader.dispose()
    if doc is None:
        raise error(f"{source}: holds no value (only comments or null); expected a YAML "
                    "document")
    return doc


def read_bytes(path: str | Path, *, what: str = "YAML file",
               error: type[UserError] = UserError) -> bytes:
    """The bytes of one file, refused (one line naming it) when it is missing, a directory,
    unreadable or larger than `MAX_BYTES`; what: what the file is, for the messages."""
    path = Path(path)
    if path.is_dir():
        raise error(f"{path}: is a directory, not a {what}")
    if not path.is_file():
        raise error(f"{path}: no such {what}")
    try:
        with path.open("rb") as fh:
            data = fh.read(MAX_BYTES + 1)
    except OSError as exc:
        raise error(f"{path}: cannot be read ({exc.strerror or exc})") from None
    if len(data) > MAX_BYTES:
        raise error(f"{path}: is larger than {MAX_BYTES // 1000} kB; a {what} is a few kB "
                    "of text")
    return data


def decode_text(data: bytes, *, source: str, error: type[UserError] = UserError) -> str:
    """A file's bytes as UTF-8 text (a byte-order mark dropped), or one line saying where
    the first byte that is not UTF-8 sits."""
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise error(f"{source}: is not UTF-8 text (byte 0x{data[exc.start]:02x} at offset "
                    f"{exc.start}); save it as UTF-8") from None


def read_yaml(path: str | Path, *, what: str = "YAML file",
              error: type[UserError] = UserError) -> Any:
    """Read and parse one YAML file; every problem is one line naming the file.

    what: what the file is, for the messages (``no such preset file``); error: the error
    kind to raise (a `UserError`).
    """
    text = decode_text(read_bytes(path, what=what, error=error), source=str(path), error=error)
    return parse_yaml(text, source=str(path), error=error)


# ---------------------------------------------------------------------------------------
# the keys of a document
# ---------------------------------------------------------------------------------------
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
                hi: int | None = None, default: Any = REQUIRED) -> int:
        """``node[key]``, a whole number in lo .. hi (None: no bound on that side)."""
        where = self.join(at, key)
        span = ("" if lo is None and hi is None else f" >= {lo}" if hi is None else
                f" <= {hi}" if lo is None else f" from {lo} to {hi}")
        if key not in node:
            if default is REQUIRED:
                raise self.err(where, f"is missing; give a whole number{span}")
            return default
        value = node[key]
        if (isinstance(value, bool) or not isinstance(value, int)
                or (lo is not None and value < lo) or (hi is not None and value > hi)):
            raise self.err(where, f"is {_quoted(value)}; it must be a whole number{span}")
        return value

    def whole_steps(self, period: float, step: float, *, key: str,
                    step_name: str = "physics step", unit: str = "s", rate: bool = False,
                    at_least: int = 1, fix: str | None = None) -> int:
        """period / step [s / s] as a whole number n >= at_least, or an error saying what
        to change.

        The period of `key` must be a whole number of steps (of the physics or of another
        period, `step_name`); unit: ``s`` or ``ms``, how the message shows the periods;
        rate: the key gives a rate (1 / period), and the message speaks of rates; fix: what
        to change, for the message (default: the nearest period, or rate, that fits).
        """
        n = period / step
        whole = max(at_least, round(n))
        if round(n) >= at_least and abs(n - round(n)) <= WHOLE_TOLERANCE * max(n, 1.0):
            return int(round(n))
        f = _UNITS_SHOWN[unit]
        step_text = f"{step / f:.6g} {unit}"
        if rate:
            what = f"{1 / period:.6g} Hz: its period {period / f:.6g} {unit}"
            fix = fix or (f"choose a rate whose period is a multiple of {step_text}, e.g. "
                          f"{1 / (max(1, whole) * step):.6g} Hz")
        else:
            what = f"{period / f:.6g} {unit}"
            fix = fix or f"give a multiple of {step_text}, e.g. {whole * step / f:.6g} {unit}"
        raise self.err(key, f"{what} is not a whole multiple of the {step_name} "
                            f"({step_text}); {fix}")
