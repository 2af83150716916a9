"""Rig log format ``finrocket-rig-log 1``: writer and validating reader.

A rig log is a UTF-8 CSV file with a metadata header::

    # format: finrocket-rig-log 1
    # rig_id: tunnel-A
    # air_speed_m_s: 20.0
    # sample_rate_hz: 200.0
    # software_version: finrocket-sim 0.1.0
    # synthetic: false
    # units: t_s=s, delta1_cmd_deg=deg, ..., p_deg_s=deg/s, ...
    # notes: first line of free text
    # notes: second line
    t_s,delta1_cmd_deg,delta2_cmd_deg,...
    0.0,1.5,-1.5,...

Rules (the reader enforces all of them):

* Line 1 is exactly ``# format: finrocket-rig-log 1``.  Then ``# key: value``
  metadata lines, then one header row, then data rows.  Blank lines are
  ignored anywhere; ``#`` lines after the header row are errors.
* Required metadata: ``rig_id`` (text), ``air_speed_m_s`` (0..400 m/s),
  ``sample_rate_hz`` (> 0 .. 1e6 Hz, *nominal*: sample times may be uneven,
  only ``t_s`` is authoritative), ``software_version`` (text), ``synthetic``
  (``true``/``false``: true for emulator/simulator generated data), ``units``
  (``column=unit`` for every column, comma separated).  Optional: ``notes``
  (repeatable; lines are joined with newlines) and any other lower-case
  ``key`` (kept as a string).
* Columns: required ``t_s``, ``delta1_cmd_deg``..``delta4_cmd_deg``,
  ``phi_deg``, ``theta_deg``, ``psi_deg``, ``p_deg_s``, ``q_deg_s``,
  ``r_deg_s``; optional ``delta1_meas_deg``..``delta4_meas_deg``, ``seq``,
  ``flags``; model outputs ``<prefix>_<base>`` where base is an attitude, rate
  or fin column (e.g. ``linear_theta_deg``, ``nonlinear_q_deg_s``), with the
  base column's unit and range; and any other column whose unit is declared
  (finite values only, no range check).  Names: ``[A-Za-z0-9_]``, unique.
* Values are plain decimal numbers (no quoting, no ``_`` separators).  Every
  value must be finite.  Ranges (inclusive):

  ======================================  =======  ===========================
  column                                  unit     allowed
  ======================================  =======  ===========================
  ``t_s``                                 s        0 .. 1e6, strictly increasing
  ``deltaN_cmd_deg``, ``deltaN_meas_deg``  deg      -90 .. 90
  ``phi_deg``, ``theta_deg``, ``psi_deg``  deg      -360 .. 360
  ``p_deg_s``, ``q_deg_s``, ``r_deg_s``    deg/s    -5000 .. 5000
  ``seq``                                 1        integer 0 .. 2**53
  ``flags``                               1        integer 0 .. 2**32-1
  ======================================  =======  ===========================

  Uneven sample spacing is allowed (a real-time loop jitters); gaps are not
  an error.

Crash safety: the header is written and flushed when the writer is created
and every row is flushed as it is written (optionally ``os.fsync``-ed), so
after a crash every completed row is on disk and the file reads back.  A
power loss can still leave a half-written last line; ``read_rig_log(...,
allow_truncated_tail=True)`` drops such a line (only the last line, and only
if it has no newline).

Every validation failure raises :class:`RigLogError` naming the file, the
line number, the column and what is allowed.  Uses numpy and stdlib only.
"""

from __future__ import annotations

import errno
import math
import os
import re
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from finrocket_sim.core.errors import UserError

__all__ = [
    "FORMAT_NAME",
    "FORMAT_VERSION",
    "REQUIRED_COLUMNS",
    "OPTIONAL_COLUMNS",
    "MODEL_BASE_COLUMNS",
    "INTEGER_COLUMNS",
    "COLUMN_UNITS",
    "COLUMN_LIMITS",
    "RigLogError",
    "RigLogWriter",
    "read_rig_log",
    "rig_log_columns",
    "column_spec",
]

FORMAT_NAME = "finrocket-rig-log"
FORMAT_VERSION = 1
_FORMAT_LINE = f"# format: {FORMAT_NAME} {FORMAT_VERSION}"

_FIN_CMD = tuple(f"delta{i}_cmd_deg" for i in range(1, 5))
_FIN_MEAS = tuple(f"delta{i}_meas_deg" for i in range(1, 5))
_ATT = ("phi_deg", "theta_deg", "psi_deg")
_RATES = ("p_deg_s", "q_deg_s", "r_deg_s")

REQUIRED_COLUMNS: tuple[str, ...] = ("t_s", *_FIN_CMD, *_ATT, *_RATES)
"""Columns every rig log has: time, commanded fins, IMU attitude and rates."""

OPTIONAL_COLUMNS: tuple[str, ...] = (*_FIN_MEAS, "seq", "flags")
"""Known optional columns: measured fins, frame sequence number, status flags."""

MODEL_BASE_COLUMNS: tuple[str, ...] = (*_ATT, *_RATES, *_FIN_CMD, *_FIN_MEAS)
"""Columns a model output column ``<prefix>_<base>`` may mirror."""

INTEGER_COLUMNS: frozenset[str] = frozenset({"seq", "flags"})
"""Columns whose values must be integers (returned as int64 arrays)."""

COLUMN_UNITS: dict[str, str] = {
    "t_s": "s",
    **{c: "deg" for c in (*_FIN_CMD, *_FIN_MEAS, *_ATT)},
    **{c: "deg/s" for c in _RATES},
    "seq": "1",
    "flags": "1",
}
"""Required unit of each known column (``1`` = dimensionless)."""

COLUMN_LIMITS: dict[str, tuple[float, float]] = {
    "t_s": (0.0, 1e6),
    **{c: (-90.0, 90.0) for c in (*_FIN_CMD, *_FIN_MEAS)},
    **{c: (-360.0, 360.0) for c in _ATT},
    **{c: (-5000.0, 5000.0) for c in _RATES},
    "seq": (0.0, float(2**53)),
    "flags": (0.0, float(2**32 - 1)),
}
"""Inclusive (min, max) of each known column, in its unit."""

_META_LIMITS = {"air_speed_m_s": (0.0, 400.0), "sample_rate_hz": (0.0, 1e6)}
_REQUIRED_META = (
    "rig_id",
    "air_speed_m_s",
    "sample_rate_hz",
    "software_version",
    "synthetic",
    "units",
)
_NAME_RE = re.compile(r"[A-Za-z0-9_]+\Z")
_KEY_RE = re.compile(r"[a-z][a-z0-9_]*\Z")
_MODEL_RE = re.compile(
    r"([a-z][a-z0-9_]*)_(" + "|".join(re.escape(b) for b in MODEL_BASE_COLUMNS) + r")\Z"
)
_NUM_RE = re.compile(r"\s*[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?\s*\Z")


class RigLogError(UserError, ValueError):
    """Invalid rig log (content, not I/O).

    Attributes:
        path: The file.
        line: 1-based line number, or None if not tied to a line.
        column: Column or metadata key concerned, or None.
    """

    def __init__(
        self, path: str | os.PathLike, line: int | None, column: str | None, message: str
    ) -> None:
        self.path = str(path)
        self.line = line
        self.column = column
        where = self.path
        if line is not None:
            where += f", line {line}"
        if column is not None:
            where += f", column '{column}'"
        super().__init__(f"{where}: {message}")


def column_spec(name: str) -> tuple[str | None, tuple[float, float] | None]:
    """Required unit and inclusive range of a column.

    Args:
        name: Column name.

    Returns:
        (unit, (min, max)) for known and model columns; (None, None) for other
        columns (any declared unit, any finite value).
    """
    if name in COLUMN_UNITS:
        return COLUMN_UNITS[name], COLUMN_LIMITS[name]
    m = _MODEL_RE.match(name)
    if m:
        base = m.group(2)
        return COLUMN_UNITS[base], COLUMN_LIMITS[base]
    return None, None


def rig_log_columns(
    *,
    measured_fins: bool = False,
    seq: bool = False,
    flags: bool = False,
    model_prefixes: Sequence[str] = (),
) -> list[str]:
    """Standard column list, in canonical order.

    Args:
        measured_fins: Add ``delta1_meas_deg``..``delta4_meas_deg``.
        seq: Add ``seq``.
        flags: Add ``flags``.
        model_prefixes: For each prefix ``p`` add ``p_phi_deg`` .. ``p_r_deg_s``
            (attitude and rates).

    Returns:
        Column names.
    """
    cols = list(REQUIRED_COLUMNS)
    if measured_fins:
        cols += _FIN_MEAS
    if seq:
        cols.append("seq")
    if flags:
        cols.append("flags")
    for p in model_prefixes:
        cols += [f"{p}_{b}" for b in (*_ATT, *_RATES)]
    return cols


def _allowed(name: str) -> str:
    """Human description of a column's allowed values."""
    _, lim = column_spec(name)
    if name in INTEGER_COLUMNS:
        return f"an integer in [{lim[0]:.0f}, {lim[1]:.0f}]"
    if lim is None:
        return "a finite decimal number"
    return f"a finite number in [{lim[0]:g}, {lim[1]:g}] {column_spec(name)[0]}"


def _check_columns(path: Any, line: int | None, columns: Sequence[str]) -> None:
    seen: set[str] = set()
    for c in columns:
        if not isinstance(c, str) or not _NAME_RE.match(c):
            raise RigLogError(
                path, line, str(c), "bad column name; allowed characters: A-Z a-z 0-9 _"
            )
        if c in seen:
            raise RigLogError(path, line, c, "duplicate column; allowed: unique names")
        seen.add(c)
    missing = [c for c in REQUIRED_COLUMNS if c not in seen]
    if missing:
        raise RigLogError(
            path,
            line,
            missing[0],
            f"required column missing (missing: {', '.join(missing)}); "
            f"allowed: any columns that include all of {', '.join(REQUIRED_COLUMNS)}",
        )


def _check_units(
    path: Any, line: int | None, columns: Sequence[str], units: Mapping[str, str]
) -> None:
    for c in columns:
        want, _ = column_spec(c)
        got = units.get(c)
        if got is None or got == "":
            hint = f"'{want}'" if want else "any non-empty unit"
            raise RigLogError(path, line, c, f"no unit declared in 'units'; allowed: {hint}")
        if want is not None and got != want:
            raise RigLogError(path, line, c, f"unit '{got}' is not allowed; allowed: '{want}'")
    extra = [k for k in units if k not in columns]
    if extra:
        raise RigLogError(path, line, extra[0], "unit declared for a column the file does not have")


def _check_value(path: Any, line: int | None, col: str, v: float) -> None:
    """Range/finiteness/integrality check of one value."""
    _, lim = column_spec(col)
    bad = not math.isfinite(v)
    if not bad and lim is not None:
        bad = not (lim[0] <= v <= lim[1])
    if not bad and col in INTEGER_COLUMNS:
        bad = not float(v).is_integer()
    if bad:
        raise RigLogError(path, line, col, f"value {v!r} not allowed; allowed: {_allowed(col)}")


def _default_software_version() -> str:
    try:
        from importlib.metadata import PackageNotFoundError, version

        try:
            return f"finrocket-sim {version('finrocket-sim')}"
        except PackageNotFoundError:
            return "finrocket-sim (not installed)"
    except ImportError:  # pragma: no cover
        return "unknown"


def _fmt(col: str, v: Any) -> str:
    if col in INTEGER_COLUMNS:
        return str(int(v))
    return repr(float(v))


class RigLogWriter:
    """Streaming writer for a rig log; a context manager.

    The header is written and flushed in the constructor.  Each row is
    validated (same rules as the reader, so a log always reads back) and then
    written and flushed immediately; an invalid row raises
    :class:`RigLogError` and writes nothing.

    Args:
        path: File to create.
        meta: Metadata.  Required keys: ``rig_id`` (str), ``air_speed_m_s``
            (m/s), ``sample_rate_hz`` (nominal, Hz), ``synthetic`` (bool).
            Optional: ``software_version`` (default: the installed
            finrocket-sim version), ``notes`` (str, may span lines),
            ``units`` (dict: unit of each *extra* column; known columns get
            their fixed unit automatically), and any other lower-case key with
            a single-line value.
        columns: Column names in file order; must include REQUIRED_COLUMNS.
        overwrite: Replace an existing file.  Without it an existing file is
            never touched (``FileExistsError``); the check and the creation are
            one atomic ``open(..., "x")``.
        fsync: ``os.fsync`` after every row (survives power loss, not just a
            process crash; costs milliseconds per row on real disks).

    Raises:
        FileExistsError: ``path`` exists and ``overwrite`` is False.
        RigLogError: Bad columns or metadata (``line`` is None).
    """

    def __init__(
        self,
        path: str | os.PathLike,
        meta: Mapping[str, Any],
        columns: Sequence[str],
        *,
        overwrite: bool = False,
        fsync: bool = False,
    ) -> None:
        self.path = Path(path)
        self.columns: tuple[str, ...] = tuple(columns)
        self.fsync = fsync
        self.rows_written = 0
        self._last_t: float | None = None
        self._file = None
        _check_columns(self.path, None, self.columns)
        header = self._header_lines(meta)
        try:
            self._file = open(self.path, "w" if overwrite else "x", encoding="utf-8", newline="\n")
        except FileExistsError:
            raise FileExistsError(
                errno.EEXIST,
                "rig log already exists; refusing to overwrite it (pass overwrite=True)",
                str(self.path),
            ) from None
        try:
            self._file.write("".join(line + "\n" for line in header))
            self._file.write(",".join(self.columns) + "\n")
            self._sync()
        except BaseException:
            self._file.close()
            raise
        self._line = len(header) + 1  # line number of the last line written

    def _header_lines(self, meta: Mapping[str, Any]) -> list[str]:
        p = self.path
        for key in ("rig_id", "air_speed_m_s", "sample_rate_hz", "synthetic"):
            if key not in meta:
                raise RigLogError(
                    p,
                    None,
                    key,
                    "required metadata key missing; allowed: a meta dict with "
                    "rig_id, air_speed_m_s, sample_rate_hz, synthetic",
                )
        synthetic = meta["synthetic"]
        if not isinstance(synthetic, bool | np.bool_):
            raise RigLogError(p, None, "synthetic", f"must be a bool, got {synthetic!r}")
        lines = [_FORMAT_LINE]

        def text(key: str, value: Any) -> str:
            s = str(value)
            if "\n" in s or "\r" in s or s != s.strip() or not s:
                raise RigLogError(
                    p, None, key, f"value {s!r} not allowed; allowed: non-empty single-line text"
                )
            return s

        def number(key: str, value: Any) -> str:
            try:
                v = float(value)
            except (TypeError, ValueError):
                v = math.nan
            lo, hi = _META_LIMITS[key]
            ok = math.isfinite(v) and lo <= v <= hi and (key != "sample_rate_hz" or v > 0)
            if not ok:
                op = "<" if key == "sample_rate_hz" else "<="
                raise RigLogError(
                    p, None, key, f"value {value!r} not allowed; allowed: {lo:g} {op} x <= {hi:g}"
                )
            return repr(v)

        lines.append(f"# rig_id: {text('rig_id', meta['rig_id'])}")
        lines.append(f"# air_speed_m_s: {number('air_speed_m_s', meta['air_speed_m_s'])}")
        lines.append(f"# sample_rate_hz: {number('sample_rate_hz', meta['sample_rate_hz'])}")
        sw = meta.get("software_version") or _default_software_version()
        lines.append(f"# software_version: {text('software_version', sw)}")
        lines.append(f"# synthetic: {'true' if synthetic else 'false'}")

        user_units = dict(meta.get("units") or {})
        for c in user_units:
            if c not in self.columns:
                raise RigLogError(p, None, str(c), "unit given for a column not in `columns`")
        units: dict[str, str] = {}
        for c in self.columns:
            want, _ = column_spec(c)
            given = user_units.get(c)
            if want is not None:
                if given is not None and str(given) != want:
                    raise RigLogError(
                        p, None, c, f"unit '{given}' is not allowed; allowed: '{want}'"
                    )
                units[c] = want
                continue
            if given is None or not re.fullmatch(r"[^,=\s]+", str(given)):
                raise RigLogError(
                    p,
                    None,
                    c,
                    f"extra column needs its unit in meta['units'] (got {given!r}); "
                    "allowed: non-empty, no ',', '=' or spaces",
                )
            units[c] = str(given)
        lines.append("# units: " + ", ".join(f"{c}={u}" for c, u in units.items()))

        reserved = {"format", "notes", "units", *_REQUIRED_META}
        for key, value in meta.items():
            if key in reserved:
                continue
            if not isinstance(key, str) or not _KEY_RE.match(key):
                raise RigLogError(p, None, str(key), "bad metadata key; allowed: [a-z][a-z0-9_]*")
            lines.append(f"# {key}: {text(key, value)}")
        notes = meta.get("notes")
        if notes:
            for n in str(notes).splitlines():
                lines.append(f"# notes: {n}".rstrip())
        return lines

    @property
    def closed(self) -> bool:
        """True once closed."""
        return self._file is None or self._file.closed

    def _sync(self) -> None:
        assert self._file is not None
        self._file.flush()
        if self.fsync:
            os.fsync(self._file.fileno())

    def write_row(self, row: Mapping[str, Any] | Sequence[Any]) -> None:
        """Validate, write and flush one data row.

        Args:
            row: Either a mapping with exactly the writer's columns as keys, or a
                sequence of values in column order.  Units as in the header.

        Raises:
            RigLogError: Wrong keys/length, a value out of range or not finite,
                a non-integer ``seq``/``flags``, or ``t_s`` not increasing.
                Nothing is written in that case.
            ValueError: The writer is closed.
        """
        if self.closed:
            raise ValueError(f"{self.path}: RigLogWriter is closed")
        line = self._line + 1
        if isinstance(row, Mapping):
            missing = [c for c in self.columns if c not in row]
            extra = [k for k in row if k not in self.columns]
            if missing or extra:
                col = (missing or extra)[0]
                raise RigLogError(
                    self.path,
                    line,
                    str(col),
                    f"row keys must be exactly the columns (missing: {missing}, unknown: {extra})",
                )
            values = [row[c] for c in self.columns]
        else:
            values = list(row)
            if len(values) != len(self.columns):
                raise RigLogError(
                    self.path,
                    line,
                    None,
                    f"row has {len(values)} values; allowed: exactly {len(self.columns)} "
                    f"({', '.join(self.columns)})",
                )
        fields = []
        for c, v in zip(self.columns, values, strict=True):
            try:
                fv = float(v)
            except (TypeError, ValueError):
                raise RigLogError(
                    self.path, line, c, f"value {v!r} is not a number; allowed: {_allowed(c)}"
                ) from None
            _check_value(self.path, line, c, fv)
            fields.append(_fmt(c, fv))
        t = float(values[self.columns.index("t_s")])
        if self._last_t is not None and not t > self._last_t:
            raise RigLogError(
                self.path,
                line,
                "t_s",
                f"time {t!r} s is not after the previous row's {self._last_t!r} s; "
                "allowed: strictly increasing times",
            )
        assert self._file is not None
        self._file.write(",".join(fields) + "\n")
        self._sync()
        self._last_t = t
        self._line = line
        self.rows_written += 1

    def close(self) -> None:
        """Flush and close.  Idempotent."""
        if self._file is not None and not self._file.closed:
            try:
                self._sync()
            finally:
                self._file.close()

    def __enter__(self) -> RigLogWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _parse_meta(path: Path, lines: list[tuple[int, str]]) -> dict[str, Any]:
    meta: dict[str, Any] = {}
    seen: set[str] = set()
    notes: list[str] = []
    units_line = None
    for lineno, text in lines:
        m = re.match(r"#\s?([A-Za-z0-9_]+):\s?(.*)\Z", text)
        if not m:
            raise RigLogError(
                path, lineno, None, f"bad metadata line {text!r}; allowed: '# key: value'"
            )
        key, value = m.group(1), m.group(2).rstrip()
        if key == "notes":
            notes.append(value)
            continue
        if key in seen:
            raise RigLogError(path, lineno, key, "duplicate metadata key; allowed once")
        seen.add(key)
        if key == "format":
            continue
        if key in ("air_speed_m_s", "sample_rate_hz"):
            lo, hi = _META_LIMITS[key]
            v = float(value) if _NUM_RE.match(value) else math.nan
            if not (math.isfinite(v) and lo <= v <= hi and (key != "sample_rate_hz" or v > 0)):
                op = "<" if key == "sample_rate_hz" else "<="
                raise RigLogError(
                    path,
                    lineno,
                    key,
                    f"value {value!r} not allowed; allowed: a number {lo:g} {op} x <= {hi:g}",
                )
            meta[key] = v
        elif key == "synthetic":
            if value not in ("true", "false"):
                raise RigLogError(
                    path, lineno, key, f"value {value!r} not allowed; allowed: 'true' or 'false'"
                )
            meta[key] = value == "true"
        elif key == "units":
            units: dict[str, str] = {}
            for item in value.split(","):
                c, eq, u = item.strip().partition("=")
                if not eq or not c or not u.strip():
                    raise RigLogError(
                        path,
                        lineno,
                        "units",
                        f"bad entry {item.strip()!r}; allowed: 'column=unit, ...'",
                    )
                if c in units:
                    raise RigLogError(path, lineno, c, "unit declared twice")
                units[c] = u.strip()
            meta[key] = units
            units_line = lineno
        else:
            if not value:
                raise RigLogError(path, lineno, key, "empty value; allowed: non-empty text")
            meta[key] = value
    last = lines[-1][0] if lines else 1
    for key in _REQUIRED_META:
        if key not in meta:
            raise RigLogError(
                path,
                last,
                key,
                "required metadata key missing; allowed: a header with all of "
                f"{', '.join(_REQUIRED_META)} before the header row",
            )
    meta["notes"] = "\n".join(notes)
    meta["_units_line"] = units_line
    return meta


_NONFINITE = {"nan", "+nan", "-nan", "inf", "+inf", "-inf", "infinity", "+infinity", "-infinity"}


def _parse_row(
    path: Path, lineno: int, text: str, columns: Sequence[str], is_tail: bool
) -> RigLogError | None:
    """Check one data line's structure and number syntax; return the error or None.

    Non-finite spellings (``nan``, ``inf``) are syntax errors too: the format
    never contains them.
    """
    hint = (
        "; the last line has no newline - cut off by a crash? "
        "(read_rig_log(..., allow_truncated_tail=True) drops it)"
        if is_tail
        else ""
    )
    if text.startswith("#"):
        return RigLogError(
            path, lineno, None, "comment after the header row; allowed only before it"
        )
    fields = text.split(",")
    if len(fields) != len(columns):
        return RigLogError(
            path,
            lineno,
            None,
            f"{len(fields)} values; allowed: exactly {len(columns)} comma-separated values "
            f"({', '.join(columns)}){hint}",
        )
    for col, field in zip(columns, fields, strict=True):
        if _NUM_RE.match(field):
            continue
        f = field.strip()
        if f.lower() in _NONFINITE:
            what = f"non-finite value {f!r}"
        else:
            what = f"cannot parse {f!r} as a number"
        return RigLogError(path, lineno, col, f"{what}; allowed: {_allowed(col)}{hint}")
    return None


def read_rig_log(
    path: str | os.PathLike, *, allow_truncated_tail: bool = False
) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Read and validate a rig log.

    Args:
        path: The CSV file.
        allow_truncated_tail: Drop the last line if it has no trailing newline
            (the writer ends every row with one, so such a line is a row cut
            off by a crash or power loss - even if it happens to parse).  By
            default such a line is kept if valid and an error otherwise.

    Returns:
        (data, meta).  ``data`` maps each column to a 1-D array of its values
        (float64; int64 for ``seq`` and ``flags``), in file order, possibly of
        length 0.  ``meta`` has ``format`` (``"finrocket-rig-log"``),
        ``format_version`` (int), ``rig_id`` (str), ``air_speed_m_s`` (float,
        m/s), ``sample_rate_hz`` (float, Hz, nominal), ``software_version``
        (str), ``synthetic`` (bool), ``units`` (dict column -> unit),
        ``notes`` (str, "" if none), ``columns`` (list, file order) and any
        extra keys as strings.

    Raises:
        RigLogError: Any format violation; the message names the file, line,
            column and what is allowed.
        OSError: The file cannot be read.
    """
    path = Path(path)
    with open(path, "rb") as f:
        raw_lines = f.read().split(b"\n")
    # split() leaves "" after a final newline; a non-empty last piece has none.
    tail_unterminated = raw_lines[-1] != b""
    if not tail_unterminated:
        raw_lines.pop()
    lines: list[tuple[int, str]] = []
    for i, raw in enumerate(raw_lines, start=1):
        try:
            text = raw.decode("utf-8").rstrip("\r")
        except UnicodeDecodeError as exc:
            raise RigLogError(path, i, None, f"not valid UTF-8 ({exc.reason})") from None
        lines.append((i, text))

    if not lines or lines[0][1].strip() != _FORMAT_LINE:
        got = lines[0][1] if lines else "<empty file>"
        m = re.match(r"#\s*format:\s*(\S+)\s+(\S+)", got)
        if m and m.group(1) == FORMAT_NAME:
            msg = f"unsupported format version {m.group(2)!r}; allowed: {FORMAT_VERSION}"
        else:
            msg = f"first line is {got!r}; allowed: {_FORMAT_LINE!r}"
        raise RigLogError(path, 1, "format", msg)

    idx = 0
    meta_lines: list[tuple[int, str]] = []
    while idx < len(lines) and (lines[idx][1].startswith("#") or not lines[idx][1].strip()):
        if lines[idx][1].strip():
            meta_lines.append(lines[idx])
        idx += 1
    meta = _parse_meta(path, meta_lines)
    units_line = meta.pop("_units_line")
    meta = {"format": FORMAT_NAME, "format_version": FORMAT_VERSION, **meta}
    if idx >= len(lines):
        raise RigLogError(
            path, lines[-1][0], None, "no header row; allowed: a line of comma-separated names"
        )
    header_no, header = lines[idx]
    columns = [c.strip() for c in header.split(",")]
    _check_columns(path, header_no, columns)
    _check_units(path, units_line, columns, meta["units"])
    meta["columns"] = list(columns)
    ncol = len(columns)

    rows: list[list[float]] = []
    row_lines: list[int] = []
    last_no = lines[-1][0]
    # A structural/parse error stops parsing; it is raised after the range checks
    # of the rows before it, so the error reported is always the earliest line.
    pending: RigLogError | None = None
    for lineno, text in lines[idx + 1 :]:
        if not text.strip():
            continue
        is_tail = tail_unterminated and lineno == last_no
        if is_tail and allow_truncated_tail:
            break  # the writer ends every row with a newline: this one is incomplete
        pending = _parse_row(path, lineno, text, columns, is_tail)
        if pending is None:
            rows.append([float(f) for f in text.split(",")])
            row_lines.append(lineno)
            continue
        break

    arr = np.asarray(rows, dtype=np.float64).reshape(len(rows), ncol)
    # Vectorised checks; report the earliest offending line.
    first_bad: tuple[int, int] | None = None  # (row index, column index)
    for j, col in enumerate(columns):
        v = arr[:, j]
        _, lim = column_spec(col)
        bad = ~np.isfinite(v)
        if lim is not None:
            bad |= (v < lim[0]) | (v > lim[1])
        if col in INTEGER_COLUMNS:
            bad |= v != np.round(v)
        hits = np.flatnonzero(bad)
        if hits.size and (first_bad is None or hits[0] < first_bad[0]):
            first_bad = (int(hits[0]), j)
    t = arr[:, columns.index("t_s")]
    nonincr = np.flatnonzero(np.diff(t) <= 0)
    if nonincr.size and (first_bad is None or nonincr[0] + 1 < first_bad[0]):
        k = int(nonincr[0]) + 1
        raise RigLogError(
            path,
            row_lines[k],
            "t_s",
            f"time {t[k]!r} s is not after {t[k - 1]!r} s on line {row_lines[k - 1]}; "
            "allowed: strictly increasing times (uneven spacing is fine)",
        )
    if first_bad is not None:
        i, j = first_bad
        col = columns[j]
        raise RigLogError(
            path, row_lines[i], col, f"value {arr[i, j]!r} not allowed; allowed: {_allowed(col)}"
        )
    if pending is not None:
        raise pending

    data: dict[str, np.ndarray] = {}
    for j, col in enumerate(columns):
        v = arr[:, j].copy()
        data[col] = v.astype(np.int64) if col in INTEGER_COLUMNS else v
    return data, meta
