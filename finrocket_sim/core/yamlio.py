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

The keys of a parsed document are read by `finrocket_sim.core.key_reader`.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import yaml
from yaml.composer import ComposerError
from yaml.constructor import ConstructorError

from finrocket_sim.core.errors import UserError

__all__ = ["MAX_BYTES", "MAX_DEPTH", "StrictLoader", "decode_text", "parse_yaml", "read_bytes",
           "read_yaml"]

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
