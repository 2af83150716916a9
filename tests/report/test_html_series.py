"""The display copy of a long record: at most the points asked for, in time order, and
every bucket's extremes kept (checked against a plain loop over the same buckets)."""

from __future__ import annotations

import numpy as np
import pytest

from finrocket_sim.report.html.series import DISPLAY_POINTS, decimate, read_columns


def _bucket_extremes(y: np.ndarray, points: int) -> list[tuple[float, float]]:
    """min and max of each bucket, the slow obvious way (same bucket size rule)."""
    buckets = points // 4
    size = -(-len(y) // buckets)
    return [(float(np.min(y[i:i + size])), float(np.max(y[i:i + size])))
            for i in range(0, len(y), size)]


@pytest.mark.parametrize("n", [13_001, 20_000, 100_003])
def test_every_peak_of_a_long_record_is_kept(n):
    rng = np.random.default_rng(n)
    t = np.arange(n) * 1e-3
    # a damped oscillation, noise, and one-sample spikes that a stride would miss
    y = np.exp(-t / 3) * np.sin(2 * np.pi * 1.3 * t) + 0.01 * rng.standard_normal(n)
    y[rng.integers(0, n, 7)] += rng.choice([-5.0, 5.0], 7)
    td, yd = decimate(t, y)
    assert len(td) <= DISPLAY_POINTS
    assert np.all(np.diff(td) > 0)  # time order, no repeated sample
    assert yd.max() == y.max() and yd.min() == y.min()  # the same samples, bit for bit
    assert td[0] == t[0] and td[-1] == t[-1]
    # each bucket's extremes are points of the display copy (same values at same times)
    kept = dict(zip(td.tolist(), yd.tolist(), strict=True))
    assert all(kept[t[i]] == y[i] for i in np.searchsorted(t, td))
    size = -(-n // (DISPLAY_POINTS // 4))
    for b, (lo, hi) in enumerate(_bucket_extremes(y, DISPLAY_POINTS)):
        inside = yd[(td >= t[b * size]) & (td <= t[min((b + 1) * size, n) - 1])]
        assert inside.min() == lo and inside.max() == hi


def test_a_short_record_is_kept_whole():
    t = np.linspace(0, 1, 101)
    y = t**2
    td, yd = decimate(t, y)
    assert np.array_equal(td, t) and np.array_equal(yd, y)


def test_nan_samples_do_not_hide_the_extremes():
    n = 10_000
    t = np.arange(n, dtype=float)
    y = np.sin(t / 50)
    y[::7] = np.nan
    y[4321] = 9.0
    td, yd = decimate(t, y)
    assert np.nanmax(yd) == 9.0 and np.nanmin(yd) == np.nanmin(y)


def test_columns_read_as_written(tmp_path):
    path = tmp_path / "a.csv"
    rows = np.array([[0.0, 1.5, -2.25], [0.01, 3.0, 1e-300]])
    lines = [",".join(repr(float(v)) for v in r) for r in rows]
    path.write_text("t_s,x,y\n" + "\n".join(lines) + "\n")
    cols = read_columns(path)
    assert list(cols) == ["t_s", "x", "y"]
    assert np.array_equal(np.column_stack(list(cols.values())), rows)


def test_plotted_samples_keep_six_significant_digits():
    # what a page's plot holds: each sample within half a unit of its 6th significant
    # digit of the record's value, NaN as null, and text that JSON reads back
    import json

    from finrocket_sim.report.html.document import SAMPLE_DIGITS, _array_text

    rng = np.random.default_rng(7)
    values = rng.standard_normal(5000) * 10.0 ** rng.integers(-12, 12, 5000)
    values[::97] = np.nan
    values[5] = 0.0
    back = np.array([np.nan if x is None else x for x in json.loads(_array_text(values))])
    finite = np.isfinite(values)
    assert np.array_equal(np.isfinite(back), finite)
    unit = 10.0 ** (np.floor(np.log10(np.abs(np.where(values[finite] == 0, 1,
                                                          values[finite])))) - SAMPLE_DIGITS + 1)
    # half a unit, plus the last bit of the division that brings the decimal back
    assert np.all(np.abs(back[finite] - values[finite]) <= 0.5 * unit * (1 + 1e-9))
