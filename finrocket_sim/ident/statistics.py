"""Confidence intervals and correlations of a least-squares estimate from its Jacobian.

For residuals r(x) = W (y_model(x) - y) with m samples and n parameters, near the optimum
the estimate's covariance is ``s^2 (J^T J)^-1`` with ``s^2 = |r|^2 / (m - n)`` (the
residual variance per degree of freedom) and J the Jacobian of r at the optimum. The 95 %
interval is ``x +- t_{0.975, m-n} sqrt(diag cov)``. This holds for independent residuals
of equal variance and a model that is right; where the residual left over is not white
noise (a model error, or noise correlated in time) the intervals are too narrow, and
``s^2`` far above 1 with noise weights says so (`Uncertainty.s2`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import stats

__all__ = ["CORRELATION_WARNING", "Uncertainty", "correlation_warnings", "uncertainty"]

#: |correlation| above which two parameters cannot be told apart by these logs
CORRELATION_WARNING = 0.95


@dataclass(frozen=True)
class Uncertainty:
    """Covariance (n, n), 95 % half-widths (n,), correlation (n, n), s^2, degrees of
    freedom, and the rank of J (below n: some combination is not identifiable at all)."""

    covariance: np.ndarray
    ci95: np.ndarray
    correlation: np.ndarray
    s2: float
    dof: int
    rank: int


def uncertainty(jac: np.ndarray, residual: np.ndarray, scale: np.ndarray) -> Uncertainty:
    """Uncertainty of an estimate from the Jacobian of the residual in scaled parameters
    (columns: d r / d z with value = scale * z) and the residual at the optimum."""
    m, n = jac.shape
    dof = max(m - n, 1)
    s2 = float(residual @ residual) / dof
    jtj = jac.T @ jac
    rank = int(np.linalg.matrix_rank(jac))
    # pinv: a rank-deficient J gives huge (not infinite) variances along the lost directions
    cov_z = s2 * np.linalg.pinv(jtj)
    cov = cov_z * np.outer(scale, scale)
    sd = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(sd, sd)
    corr = np.where(np.isfinite(corr), corr, 0.0)
    np.fill_diagonal(corr, 1.0)
    ci = float(stats.t.ppf(0.975, dof)) * sd
    if rank < n:
        ci = np.full(n, np.inf)
    return Uncertainty(covariance=cov, ci95=ci, correlation=corr, s2=s2, dof=dof, rank=rank)


def correlation_warnings(keys, corr: np.ndarray, threshold: float = CORRELATION_WARNING
                         ) -> list[str]:
    """One line per pair of parameters whose |correlation| exceeds the threshold."""
    out = []
    for i in range(len(keys)):
        for j in range(i + 1, len(keys)):
            if abs(corr[i, j]) > threshold:
                out.append(f"{keys[i]} and {keys[j]} are correlated {corr[i, j]:+.3f}: these "
                           "logs cannot tell them apart (excite them differently, or fix one)")
    return out
