"""Confidence intervals and correlations of a least-squares estimate from its Jacobian.

For residuals r(x) = W (y_model(x) - y) with m samples and n parameters, near the optimum
a change of the data by e moves the estimate by ``-(J^T J)^-1 J^T e`` (J the Jacobian of r
at the optimum). Two kinds of error reach an output-error fit of rig logs:

- **the noise of the rows**, e. With independent residuals of one variance its covariance
  is ``s^2 I`` and the estimate's ``s^2 (J^T J)^-1`` with ``s^2 = |r|^2 / (m - n)``
  (`white`, the textbook formula). Residuals correlated in time (an IMU filter, a model
  error that lasts) make that too narrow, so the default (`newey-west`) takes
  ``(J^T J)^-1 S (J^T J)^-1`` with S the long-run covariance of each log's scores
  ``g_k = sum_c J_kc r_kc`` (row k, channel c): the Bartlett-weighted sum of their
  autocovariances up to a bandwidth of lags chosen from the scores' own lag-1
  autocorrelation (Andrews' AR(1) plug-in rule), logs independent of each other. For
  white residuals S is ``s^2 J^T J`` within its sampling spread and the intervals are the
  textbook ones.
- **the error of a log's starting state**, which the simulation takes from the log's
  first rows (their mean): one draw of the noise for the whole log, so its residual
  lasts as long as the motion it starts, and the fit partly takes it into the
  parameters, where the residual left over cannot show it. Its share is propagated:
  ``A Sigma_0 A^T`` with ``A = (J^T J)^-1 J^T J_0``, J_0 the Jacobian of the residual with
  respect to the start and Sigma_0 the covariance of the rows' mean (`LogBlock`).

The 95 % interval is ``x +- t_{0.975, dof} sqrt(diag cov)``. The effective number of
samples of a parameter is the number of independent samples that would give its variance
under the white formula: ``m var_white / var``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy import stats

__all__ = ["CORRELATION_WARNING", "METHODS", "LogBlock", "Uncertainty", "bartlett_bandwidth",
           "channel_noise", "correlation_warnings", "long_run_covariance", "uncertainty"]

#: |correlation| above which two parameters cannot be told apart by these logs
CORRELATION_WARNING = 0.95
#: the covariance estimates `uncertainty` makes (see the module docstring)
METHODS = ("newey-west", "white")
#: largest |lag-1 autocorrelation| the bandwidth rule uses: at 1 its bandwidth is
#: infinite; Andrews' own cap, past which the rule's AR(1) picture stops describing a
#: series anyway
_RHO_CAP = 0.97


@dataclass(frozen=True)
class LogBlock:
    """One log's share of the stacked residual: its rows start at residual index
    ``first`` and hold ``rows`` x ``channels`` samples (row-major); ``start_jacobian``
    ((rows * channels, k): d r / d start value) and ``start_covariance`` ((k, k)) of the k
    start values taken from the log's rows (None: the start is estimated in the fit, or
    not propagated)."""

    first: int
    rows: int
    channels: int
    start_jacobian: np.ndarray | None = None
    start_covariance: np.ndarray | None = None

    @property
    def stop(self) -> int:
        return self.first + self.rows * self.channels


@dataclass(frozen=True)
class Uncertainty:
    """Covariance (n, n), 95 % half-widths (n,), correlation (n, n), s^2, degrees of
    freedom, the rank of J (below n: some combination is not identifiable at all), the
    method, the samples m, the effective samples (n,), the white formula's half-widths
    (n,), the starts' share of each variance (n,) and each log's bandwidth [rows]."""

    covariance: np.ndarray
    ci95: np.ndarray
    correlation: np.ndarray
    s2: float
    dof: int
    rank: int
    method: str = "white"
    samples: int = 0
    effective_samples: np.ndarray | None = None
    white_ci95: np.ndarray | None = None
    start_share: np.ndarray | None = None
    bandwidths: tuple = ()


def channel_noise(residual: np.ndarray, channels: int) -> tuple[np.ndarray, np.ndarray]:
    """(channels,) RMS and lag-1 autocorrelation of one log's residual (rows x channels,
    row-major); the autocorrelation 0 for a channel without variance or rows."""
    r = residual.reshape(-1, channels)
    rms = np.sqrt(np.mean(r ** 2, axis=0))
    lag1 = np.zeros(channels)
    if r.shape[0] > 2:
        num = np.sum(r[1:] * r[:-1], axis=0)
        den = np.sum(r ** 2, axis=0)
        lag1 = np.divide(num, den, out=np.zeros(channels), where=den > 0)
    return rms, lag1


def bartlett_bandwidth(scores: np.ndarray) -> int:
    """Lags of the Bartlett window for the long-run covariance of (T, n) scores: Andrews'
    (1991) AR(1) plug-in rule ``1.1447 (alpha T)^(1/3)`` with alpha from each column's lag-1
    autocorrelation rho and innovation variance; at most T - 1."""
    t = scores.shape[0]
    if t < 3:
        return 0
    x, y = scores[:-1], scores[1:]
    xx = np.sum(x * x, axis=0)
    keep = xx > 0
    if not np.any(keep):
        return 0
    rho = np.clip(np.sum(x * y, axis=0)[keep] / xx[keep], -_RHO_CAP, _RHO_CAP)
    innov = np.mean((y[:, keep] - rho * x[:, keep]) ** 2, axis=0)
    num = np.sum(4 * rho ** 2 * innov ** 2 / ((1 - rho) ** 6 * (1 + rho) ** 2))
    den = np.sum(innov ** 2 / (1 - rho) ** 4)
    if den <= 0:
        return 0
    return int(min(math.floor(1.1447 * (num / den * t) ** (1 / 3)), t - 1))


def long_run_covariance(scores: np.ndarray, lags: int) -> np.ndarray:
    """(n, n) Bartlett-weighted sum of the autocovariances of (T, n) scores up to `lags`:
    ``G_0 + sum_l (1 - l / (lags + 1)) (G_l + G_l^T)``, ``G_l = sum_k g_k g_(k-l)^T``
    (Newey and West, 1987: positive semi-definite for any lags)."""
    s = scores.T @ scores
    for lag in range(1, lags + 1):
        g = scores[lag:].T @ scores[:-lag]
        s += (1.0 - lag / (lags + 1)) * (g + g.T)
    return s


def uncertainty(jac: np.ndarray, residual: np.ndarray, scale: np.ndarray, *,
                method: str = "white", logs: Sequence[LogBlock] | None = None
                ) -> Uncertainty:
    """Uncertainty of an estimate from the Jacobian of the residual in scaled parameters
    (columns: d r / d z with value = scale * z) and the residual at the optimum.

    method ``white`` or ``newey-west`` (the module docstring); logs: the logs' blocks of
    the residual (the scores' time series and the starts; default one block of one
    channel, no start)."""
    if method not in METHODS:
        raise ValueError(f"unknown method {method!r}; choose from {', '.join(METHODS)}")
    m, n = jac.shape
    dof = max(m - n, 1)
    s2 = float(residual @ residual) / dof
    rank = int(np.linalg.matrix_rank(jac))
    # pinv: a rank-deficient J gives huge (not infinite) variances along the lost directions
    bread = np.linalg.pinv(jac.T @ jac)
    white = s2 * bread
    blocks = list(logs) if logs is not None else [LogBlock(0, m, 1)]
    cov_z, bandwidths = white, ()
    if method == "newey-west":
        meat, bw = np.zeros((n, n)), []
        for b in blocks:
            part = slice(b.first, b.stop)
            scores = (jac[part] * residual[part, None]).reshape(b.rows, b.channels, n).sum(1)
            bw.append(bartlett_bandwidth(scores))
            meat += long_run_covariance(scores, bw[-1])
        # the residual has m - n degrees of freedom, not m: the textbook s^2's correction
        cov_z, bandwidths = bread @ meat @ bread * (m / dof), tuple(bw)
    start_z = np.zeros((n, n))
    for b in blocks:
        if b.start_jacobian is not None and b.start_jacobian.size:
            a = bread @ (jac[b.first:b.stop].T @ b.start_jacobian)
            start_z += a @ b.start_covariance @ a.T
    cov_z = cov_z + start_z
    outer = np.outer(scale, scale)
    cov = cov_z * outer
    var = np.clip(np.diag(cov), 0.0, None)
    sd = np.sqrt(var)
    var_white = np.clip(np.diag(white * outer), 0.0, None)
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(sd, sd)
        n_eff = np.where(var > 0, m * var_white / var, float(m))
        share = np.where(var > 0, np.diag(start_z * outer) / var, 0.0)
    corr = np.where(np.isfinite(corr), corr, 0.0)
    np.fill_diagonal(corr, 1.0)
    # Student's t on the effective samples' degrees of freedom (a normal quantile
    # within 1e-3 once they pass a few thousand)
    quantile = stats.t.ppf(0.975, np.maximum(n_eff - n, 1.0))
    ci = quantile * sd
    ci_white = float(stats.t.ppf(0.975, dof)) * np.sqrt(var_white)
    if rank < n:
        ci = np.full(n, np.inf)
        ci_white = np.full(n, np.inf)
    return Uncertainty(covariance=cov, ci95=ci, correlation=corr, s2=s2, dof=dof, rank=rank,
                       method=method, samples=m, effective_samples=n_eff,
                       white_ci95=ci_white, start_share=share, bandwidths=bandwidths)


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
