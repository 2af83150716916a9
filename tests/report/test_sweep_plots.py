"""The sweep plots' rank correlation is scipy's spearmanr (the plots: tests/runs/test_sweep.py)."""

import numpy as np
import pytest

from finrocket_sim.report.sweep_plots import rank_average, spearman


@pytest.mark.parametrize("seed", range(5))
def test_the_rank_correlation_is_scipys_spearmanr(seed):
    from scipy.stats import rankdata, spearmanr

    rng = np.random.default_rng(seed)
    x = rng.normal(size=64)
    y = 0.3 * x + rng.normal(size=64)
    x[::7] = x[0]  # ties, averaged
    y[3::9] = np.round(y[3::9], 1)
    assert np.array_equal(rank_average(x), rankdata(x))
    assert spearman(x, y) == spearmanr(x, y).statistic


def test_a_constant_or_nan_input_gives_nan():
    x = np.arange(10.0)
    assert np.isnan(spearman(np.ones(10), x))
    assert np.isnan(spearman(x, np.r_[x[:-1], np.nan]))
