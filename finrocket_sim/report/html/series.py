"""Time series for the pages: the columns of a CSV the command wrote, and a display copy of
a long one that keeps every peak.

A browser draws a few thousand points per line in a blink; a 13 s run at 1 kHz has 13 001
samples per column and a sweep's kept trajectories more. `decimate` cuts a series into
buckets along time and keeps, per bucket, its first sample, its minimum, its maximum and its
last sample (in time order): every extreme of the record is a point of the display copy, so
a peak or an overshoot reads the same as on the full record, and a step's edge stays sharp.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

__all__ = ["DISPLAY_POINTS", "decimate", "read_columns"]

#: at most this many points per line on a page (4 per bucket): enough for a 1 kHz step to
#: look like the full record on any screen (about 2 points per pixel of a 2000 px wide plot)
DISPLAY_POINTS = 4000


def read_columns(path: str | Path) -> dict[str, np.ndarray]:
    """The columns of a CSV of numbers with a header row, by name (an empty cell or text
    reads as NaN); ``#`` lines before the header (a rig log's metadata) are skipped.
    Raises OSError or ValueError for an unreadable file."""
    path = Path(path)
    skip = 0
    with path.open(newline="") as fh:
        for line in fh:
            skip += 1
            if not line.startswith("#"):
                header = next(csv.reader([line]), None)
                break
        else:
            header = None
    if not header:
        raise ValueError(f"{path}: no header row")
    try:  # numpy's C reader; genfromtxt (slower) only for a file with empty cells
        rows = np.loadtxt(path, delimiter=",", skiprows=skip, dtype=float, ndmin=2)
    except ValueError:
        rows = np.genfromtxt(path, delimiter=",", skip_header=skip, dtype=float, ndmin=2)
    if rows.size == 0:
        return {name: np.empty(0) for name in header}
    if rows.shape[1] != len(header):
        raise ValueError(f"{path}: {rows.shape[1]} columns under a header of {len(header)}")
    return {name: rows[:, i] for i, name in enumerate(header)}


def decimate(t: np.ndarray, y: np.ndarray, points: int = DISPLAY_POINTS):
    """(t, y) cut to at most about ``points`` samples, keeping each bucket's first, minimum,
    maximum and last sample in time order; a series short enough comes back as it is.
    NaN samples are kept where they fall only as a bucket's first or last (a gap stays a
    gap); the extremes are taken over the finite samples."""
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    n = len(y)
    buckets = max(points // 4, 1)
    if n <= points:
        return t, y
    size = -(-n // buckets)  # samples per bucket; the last bucket may be shorter
    buckets = -(-n // size)
    index = np.arange(buckets * size).reshape(buckets, size)
    padded = np.full(buckets * size, np.nan)
    padded[:n] = y
    padded = padded.reshape(buckets, size)
    nan = np.isnan(padded)
    imin = np.argmin(np.where(nan, np.inf, padded), axis=1)
    imax = np.argmax(np.where(nan, -np.inf, padded), axis=1)
    rows = np.arange(buckets)
    first = index[:, 0]
    last = np.minimum(index[:, -1], n - 1)
    keep = np.concatenate([first, index[rows, imin], index[rows, imax], last])
    keep = np.unique(keep[keep < n])  # sorted: time order; a flat bucket's repeats once
    return t[keep], y[keep]
