"""The rig log reader: parses a ``finrocket-rig-log 1`` file and enforces every rule.

See :mod:`finrocket_sim.io.riglog` for the format; the rules themselves are in
:mod:`finrocket_sim.io.riglog.schema`.  Errors name the file, the line, the column and
what is allowed, and always report the earliest offending line.

What the reader takes is bounded before it reads: a regular file (not a device such as
``/dev/zero``, a pipe or a folder) of at most `MAX_LOG_BYTES` bytes and `MAX_LOG_ROWS`
rows, whose times span at most `MAX_LOG_SPAN_S` (a replay steps the models through the
whole span, whatever the number of rows).

A window of a log (``read_rig_log(path, window=(t0, t1))``, seconds of its ``t_s``) is read
from a file of any size, a piece at a time, keeping only the rows inside it: the bounds
apply to the rows kept, the memory is the window's. Every line up to the first row after
the window is checked as in a whole log; the rest of the file is not read.
"""

from __future__ import annotations

import io
import math
import os
import re
import stat
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from finrocket_sim.core.columns import TIME
from finrocket_sim.io.riglog.schema import (
    FORMAT_LINE,
    FORMAT_NAME,
    FORMAT_VERSION,
    INTEGER_COLUMNS,
    META_LIMITS,
    REQUIRED_META,
    RigLogError,
    RigLogWarning,
    allowed_values,
    check_columns,
    check_units,
    column_spec,
    meta_number_ok,
    meta_number_range,
)

#: largest rig log read [bytes]. Reading holds the file's bytes and its columns (8 bytes a
#: value): about 2.5 times a log's size for rows of the rig's 16 columns in 9 significant
#: digits (about 110 bytes; measured, docs/reliability.md), less for the writer's rows of
#: full doubles (about 240 bytes), at most about 5 times for rows of one-digit values (2
#: bytes a value), so 32 MiB stays under 200 MB. The writer's log of the rig's 16 columns
#: at 100 Hz fills it in about 25 minutes, at 1 kHz in 2.5. A window of a larger log keeps
#: at most this much text's rows, and holds only their columns and a piece of the text
MAX_LOG_BYTES = 32 * 2**20
#: most data rows of a rig log: 83 minutes at 100 Hz, 8 at 1 kHz
MAX_LOG_ROWS = 500_000
#: lines a header may have besides the rows (metadata, notes, blank lines)
MAX_HEADER_LINES = 10_000
#: longest time a rig log may span [s], first row to last: a replay steps the models
#: through all of it (3.6e6 physics steps at 1 ms), whatever the number of rows; a wind
#: tunnel run of the rig lasts minutes
MAX_LOG_SPAN_S = 3600.0

#: bytes of text parsed at a time (into the columns): what the reader holds besides the
#: file's bytes and the columns themselves
_PIECE_BYTES = 2**20

_NUM_RE = re.compile(r"\s*[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?\s*\Z")  # a plain decimal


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
        if key in META_LIMITS:
            v = float(value) if _NUM_RE.match(value) else math.nan
            if not meta_number_ok(key, v):
                raise RigLogError(
                    path,
                    lineno,
                    key,
                    f"value {value!r} not allowed; allowed: a number {meta_number_range(key)}",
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
    for key in REQUIRED_META:
        if key not in meta:
            raise RigLogError(
                path,
                last,
                key,
                "required metadata key missing; allowed: a header with all of "
                f"{', '.join(REQUIRED_META)} before the header row",
            )
    meta["notes"] = "\n".join(notes)
    meta["_units_line"] = units_line
    return meta


def _row_into(path: Path, lineno: int, raw: bytes, columns: Sequence[str],
              values: np.ndarray, row_lines: np.ndarray, nrow: int, *, is_tail: bool
              ) -> tuple[int, RigLogError | None]:
    """One data line checked (`_parse_row`) and, when it is a row, stored as column
    values[:, nrow]: the rows it leaves stored, and its error (None: none; a blank line
    is skipped)."""
    try:
        text = _decode(path, lineno, raw)
    except RigLogError as exc:
        return nrow, exc
    if not text.strip():
        return nrow, None
    error = _parse_row(path, lineno, text, columns, is_tail)
    if error is None:
        values[:, nrow] = [float(f) for f in text.split(",")]
        row_lines[nrow] = lineno
        nrow += 1
    return nrow, error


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
        return RigLogError(path, lineno, col, f"{what}; allowed: {allowed_values(col)}{hint}")
    return None


class RigLogTooLarge(RigLogError):
    """A log, or the rows of a window of it, beyond one of the reader's bounds: its size,
    its rows, its header's lines or its time span."""


class RigLogWindowError(RigLogError):
    """A window asked of a log that does not lie within the log's times."""


def _check_file(path: Path) -> os.stat_result:
    """A log file's status, refused when it is not a regular file."""
    st = path.stat()  # OSError (a missing file): the caller's to report
    if stat.S_ISDIR(st.st_mode):
        raise RigLogError(path, None, None, "is a directory; allowed: a rig log file")
    if not stat.S_ISREG(st.st_mode):
        raise RigLogError(path, None, None, "is not a regular file (a device, a pipe or a "
                                            "socket); allowed: a rig log file")
    return st


def _read_bytes(path: Path) -> bytes:
    """The bytes of a log file, refused before they are read when it is not a regular file
    or is larger than `MAX_LOG_BYTES`, and before they are parsed when they hold more
    lines than `MAX_LOG_ROWS` and a header could."""
    st = _check_file(path)
    too_big = (f"allowed: at most {MAX_LOG_BYTES // 2**20} MiB, the largest log this reader "
               "takes: cut the log into pieces")
    if st.st_size > MAX_LOG_BYTES:
        raise RigLogTooLarge(path, None, None, f"is {st.st_size / 2**20:.1f} MiB; {too_big}")
    with open(path, "rb") as f:
        data = f.read(MAX_LOG_BYTES + 1)  # a file that grew since: still bounded
    if len(data) > MAX_LOG_BYTES:
        raise RigLogTooLarge(path, None, None, f"is larger than {MAX_LOG_BYTES // 2**20} MiB; "
                                               f"{too_big}")
    lines = data.count(b"\n") + 1
    if lines > MAX_LOG_ROWS + MAX_HEADER_LINES:
        raise RigLogTooLarge(path, None, None, f"has {lines} lines; allowed: at most "
                                               f"{MAX_LOG_ROWS} rows, the most this reader "
                                               "takes: cut the log into pieces")
    return data


def _decode(path: Path, lineno: int, raw: bytes) -> str:
    try:
        return raw.decode("utf-8").rstrip("\r")
    except UnicodeDecodeError as exc:
        raise RigLogError(path, lineno, None, f"not valid UTF-8 ({exc.reason})") from None


#: the bytes of lines of plain decimals (digits, signs, points, exponents, commas, blanks)
_PLAIN_BYTES = b"0123456789+-.eE,\t\r\n "


def _plain_rows(piece: bytes, ncol: int) -> np.ndarray | None:
    """(n, ncol) values of a piece of text of n whole lines when every line is ncol
    numbers that `_parse_row` accepts, parsed in one go (numpy's parser reads a plain
    decimal to the same double as Python's float); None when a line is anything else
    (blank, another count of values, other bytes, a field that is no number), which then
    goes line by line."""
    if piece.translate(None, _PLAIN_BYTES):
        return None  # a byte no plain number has
    chars = np.frombuffer(piece, dtype=np.uint8)
    # the commas before each line's end (a cumulative sum over the bytes would take 8 bytes
    # a byte: 16 MiB a piece)
    commas = np.searchsorted(np.flatnonzero(chars == ord(",")), np.flatnonzero(chars == ord("\n")))
    if np.any(np.diff(commas, prepend=0) != ncol - 1):
        return None
    try:
        values = np.loadtxt(io.BytesIO(piece), delimiter=",", dtype=np.float64, ndmin=2,
                            comments=None)
    except ValueError:
        return None
    return values if values.shape == (commas.size, ncol) else None


def _first_error(path: Path, columns: Sequence[str], rows: np.ndarray, lines: np.ndarray,
                 before: tuple[float, int] | None) -> RigLogError | None:
    """The error of the earliest bad row among rows (ncol, n) on lines (n,): a value out of
    its column's range, or a time not after the row before it (`before`: the time [s] and
    line of the row before the first, None for the log's first row); None when all pass."""
    first_bad: tuple[int, int] | None = None  # (row index, column index)
    for j, col in enumerate(columns):
        v = rows[j]
        _, lim = column_spec(col)
        bad = ~np.isfinite(v)
        if lim is not None:
            bad |= (v < lim[0]) | (v > lim[1])
        if col in INTEGER_COLUMNS:
            bad |= v != np.round(v)
        hits = np.flatnonzero(bad)
        if hits.size and (first_bad is None or hits[0] < first_bad[0]):
            first_bad = (int(hits[0]), j)
    t = rows[columns.index(TIME)]
    prev = np.concatenate(([before[0] if before else -np.inf], t[:-1]))
    nonincr = np.flatnonzero(t <= prev)
    if nonincr.size and (first_bad is None or nonincr[0] < first_bad[0]):
        k = int(nonincr[0])
        prev_line = int(lines[k - 1]) if k else before[1]
        return RigLogError(
            path,
            int(lines[k]),
            TIME,
            f"time {float(t[k])!r} s is not after {float(prev[k])!r} s on line {prev_line}; "
            "allowed: strictly increasing times (uneven spacing is fine)",
        )
    if first_bad is not None:
        i, j = first_bad
        col = columns[j]
        return RigLogError(
            path,
            int(lines[i]),
            col,
            f"value {float(rows[j, i])!r} not allowed; allowed: {allowed_values(col)}",
        )
    return None


def _parse_piece(path: Path, piece: bytes, lineno: int, columns: Sequence[str],
                 is_tail: bool) -> tuple[np.ndarray, np.ndarray, RigLogError | None]:
    """The rows of a piece of whole lines (the last line without its newline when
    `is_tail`) after line `lineno`: (ncol, n) values, (n,) their lines and the error that
    stopped the parse (None: none; the rows are those before it)."""
    ncol = len(columns)
    plain = None if is_tail else _plain_rows(piece, ncol)
    if plain is not None:
        return plain.T, np.arange(lineno + 1, lineno + plain.shape[0] + 1), None
    raws = [piece] if is_tail else piece.split(b"\n")[:-1]
    rows = np.empty((ncol, len(raws)), dtype=np.float64)
    lines = np.empty(len(raws), dtype=np.int64)
    nrow, pending = 0, None
    for k, raw in enumerate(raws, start=lineno + 1):
        nrow, pending = _row_into(path, k, raw, columns, rows, lines, nrow, is_tail=is_tail)
        if pending is not None:
            break
    return rows[:, :nrow], lines[:nrow], pending


def _read_header(path: Path, f, *, windowed: bool) -> list[tuple[int, str]]:
    """The lines up to the header row: the format line, metadata, blank lines, the header
    row (the last, if there is one); `windowed`: at most `MAX_HEADER_LINES` (a file whose
    size is not bounded could hold any number)."""
    lines: list[tuple[int, str]] = []
    while raw := f.readline(MAX_LOG_BYTES + 1):
        lineno = len(lines) + 1
        if len(raw) > MAX_LOG_BYTES:  # only in a window of a larger file: no such line
            raise RigLogTooLarge(path, lineno, None, f"a line of more than "
                                 f"{MAX_LOG_BYTES // 2**20} MiB; allowed: a rig log")
        if windowed and lineno > MAX_HEADER_LINES:
            raise RigLogTooLarge(path, lineno, None, f"no header row in the first "
                                 f"{MAX_HEADER_LINES} lines; allowed: at most "
                                 f"{MAX_HEADER_LINES} lines before the header row")
        text = _decode(path, lineno, raw.removesuffix(b"\n"))
        lines.append((lineno, text))
        if lineno > 1 and text.strip() and not text.startswith("#"):
            break  # the header row
    return lines


def read_rig_log(
    path: str | os.PathLike, *, allow_truncated_tail: bool = False, min_rows: int = 0,
    window: tuple[float, float] | None = None,
) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Read and validate a rig log.

    Args:
        path: The CSV file.
        allow_truncated_tail: A last line without its newline (a row cut off by a
            crash or a power loss, or a file written by another tool) is used when it
            is a complete row (every value there and a number), and otherwise skipped
            with a :class:`RigLogWarning` naming its line.  Without it such a line is
            kept if valid and an error otherwise.  Every other line is always checked.
        min_rows: Fewer data rows than this is a :class:`RigLogError` naming the
            header row (a log with a header and no rows cannot be compared).
        window: (t0, t1) [s] of the log's own ``t_s``: only the rows with t0 <= t_s <= t1
            are kept, and the bounds apply to them, not to the file (of any size: it is
            read a piece at a time and its rows outside the window are not kept). Every
            line up to the first row after t1 is checked as without a window (the error
            names its line); the file is not read beyond that row. A window that starts
            before the log's first row or ends after its last is a
            :class:`RigLogWindowError`.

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
            column and what is allowed; also a folder, a device, an empty file, and
            (:class:`RigLogTooLarge`) a file (with a window: the rows kept) over
            `MAX_LOG_BYTES` or `MAX_LOG_ROWS`, or times spanning more than
            `MAX_LOG_SPAN_S`, given as a log.
        OSError: The file cannot be read.
    """
    path = Path(path)
    if window is None:
        t_from, t_to = -math.inf, math.inf
        data: bytes | None = _read_bytes(path)
        f = io.BytesIO(data)
    else:
        t_from, t_to = (float(w) for w in window)
        if not (math.isfinite(t_from) and math.isfinite(t_to) and t_from < t_to):
            raise ValueError(f"window {window!r}: allowed: two finite times [s], the first "
                             "before the second")
        _check_file(path)
        data = None
        f = open(path, "rb")  # noqa: SIM115 - closed below, read a piece at a time
    with f:
        return _read(path, f, data, allow_truncated_tail, min_rows, t_from, t_to)


def _row_capacity(path: Path, data: bytes, body: int, header_no: int) -> int:
    """The most rows a whole file's bytes after its header (from `body`) can hold: its
    lines; RigLogTooLarge when more than `MAX_LOG_ROWS` of them are not blank."""
    capacity = data.count(b"\n", body) + (not data.endswith(b"\n") and body < len(data))
    if capacity > MAX_LOG_ROWS:
        given = data[body:].split(b"\n")
        if data.endswith(b"\n") or body == len(data):
            given.pop()  # what follows the last newline is no line
        rows_given = sum(1 for raw in given if raw.strip())
        if rows_given > MAX_LOG_ROWS:
            raise RigLogTooLarge(path, header_no, None,
                                 f"{rows_given} data rows after the header row; allowed: "
                                 f"at most {MAX_LOG_ROWS}, the most this reader takes: "
                                 "cut the log into pieces")
    return capacity


def _line_bytes(piece: bytes, is_tail: bool) -> np.ndarray:
    """The bytes of each line of a piece, its newline included (the tail: one line)."""
    if is_tail:
        return np.array([len(piece)])
    return np.diff(np.flatnonzero(np.frombuffer(piece, np.uint8) == ord("\n")), prepend=-1)


def _read(path: Path, f, data: bytes | None, allow_truncated_tail: bool, min_rows: int,
          t_from: float, t_to: float) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """`read_rig_log` of the open file f: `data` its bytes (read whole and checked against
    the bounds), or None for a window (t_from, t_to) of a file of any size."""
    windowed = data is None
    lines = _read_header(path, f, windowed=windowed)
    if not lines or lines[0][1].strip() != FORMAT_LINE:
        got = lines[0][1] if lines else "<empty file>"
        m = re.match(r"#\s*format:\s*(\S+)\s+(\S+)", got)
        if m and m.group(1) == FORMAT_NAME:
            msg = f"unsupported format version {m.group(2)!r}; allowed: {FORMAT_VERSION}"
        else:
            msg = f"first line is {got!r}; allowed: {FORMAT_LINE!r}"
        raise RigLogError(path, 1, "format", msg)
    has_header = len(lines) > 1 and lines[-1][1].strip() and not lines[-1][1].startswith("#")
    meta_lines = [ln for ln in (lines[:-1] if has_header else lines) if ln[1].strip()]
    meta = _parse_meta(path, meta_lines)
    units_line = meta.pop("_units_line")
    meta = {"format": FORMAT_NAME, "format_version": FORMAT_VERSION, **meta}
    if not has_header:
        raise RigLogError(
            path, lines[-1][0], None, "no header row; allowed: a line of comma-separated names"
        )
    header_no, header = lines[-1]
    columns = [c.strip() for c in header.split(",")]
    check_columns(path, header_no, columns)
    check_units(path, units_line, columns, meta["units"])
    meta["columns"] = list(columns)
    ncol, t_col = len(columns), columns.index(TIME)
    # the rows, read into columns: the text is parsed a piece at a time, no Python object
    # per value or per row is kept
    # a whole file's lines bound its rows; a window's rows are grown as they come
    capacity = 0 if data is None else _row_capacity(path, data, f.tell(), header_no)
    values = np.empty((ncol, capacity), dtype=np.float64)
    nrow, kept_bytes, lineno = 0, 0, header_no
    first_row = last_row = None  # (time [s], line) of the log's first row, the last read
    kept_lines = [0, 0]  # the first and the last row kept
    past = False  # a row after the window was read: the file is not read further
    carry = b""  # the start of a line the piece read so far ends in
    while not past:
        block = f.read(_PIECE_BYTES)
        piece, carry = carry + block, b""
        if not piece:
            break
        is_tail = not block  # the last line, without its newline
        if block:
            cut = piece.rfind(b"\n") + 1
            if not cut:  # a line longer than a piece: read on
                if len(piece) > MAX_LOG_BYTES:  # only in a window of a larger file
                    raise RigLogTooLarge(path, lineno + 1, None, f"a line of more than "
                                         f"{MAX_LOG_BYTES // 2**20} MiB; allowed: a row of "
                                         f"{ncol} values")
                carry = piece
                continue
            piece, carry = piece[:cut], piece[cut:]
        rows, row_lines, pending = _parse_piece(path, piece, lineno, columns, is_tail)
        piece_start, lineno = lineno, lineno + piece.count(b"\n") + is_tail
        if pending is not None and is_tail and allow_truncated_tail:
            # the last line has no newline: cut off by a crash, or written by another tool
            warnings.warn(RigLogWarning(
                f"{path}, line {lineno}: the last row is cut off "
                f"({len(piece.split(b','))} of {ncol} values, no newline); skipped"),
                stacklevel=3)
            pending = None
        # A structural/parse error stops parsing; it is raised after the range checks of
        # the rows before it, so the error reported is always the earliest line. The
        # first row after a window ends the reading: an error after it is not reported.
        error = _first_error(path, columns, rows, row_lines, last_row) or pending
        t = rows[t_col]
        after = np.flatnonzero(t > t_to)
        n = t.size
        if after.size and (error is None or row_lines[after[0]] < error.line):
            past, error, n = True, None, int(after[0])
        if error is not None:
            raise error
        if first_row is None and t.size:
            first_row = (float(t[0]), int(row_lines[0]))
            if windowed and t_from < first_row[0]:
                raise RigLogWindowError(
                    path, first_row[1], TIME,
                    f"the window starts at {t_from!r} s, before the log's first row "
                    f"({first_row[0]!r} s); allowed: a window within the log's times, from "
                    f"{first_row[0]!r} s on")
        if n == 0:
            continue
        last_row = (float(t[n - 1]), int(row_lines[n - 1]))
        k = int(np.searchsorted(t[:n], t_from))  # the piece's first row in the window
        if k == n:
            continue
        if windowed:  # the bounds, on the rows kept
            kept_bytes += int(_line_bytes(piece, is_tail)[row_lines[k:n] - piece_start - 1].sum())
            too_many = (f"{nrow + n - k} rows" if nrow + n - k > MAX_LOG_ROWS else
                        f"{kept_bytes / 2**20:.1f} MiB" if kept_bytes > MAX_LOG_BYTES else None)
            if too_many:
                raise RigLogTooLarge(
                    path, int(row_lines[n - 1]), None,
                    f"the window {t_from!r} to {t_to!r} s holds {too_many} by this line; "
                    f"allowed: at most {MAX_LOG_ROWS} rows and {MAX_LOG_BYTES // 2**20} MiB, "
                    "the most this reader takes: a shorter window")
        if nrow + n - k > values.shape[1]:
            grown = np.empty((ncol, max(2 * values.shape[1], nrow + n - k)))
            grown[:, :nrow] = values[:, :nrow]
            values = grown
        values[:, nrow:nrow + n - k] = rows[:, k:n]
        kept_lines = [kept_lines[0] if nrow else int(row_lines[k]), int(row_lines[n - 1])]
        nrow += n - k
    if windowed:
        if first_row is None:
            raise RigLogWindowError(path, header_no, None,
                                    "no data rows after the header row; allowed: a window "
                                    "within the log's times")
        if not past and t_to > last_row[0]:
            raise RigLogWindowError(
                path, last_row[1], TIME,
                f"the window ends at {t_to!r} s, after the log's last row ({last_row[0]!r} "
                f"s); allowed: a window within the log's times, {first_row[0]!r} to "
                f"{last_row[0]!r} s")
    arr = values[:, :nrow]  # (column, row)
    t = arr[t_col]
    if t.size and t[-1] - t[0] > MAX_LOG_SPAN_S:
        what, fix = (("the window's rows span", "a shorter window") if windowed else
                     ("the log spans", "cut the log into pieces"))
        raise RigLogTooLarge(
            path, kept_lines[1], TIME,
            f"{what} {float(t[-1] - t[0]):.6g} s (from {float(t[0])!r} s on line "
            f"{kept_lines[0]}); allowed: at most {MAX_LOG_SPAN_S:g} s from the first row to "
            f"the last, the longest log this reader takes: {fix}",
        )
    if nrow < min_rows:
        raise RigLogError(
            path, header_no, None,
            f"{nrow} data row(s) after the header row; allowed: at least {min_rows}",
        )
    # each column a contiguous row of the values (no copy), the integer ones as int64
    return {col: arr[j].astype(np.int64) if col in INTEGER_COLUMNS else arr[j]
            for j, col in enumerate(columns)}, meta
