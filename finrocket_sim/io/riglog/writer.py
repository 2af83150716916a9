"""The rig log writer: a header that always validates, then rows flushed one by one.

Every row is checked against the same rules the reader enforces
(:mod:`finrocket_sim.io.riglog.schema`), so a log that was written always reads back;
see :mod:`finrocket_sim.io.riglog` for the format and its crash safety.
"""

from __future__ import annotations

import contextlib
import errno
import math
import os
import re
from collections.abc import Mapping, Sequence
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any

import numpy as np

from finrocket_sim.core.columns import TIME
from finrocket_sim.io.riglog.schema import (
    FORMAT_LINE,
    INTEGER_COLUMNS,
    METADATA_KEY_RE,
    REQUIRED_META,
    RigLogError,
    allowed_values,
    check_columns,
    check_value,
    column_spec,
    meta_number_ok,
    meta_number_range,
)


def _default_software_version() -> str:
    try:
        return f"finrocket-sim {version('finrocket-sim')}"
    except PackageNotFoundError:
        return "finrocket-sim (not installed)"


def _show(v: Any) -> str:
    """A value for a message: numpy scalars as the plain numbers they are, not
    ``np.float64(...)``."""
    if isinstance(v, np.generic):
        v = v.item()
    return repr(v)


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
        atomic: Write under a temporary name beside ``path`` and rename it onto
            ``path`` only when closed after a complete write; leaving the ``with``
            block by an exception (a failure, Ctrl-C) removes it and leaves ``path`` as
            it was. For logs made in one go (``synth-log``), not for a measurement
            that must survive a crash row by row.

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
        atomic: bool = False,
    ) -> None:
        self.path = Path(path)
        self.overwrite = overwrite
        self._tmp: Path | None = None
        self.columns: tuple[str, ...] = tuple(columns)
        self.fsync = fsync
        self.rows_written = 0
        self._last_t: float | None = None
        self._file = None
        check_columns(self.path, None, self.columns)
        header = self._header_lines(meta)
        try:
            if atomic:
                if self.path.exists() and not overwrite:
                    raise FileExistsError
                self._tmp = self.path.with_name(f".{self.path.name}.partial-{os.getpid()}")
                self._file = open(self._tmp, "w", encoding="utf-8", newline="\n")
            else:
                self._file = open(
                    self.path, "w" if overwrite else "x", encoding="utf-8", newline="\n"
                )
        except FileExistsError:
            raise FileExistsError(
                errno.EEXIST,
                "rig log already exists; refusing to overwrite it (pass overwrite=True)",
                str(self.path),
            ) from None
        try:
            self._put("".join(line + "\n" for line in header) + ",".join(self.columns) + "\n")
        except BaseException:
            self._file.close()
            if self._tmp is not None:
                self._tmp.unlink(missing_ok=True)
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
        lines = [FORMAT_LINE]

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
            if not meta_number_ok(key, v):
                raise RigLogError(
                    p, None, key, f"value {_show(value)} not allowed; allowed: "
                    f"{meta_number_range(key)}"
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

        reserved = {"format", "notes", "units", *REQUIRED_META}
        for key, value in meta.items():
            if key in reserved:
                continue
            if not isinstance(key, str) or not METADATA_KEY_RE.match(key):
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
        with self._naming_errors():
            self._file.flush()
            if self.fsync:
                os.fsync(self._file.fileno())

    def _put(self, text: str) -> None:
        assert self._file is not None
        with self._naming_errors():
            self._file.write(text)
        self._sync()

    @contextlib.contextmanager
    def _naming_errors(self):
        """An error of the file system while writing (a full disk) names the log: the
        operating system's error for a write on an open file names no file."""
        try:
            yield
        except OSError as exc:
            if exc.filename is not None:
                raise
            raise OSError(exc.errno, exc.strerror or str(exc), str(self.path)) from None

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
                    self.path, line, c,
                    f"value {_show(v)} is not a number; allowed: {allowed_values(c)}",
                ) from None
            check_value(self.path, line, c, fv)
            fields.append(_fmt(c, fv))
        t = float(values[self.columns.index(TIME)])
        if self._last_t is not None and not t > self._last_t:
            raise RigLogError(
                self.path,
                line,
                TIME,
                f"time {t!r} s is not after the previous row's {self._last_t!r} s; "
                "allowed: strictly increasing times",
            )
        assert self._file is not None
        self._put(",".join(fields) + "\n")
        self._last_t = t
        self._line = line
        self.rows_written += 1

    def close(self) -> None:
        """Flush and close (an ``atomic`` log: then rename it into place).  Idempotent.

        Raises:
            FileExistsError: ``atomic`` without ``overwrite`` and ``path`` appeared
                meanwhile (the temporary file is removed; ``path`` is untouched).
        """
        if self._file is not None and not self._file.closed:
            try:
                self._sync()
            finally:
                with self._naming_errors():
                    self._file.close()
            if self._tmp is not None:
                self._commit()

    def _commit(self) -> None:
        tmp, self._tmp = self._tmp, None
        try:
            if self.overwrite:
                os.replace(tmp, self.path)
            else:  # link() refuses an existing name: no check-then-replace race
                try:
                    os.link(tmp, self.path)
                except FileExistsError:
                    raise
                except OSError:  # a file system without hard links
                    if self.path.exists():
                        raise FileExistsError(errno.EEXIST, "rig log appeared meanwhile",
                                              str(self.path)) from None
                    os.replace(tmp, self.path)
        finally:
            tmp.unlink(missing_ok=True)

    def abort(self) -> None:
        """Close without keeping anything (an ``atomic`` log's temporary file is removed;
        a streamed log keeps the rows written so far)."""
        if self._file is not None and not self._file.closed:
            # what is still buffered may not fit either (a full disk): it is dropped with
            # the file, and the error that brought us here is the one to tell
            with contextlib.suppress(OSError):
                self._file.close()
        if self._tmp is not None:
            self._tmp.unlink(missing_ok=True)
            self._tmp = None

    def __enter__(self) -> RigLogWriter:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is not None and self._tmp is not None:
            self.abort()
        else:
            self.close()
