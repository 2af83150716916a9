"""The rig log reader: parses a ``finrocket-rig-log 1`` file and enforces every rule.

See :mod:`finrocket_sim.io.riglog` for the format; the rules themselves are in
:mod:`finrocket_sim.io.riglog.schema`.  Errors name the file, the line, the column and
what is allowed, and always report the earliest offending line.

What the reader takes is bounded before it reads: a regular file (not a device such as
``/dev/zero``, a pipe or a folder) of at most `MAX_LOG_BYTES` bytes and `MAX_LOG_ROWS`
rows, whose times span at most `MAX_LOG_SPAN_S` (a replay steps the models through the
whole span, whatever the number of rows).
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

#: largest rig log read [bytes]. Reading takes about 7 times a log's size in memory for
#: the rig's rows of 16 columns (230 bytes), and up to about 1 kB a row for rows of short
#: numbers (a Python float and its list slot for every value, each line as bytes and as
#: text; measured): with `MAX_LOG_ROWS`, 32 MiB stays under 1 GB. A log of the rig's 16
#: columns at 100 Hz fills it in about 25 minutes, at 1 kHz in 2.5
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


def _read_bytes(path: Path) -> bytes:
    """The bytes of a log file, refused before they are read when it is not a regular file
    or is larger than `MAX_LOG_BYTES`, and before they are parsed when they hold more
    lines than `MAX_LOG_ROWS` and a header could."""
    st = path.stat()  # OSError (a missing file): the caller's to report
    if stat.S_ISDIR(st.st_mode):
        raise RigLogError(path, None, None, "is a directory; allowed: a rig log file")
    if not stat.S_ISREG(st.st_mode):
        raise RigLogError(path, None, None, "is not a regular file (a device, a pipe or a "
                                            "socket); allowed: a rig log file")
    too_big = (f"allowed: at most {MAX_LOG_BYTES // 2**20} MiB, the largest log this reader "
               "takes: cut the log into pieces")
    if st.st_size > MAX_LOG_BYTES:
        raise RigLogError(path, None, None, f"is {st.st_size / 2**20:.1f} MiB; {too_big}")
    with open(path, "rb") as f:
        data = f.read(MAX_LOG_BYTES + 1)  # a file that grew since: still bounded
    if len(data) > MAX_LOG_BYTES:
        raise RigLogError(path, None, None, f"is larger than {MAX_LOG_BYTES // 2**20} MiB; "
                                            f"{too_big}")
    lines = data.count(b"\n") + 1
    if lines > MAX_LOG_ROWS + MAX_HEADER_LINES:
        raise RigLogError(path, None, None, f"has {lines} lines; allowed: at most "
                                            f"{MAX_LOG_ROWS} rows, the most this reader takes: "
                                            "cut the log into pieces")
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
    commas = np.cumsum(chars == ord(","))[chars == ord("\n")]
    if np.any(np.diff(commas, prepend=0) != ncol - 1):
        return None
    try:
        values = np.loadtxt(io.BytesIO(piece), delimiter=",", dtype=np.float64, ndmin=2,
                            comments=None)
    except ValueError:
        return None
    return values if values.shape == (commas.size, ncol) else None


def read_rig_log(
    path: str | os.PathLike, *, allow_truncated_tail: bool = False, min_rows: int = 0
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
            column and what is allowed; also a folder, a device, an empty file, a file
            over `MAX_LOG_BYTES` or `MAX_LOG_ROWS`, or times spanning more than
            `MAX_LOG_SPAN_S`, given as a log.
        OSError: The file cannot be read.
    """
    path = Path(path)
    data = _read_bytes(path)
    # the header: the format line, metadata, blank lines, then the header row
    lines: list[tuple[int, str]] = []
    pos, lineno = 0, 0
    while pos < len(data):
        cut = data.find(b"\n", pos)
        stop = len(data) if cut < 0 else cut
        lineno += 1
        text = _decode(path, lineno, data[pos:stop])
        pos = stop + 1
        lines.append((lineno, text))
        if lineno > 1 and text.strip() and not text.startswith("#"):
            break  # the header row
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
    ncol = len(columns)
    # the rows, read into columns: the text is parsed a piece at a time, no Python object
    # per value or per row is kept
    body = min(pos, len(data))
    # where the last line starts when it has no newline (else the end)
    tail_start = (len(data) if data.endswith(b"\n") or body == len(data)
                  else max(data.rfind(b"\n", body) + 1, body))
    capacity = data.count(b"\n", body) + (tail_start < len(data))
    if capacity > MAX_LOG_ROWS:
        given = data[body:].split(b"\n")
        if tail_start == len(data):
            given.pop()  # what follows the last newline is no line
        rows_given = sum(1 for raw in given if raw.strip())
        del given
        if rows_given > MAX_LOG_ROWS:
            raise RigLogError(path, header_no, None,
                              f"{rows_given} data rows after the header row; allowed: at "
                              f"most {MAX_LOG_ROWS}, the most this reader takes: cut the log "
                              "into pieces")
    values = np.empty((ncol, capacity), dtype=np.float64)
    row_lines = np.empty(capacity, dtype=np.int64)
    nrow = 0
    # A structural/parse error stops parsing; it is raised after the range checks
    # of the rows before it, so the error reported is always the earliest line.
    pending: RigLogError | None = None
    while body < tail_start and pending is None:
        stop = data.rfind(b"\n", body, body + _PIECE_BYTES) + 1 or data.find(b"\n", body) + 1
        piece = data[body:stop]
        plain = _plain_rows(piece, ncol)
        if plain is not None:
            n = plain.shape[0]
            values[:, nrow:nrow + n] = plain.T
            row_lines[nrow:nrow + n] = np.arange(lineno + 1, lineno + n + 1)
            nrow, lineno = nrow + n, lineno + n
        else:
            for raw in piece.split(b"\n")[:-1]:
                lineno += 1
                nrow, pending = _row_into(path, lineno, raw, columns, values, row_lines,
                                          nrow, is_tail=False)
                if pending is not None:
                    break
        body = stop
    if pending is None and tail_start < len(data):
        # the last line has no newline: cut off by a crash, or written by another tool
        lineno += 1
        nrow, pending = _row_into(path, lineno, data[tail_start:], columns, values,
                                  row_lines, nrow, is_tail=True)
        if pending is not None and allow_truncated_tail:
            n = len(data[tail_start:].split(b","))
            warnings.warn(RigLogWarning(
                f"{path}, line {lineno}: the last row is cut off ({n} of {ncol} values, no "
                "newline); skipped"), stacklevel=2)
            pending = None
    arr = values[:, :nrow]  # (column, row)
    row_lines = row_lines[:nrow]
    # Vectorised checks; report the earliest offending line.
    first_bad: tuple[int, int] | None = None  # (row index, column index)
    for j, col in enumerate(columns):
        v = arr[j]
        _, lim = column_spec(col)
        bad = ~np.isfinite(v)
        if lim is not None:
            bad |= (v < lim[0]) | (v > lim[1])
        if col in INTEGER_COLUMNS:
            bad |= v != np.round(v)
        hits = np.flatnonzero(bad)
        if hits.size and (first_bad is None or hits[0] < first_bad[0]):
            first_bad = (int(hits[0]), j)
    t = arr[columns.index(TIME)]
    nonincr = np.flatnonzero(np.diff(t) <= 0)
    if nonincr.size and (first_bad is None or nonincr[0] + 1 < first_bad[0]):
        k = int(nonincr[0]) + 1
        raise RigLogError(
            path,
            int(row_lines[k]),
            TIME,
            f"time {float(t[k])!r} s is not after {float(t[k - 1])!r} s on line "
            f"{row_lines[k - 1]}; "
            "allowed: strictly increasing times (uneven spacing is fine)",
        )
    if first_bad is not None:
        i, j = first_bad
        col = columns[j]
        raise RigLogError(
            path,
            int(row_lines[i]),
            col,
            f"value {float(arr[j, i])!r} not allowed; allowed: {allowed_values(col)}",
        )
    if pending is not None:
        raise pending
    if t.size and t[-1] - t[0] > MAX_LOG_SPAN_S:
        raise RigLogError(
            path, int(row_lines[-1]), TIME,
            f"the log spans {float(t[-1] - t[0]):.6g} s (from {float(t[0])!r} s on line "
            f"{row_lines[0]}); allowed: at most {MAX_LOG_SPAN_S:g} s from the first row to "
            "the last, the longest log this reader takes: cut the log into pieces",
        )

    if nrow < min_rows:
        raise RigLogError(
            path, header_no, None,
            f"{nrow} data row(s) after the header row; allowed: at least {min_rows}",
        )
    # each column a contiguous row of the values (no copy), the integer ones as int64
    return {col: arr[j].astype(np.int64) if col in INTEGER_COLUMNS else arr[j]
            for j, col in enumerate(columns)}, meta
