"""The rig log's schema: its columns, their units and ranges, and the metadata rules.

What a ``finrocket-rig-log 1`` file may contain (see :mod:`finrocket_sim.io.riglog` for
the format), and the checks the writer and the reader share.  Uses the standard library
only.
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Mapping, Sequence
from typing import Any

from finrocket_sim.core.columns import (
    LOG_ATTITUDE,
    LOG_FIN_COMMANDS,
    LOG_FIN_MEASURED,
    LOG_FLAGS,
    LOG_OPTIONAL,
    LOG_RATES,
    LOG_REQUIRED,
    LOG_SEQ,
    RIG_LOG_TABLE,
    TIME,
    model_column,
)
from finrocket_sim.core.errors import UserError

FORMAT_NAME = "finrocket-rig-log"
FORMAT_VERSION = 1
FORMAT_LINE = f"# format: {FORMAT_NAME} {FORMAT_VERSION}"
"""Line 1 of every rig log."""

# the names and units are the column table's (`finrocket_sim.core.columns`)
FIN_COMMAND_COLUMNS: tuple[str, ...] = LOG_FIN_COMMANDS
"""Commanded angles of fins 1..4 [deg]."""

FIN_MEASURED_COLUMNS: tuple[str, ...] = LOG_FIN_MEASURED
"""Measured angles of fins 1..4 [deg]."""

ATTITUDE_COLUMNS: tuple[str, ...] = LOG_ATTITUDE
"""IMU Euler angles roll, pitch, yaw [deg]."""

RATE_COLUMNS: tuple[str, ...] = LOG_RATES
"""IMU body rates p, q, r [deg/s]."""

FIN_LIMIT_DEG = 90.0
"""Largest |fin angle| a log holds [deg]."""

ATTITUDE_LIMIT_DEG = 360.0
"""Largest |Euler angle| a log holds [deg]."""

RATE_LIMIT_DEG_S = 5000.0
"""Largest |body rate| a log holds [deg/s]."""

REQUIRED_COLUMNS: tuple[str, ...] = LOG_REQUIRED
"""Columns every rig log has: time, commanded fins, IMU attitude and rates."""

OPTIONAL_COLUMNS: tuple[str, ...] = LOG_OPTIONAL
"""Known optional columns: measured fins, frame sequence number, status flags."""

MODEL_BASE_COLUMNS: tuple[str, ...] = (
    *ATTITUDE_COLUMNS,
    *RATE_COLUMNS,
    *FIN_COMMAND_COLUMNS,
    *FIN_MEASURED_COLUMNS,
)
"""Columns a model output column ``<prefix>_<base>`` may mirror."""

INTEGER_COLUMNS: frozenset[str] = frozenset({LOG_SEQ, LOG_FLAGS})
"""Columns whose values must be integers (returned as int64 arrays)."""

COLUMN_UNITS: dict[str, str] = {c.name: c.unit for c in RIG_LOG_TABLE.values()}
"""Required unit of each known column (``1`` = dimensionless)."""

COLUMN_LIMITS: dict[str, tuple[float, float]] = {
    TIME: (0.0, 1e6),
    **{c: (-FIN_LIMIT_DEG, FIN_LIMIT_DEG) for c in (*FIN_COMMAND_COLUMNS, *FIN_MEASURED_COLUMNS)},
    **{c: (-ATTITUDE_LIMIT_DEG, ATTITUDE_LIMIT_DEG) for c in ATTITUDE_COLUMNS},
    **{c: (-RATE_LIMIT_DEG_S, RATE_LIMIT_DEG_S) for c in RATE_COLUMNS},
    LOG_SEQ: (0.0, float(2**53)),
    LOG_FLAGS: (0.0, float(2**32 - 1)),
}
"""Inclusive (min, max) of each known column, in its unit."""

META_LIMITS: dict[str, tuple[float, float]] = {
    "air_speed_m_s": (0.0, 400.0),
    "sample_rate_hz": (0.0, 1e6),
}
"""Range of each numeric metadata value (``sample_rate_hz`` must also be > 0)."""

REQUIRED_META: tuple[str, ...] = (
    "rig_id",
    "air_speed_m_s",
    "sample_rate_hz",
    "software_version",
    "synthetic",
    "units",
)
"""Metadata keys every rig log's header has."""

METADATA_KEY_RE = re.compile(r"[a-z][a-z0-9_]*\Z")
"""What a metadata key may be."""

_NAME_RE = re.compile(r"[A-Za-z0-9_]+\Z")  # a column name
_MODEL_RE = re.compile(
    r"([a-z][a-z0-9_]*)_(" + "|".join(re.escape(b) for b in MODEL_BASE_COLUMNS) + r")\Z"
)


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


class RigLogWarning(UserWarning):
    """Something in a rig log was skipped on purpose (a row cut off by a crash)."""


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
        cols += FIN_MEASURED_COLUMNS
    if seq:
        cols.append(LOG_SEQ)
    if flags:
        cols.append(LOG_FLAGS)
    for p in model_prefixes:
        cols += [model_column(p, b) for b in (*ATTITUDE_COLUMNS, *RATE_COLUMNS)]
    return cols


def allowed_values(name: str) -> str:
    """Human description of a column's allowed values."""
    _, lim = column_spec(name)
    if name in INTEGER_COLUMNS:
        return f"an integer in [{lim[0]:.0f}, {lim[1]:.0f}]"
    if lim is None:
        return "a finite decimal number"
    return f"a finite number in [{lim[0]:g}, {lim[1]:g}] {column_spec(name)[0]}"


def check_columns(path: Any, line: int | None, columns: Sequence[str]) -> None:
    """Column names allowed, unique, and all of REQUIRED_COLUMNS present."""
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


def check_units(
    path: Any, line: int | None, columns: Sequence[str], units: Mapping[str, str]
) -> None:
    """Every column has its unit declared (the fixed one for known columns), and no other."""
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


def check_value(path: Any, line: int | None, col: str, v: float) -> None:
    """Range/finiteness/integrality check of one value."""
    _, lim = column_spec(col)
    bad = not math.isfinite(v)
    if not bad and lim is not None:
        bad = not (lim[0] <= v <= lim[1])
    if not bad and col in INTEGER_COLUMNS:
        bad = not float(v).is_integer()
    if bad:
        raise RigLogError(
            path, line, col, f"value {float(v)!r} not allowed; allowed: {allowed_values(col)}"
        )


def meta_number_ok(key: str, value: float) -> bool:
    """Whether a numeric metadata value (a key of META_LIMITS) is allowed."""
    lo, hi = META_LIMITS[key]
    return math.isfinite(value) and lo <= value <= hi and (key != "sample_rate_hz" or value > 0)


def meta_number_range(key: str) -> str:
    """The allowed range of a numeric metadata value, for messages: ``0 <= x <= 400``."""
    lo, hi = META_LIMITS[key]
    op = "<" if key == "sample_rate_hz" else "<="
    return f"{lo:g} {op} x <= {hi:g}"
