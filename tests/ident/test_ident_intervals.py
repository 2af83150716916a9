"""Intervals for errors correlated in time (`ident.statistics`), against processes whose
truth is known: Monte Carlo coverage on linear problems, where the white formula is known
to fail and by how much."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal

from finrocket_sim.ident.statistics import (
    LogBlock,
    bartlett_bandwidth,
    long_run_covariance,
    uncertainty,
)

DRAWS = 1000
#: 3 binomial standard deviations of a 95 % coverage over DRAWS draws (0.69 % each)
SPREAD = 3 * np.sqrt(0.95 * 0.05 / DRAWS)


def _ar1(rng, rho: float, m: int) -> np.ndarray:
    """A stationary AR(1) series of unit innovations: e_k = rho e_(k-1) + w_k."""
    w = rng.normal(size=m)
    w[0] /= np.sqrt(1 - rho ** 2)  # start in the stationary distribution
    return signal.lfilter([1.0], [1.0, -rho], w)


def test_newey_west_covers_a_line_under_ar1_noise_where_the_white_formula_does_not():
    """y = a + b t + AR(1) noise, rho 0.5, 1000 samples: the estimate's true variance is
    about (1 + rho) / (1 - rho) = 3 times the white formula's, so white 95 % intervals
    cover about 2 Phi(1.96 / sqrt 3) - 1 = 74 %; Newey-West's cover 95 % less its known
    small-sample shortfall (about 1 % at this length and bandwidth: Andrews 1991)."""
    rng = np.random.default_rng(11)
    m = 1000
    t = np.linspace(0.0, 1.0, m)
    jac = np.column_stack([np.ones(m), t])
    truth = np.array([1.0, 2.0])
    hits_white = hits_nw = 0
    for _ in range(DRAWS):
        y = jac @ truth + 0.1 * _ar1(rng, 0.5, m)
        z, *_ = np.linalg.lstsq(jac, y, rcond=None)
        r = jac @ z - y
        white = uncertainty(jac, r, np.ones(2))
        nw = uncertainty(jac, r, np.ones(2), method="newey-west", logs=[LogBlock(0, m, 1)])
        hits_white += np.abs(z - truth) <= white.ci95
        hits_nw += np.abs(z - truth) <= nw.ci95
    assert np.all(hits_white / DRAWS < 0.80)
    assert np.all(np.abs(hits_nw / DRAWS - 0.95) < 0.01 + SPREAD), hits_nw / DRAWS
    # effective samples: about m (1 - rho) / (1 + rho) = 333 for the slope
    assert nw.effective_samples[1] == pytest.approx(m / 3, rel=0.35)


def test_newey_west_is_the_white_formula_for_white_noise():
    """Independent residuals: the bandwidth rule picks (almost) no lags, and the sandwich's
    variance is the white formula's within the sampling spread of a variance estimate
    from 5000 samples (a few %)."""
    rng = np.random.default_rng(5)
    m = 5000
    t = np.linspace(-1.0, 1.0, m)
    jac = np.column_stack([np.ones(m), t])
    y = jac @ [0.3, -1.0] + rng.normal(0.0, 0.2, m)
    z, *_ = np.linalg.lstsq(jac, y, rcond=None)
    r = jac @ z - y
    nw = uncertainty(jac, r, np.ones(2), method="newey-west", logs=[LogBlock(0, m, 1)])
    white = uncertainty(jac, r, np.ones(2))
    assert nw.bandwidths[0] <= 3
    assert nw.ci95 == pytest.approx(white.ci95, rel=0.05)


def test_long_run_covariance_sums_the_bartlett_weighted_autocovariances():
    """Against the definition written out for one series and two lags."""
    g = np.array([[1.0], [-2.0], [0.5], [3.0]])
    got = long_run_covariance(g, 2)[0, 0]
    gamma = [np.sum(g[k:, 0] * g[:g.shape[0] - k, 0]) for k in range(3)]
    assert got == pytest.approx(gamma[0] + 2 * (2 / 3) * gamma[1] + 2 * (1 / 3) * gamma[2])
    assert bartlett_bandwidth(np.ones((2, 1))) == 0  # too short for a lag


def test_the_error_of_a_start_taken_from_the_data_is_propagated():
    """y = b x + e0 g(t) + noise, e0 one draw per log of known deviation (a start taken
    from noisy rows) and g its response, which lasts and looks like the parameter's own
    (on the rig: a free oscillation at the pitch frequency), so that the fit takes almost
    all of e0 g into b and the residual keeps little of it (0.0015 against a noise of 0.1,
    as on the rig: s^2 = 1.00). Propagated (start_jacobian g, start_covariance sigma0^2),
    the intervals are exact for this linear Gaussian problem: coverage 95 % within the
    binomial spread; the white formula alone covers about 2 Phi(1.96 sqrt(0.23)) - 1 =
    65 % (the start's share of the variance is 77 %)."""
    rng = np.random.default_rng(2)
    m = 300
    t = np.linspace(0.0, 3.0, m)
    x = np.sin(2.0 * t)
    g = x + 0.1 * np.cos(5.0 * t)
    sigma0 = 0.015
    jac = x[:, None]
    hits_white = hits = 0
    for _ in range(DRAWS):
        y = 1.5 * x + rng.normal(0.0, sigma0) * g + rng.normal(0.0, 0.1, m)
        b, *_ = np.linalg.lstsq(jac, y, rcond=None)
        r = jac @ b - y
        block = LogBlock(0, m, 1, start_jacobian=g[:, None],
                         start_covariance=np.array([[sigma0 ** 2]]))
        u = uncertainty(jac, r, np.ones(1), logs=[block])
        white = uncertainty(jac, r, np.ones(1))
        hits += abs(b[0] - 1.5) <= u.ci95[0]
        hits_white += abs(b[0] - 1.5) <= white.ci95[0]
    assert u.start_share[0] == pytest.approx(0.77, abs=0.05)
    assert abs(hits / DRAWS - 0.95) < SPREAD, hits / DRAWS
    assert hits_white / DRAWS < 0.75
