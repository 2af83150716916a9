"""A window of a rig log (``read_rig_log(path, window=(t0, t1))``): read a piece at a time
from a file of any size, the rows inside it kept bit for bit, the bounds on them, every
line up to the first row after it checked as in a whole log."""

from __future__ import annotations

import tracemalloc
from pathlib import Path

import numpy as np
import pytest

from finrocket_sim.io.riglog import (
    RigLogError,
    RigLogTooLarge,
    RigLogWindowError,
    read_rig_log,
)
from finrocket_sim.io.riglog import reader as reader_module
from tests.io.test_rig_log import MUTATIONS, _good_lines, _long_log

N = 30_000  # rows at 1 kHz, about 8.3 MB of text: eight pieces of 1 MiB
LAST = (N - 1) * 0.001  # the last row's time [s] (29.999000000000002)


def _in(data: dict, t0: float, t1: float) -> dict:
    keep = (data["t_s"] >= t0) & (data["t_s"] <= t1)
    return {c: v[keep] for c, v in data.items()}


@pytest.fixture(scope="module")
def long_log(tmp_path_factory):
    """A long log with odd lines (blank, CR LF, blanks in numbers) in several pieces."""
    path = tmp_path_factory.mktemp("window") / "long.csv"
    odd = {9_000: "", 17_001: f"{17_001 * 0.001!r},1e1,\u00a02.5,-3.,+.5," + ",".join(["0"] * 10)
           + ",17001\r", 25_000: "   "}
    _long_log(path, N, odd)
    data, _ = read_rig_log(path)
    return path, data


@pytest.mark.parametrize("window", [(0.0, 0.0005), (3.2, 11.7), (16.0, 18.0),
                                    (27.5, LAST), (0.0, LAST)],
                         ids=["first row", "pieces", "odd lines", "to the end", "all"])
def test_a_window_keeps_the_rows_inside_it_bit_for_bit(long_log, window):
    path, whole = long_log
    got, meta = read_rig_log(path, window=window)
    want = _in(whole, *window)
    assert meta["columns"] == list(whole)
    assert all(np.array_equal(got[c], want[c]) and got[c].dtype == want[c].dtype
               for c in whole)
    assert got["t_s"][0] >= window[0] and got["t_s"][-1] <= window[1]


def test_a_window_holds_its_rows_not_the_file(long_log):
    """A window of 1000 rows of the 8.3 MB log: Python's allocations peak at a few pieces
    of text and the window's columns, where the whole log takes its size and more."""
    path, _ = long_log
    read_rig_log(path, window=(1.0, 2.0))  # imports, caches
    peaks = []
    for window in ((20.0, 21.0), None):
        tracemalloc.start()
        try:
            read_rig_log(path, window=window)
            peaks.append(tracemalloc.get_traced_memory()[1])
        finally:
            tracemalloc.stop()
    size = path.stat().st_size
    assert peaks[0] < 6 * 2**20 < size < peaks[1], (peaks, size)


def test_the_bounds_apply_to_the_rows_a_window_keeps(long_log, monkeypatch):
    # the bounds made small: the 8.3 MB log of 30 000 rows is over both of them
    path, whole = long_log
    monkeypatch.setattr(reader_module, "MAX_LOG_BYTES", 2**20)
    monkeypatch.setattr(reader_module, "MAX_LOG_ROWS", 5_000)
    with pytest.raises(RigLogTooLarge, match=r"MiB; allowed: at most 1 MiB.*cut the log"):
        read_rig_log(path)
    got, _ = read_rig_log(path, window=(20.0, 22.0))  # 2001 rows, 0.6 MB
    assert np.array_equal(got["t_s"], _in(whole, 20.0, 22.0)["t_s"])
    monkeypatch.setattr(reader_module, "MAX_LOG_ROWS", N)
    with pytest.raises(RigLogTooLarge, match=r"the window 0.0 to 10.0 s holds \d\.\d MiB by "
                                             r"this line; allowed: .*1 MiB.*a shorter "
                                             r"window") as info:
        read_rig_log(path, window=(0.0, 10.0))  # 10 001 rows, 2.8 MB
    assert info.value.line < 10_020  # refused within the window's rows (a piece's last)
    monkeypatch.setattr(reader_module, "MAX_LOG_BYTES", 2**24)
    monkeypatch.setattr(reader_module, "MAX_LOG_ROWS", 5_000)
    with pytest.raises(RigLogTooLarge, match=r"holds \d+ rows by this line; allowed: at "
                                             r"most 5000 rows"):
        read_rig_log(path, window=(0.0, 10.0))
    monkeypatch.setattr(reader_module, "MAX_LOG_SPAN_S", 1.0)
    with pytest.raises(RigLogTooLarge, match=r"the window's rows span 2 s .*a shorter window"):
        read_rig_log(path, window=(20.0, 22.0))


def test_a_window_must_lie_within_the_log(long_log):
    path, _ = long_log
    with pytest.raises(RigLogWindowError, match=r"line \d+, column 't_s': the window starts "
                                                r"at -0.5 s, before the log's first row "
                                                r"\(0.0 s\)") as info:
        read_rig_log(path, window=(-0.5, 1.0))
    assert info.value.line < 20  # refused at the first row, not read further
    with pytest.raises(RigLogWindowError, match=rf"the window ends at 31.0 s, after the log's "
                                                rf"last row \({LAST!r} s\); allowed: a window "
                                                rf"within the log's times, 0.0 to {LAST!r} s"):
        read_rig_log(path, window=(29.0, 31.0))
    with pytest.raises(ValueError, match="first before the second"):
        read_rig_log(path, window=(2.0, 1.0))


@pytest.mark.parametrize("mutate", MUTATIONS, ids=lambda f: f.__name__[5:])
def test_a_window_reports_every_error_as_the_whole_log(tmp_path: Path, mutate) -> None:
    lines = _good_lines(tmp_path)
    good = tmp_path / "good.csv"
    window = (0.0, float(read_rig_log(good)[0]["t_s"][-1]))  # all its rows
    mutate(lines)
    path = tmp_path / "bad.csv"
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(RigLogError) as whole:
        read_rig_log(path)
    with pytest.raises(RigLogError) as windowed:
        read_rig_log(path, window=window)
    assert str(windowed.value) == str(whole.value)


def test_lines_past_the_first_row_after_a_window_are_not_read(tmp_path: Path):
    path = tmp_path / "bad.csv"
    lines = _long_log(path, 20_000, {5_000: "1,2,3", 15_000: "1,2,3"})
    first = path.read_text().splitlines().index(lines[0]) + 1
    with pytest.raises(RigLogError) as before:  # a bad line before the window: its line
        read_rig_log(path, window=(6.0, 7.0))
    assert before.value.line == first + 5_000 and "3 values" in str(before.value)
    # a window from the bad row's time on (the bad line before it is still checked) ...
    with pytest.raises(RigLogError, match="3 values"):
        read_rig_log(path, window=(5.001, 7.0))
    # ... and one before it: the file is read to the first row after the window alone,
    # whether or not the bad line is in the same piece of text as that row
    for window, rows in (((1.0, 2.0), 1001), ((1.0, 4.9), 3901)):
        got, _ = read_rig_log(path, window=window)
        assert got["t_s"].size == rows
