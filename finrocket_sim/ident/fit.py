"""Output-error identification of named rig parameters from rig logs.

The nonlinear model is run over each log's own commands (`simulate`), and the weighted
error of its outputs against the log's (`residuals`) is minimised by
`scipy.optimize.least_squares` (trust-region reflective, with bounds), over parameters
scaled to order one (`parameters`).

The Jacobian is a forward difference: for each log, ONE `RigBatch` runs the nominal
parameters and each parameter stepped by ``diff_step`` (relative) side by side, so one
evaluation costs one batch of 1 + n simulations per log. Every residual evaluation runs
that batch and keeps the Jacobian for the optimiser's next request at the same point
(the trust-region method asks for it at each accepted point; only rejected trial points
pay for columns that go unused).

A log that starts moving (a wind-off swing: `LogData.moving_axes`) adds the initial angle
and rate of each moving axis to the unknowns, as nuisance parameters of that log only: its
batch grows by their steps, the other logs' rows of their Jacobian columns are zero. The
start of a coast cannot be read off its first rows well enough (0.01 deg/s of initial rate
moves a 13 s coast's end by 0.13 deg, 2.6 noise deviations), and fixing it there would
put that error into the model's parameters with intervals that do not know it.

The uncertainty is `statistics.uncertainty` at the optimum, over all unknowns: the
intervals and correlations of the model's parameters include the nuisance parameters'
share, the rows' noise as it is correlated in time (Newey-West, by default) and the error
of every start value the fit takes from a log's rows rather than estimating it (the mean
of the rest rows: one more batch per log at the optimum, `_Evaluator.start_jacobians`,
its covariance `start_covariance`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import least_squares

from finrocket_sim.ident.logdata import OUTPUT_NAMES, LogData, euler_rates_from_body
from finrocket_sim.ident.parameters import FreeParameter, cases_for
from finrocket_sim.ident.residuals import axis_fits, channel_weights, weighted_error
from finrocket_sim.ident.simulate import IMU_LAG_STEPS, simulate_log
from finrocket_sim.ident.statistics import (
    LogBlock,
    channel_noise,
    correlation_warnings,
    uncertainty,
)
from finrocket_sim.params.schema import Params

__all__ = ["DIFF_STEP", "Estimate", "IdentResult", "LogFit", "identify"]

#: relative finite-difference step: far above the round-off of a 1 ms RK4 run (the
#: outputs are smooth in the parameters to about 1e-10), small enough that the forward
#: difference's own error (of order the step) stays below the intervals' width
DIFF_STEP = 1e-3
#: value of z = 1 of a nuisance initial angle [rad] and rate [rad/s]: with `DIFF_STEP` a
#: difference step of 1e-5 rad (rad/s), far below the noise and far above round-off
NUISANCE_SCALE = 0.01


@dataclass(frozen=True)
class Estimate:
    """One identified parameter (SI): initial and final value, 95 % half-width, bounds."""

    key: str
    unit: str
    initial: float
    value: float
    ci95: float
    lower: float
    upper: float
    #: the half-width the white-residual formula alone would give (a reference)
    white_ci95: float = math.nan
    #: independent samples its variance is worth (`statistics`)
    effective_samples: float = math.nan
    #: the logs' starting states' share of its variance (0 to 1)
    start_share: float = 0.0

    @property
    def at_bound(self) -> bool:
        tol = 1e-6 * max(abs(self.upper - self.lower), 1e-300)
        return self.value - self.lower < tol or self.upper - self.value < tol


@dataclass(frozen=True)
class LogFit:
    """One log's outputs before and after ((n, 6), SI), its per-axis fits and costs."""

    log: LogData
    before: np.ndarray
    after: np.ndarray
    fit_before: dict
    fit_after: dict
    cost_before: float
    cost_after: float
    #: (2, 3) gimbal angles [rad] and rates [rad/s] the fitted simulation started from
    initial: np.ndarray | None = None
    #: (2, 3) their 95 % half-widths where estimated (a moving axis), else NaN
    initial_ci95: np.ndarray | None = None
    #: (6,) lag-1 autocorrelation of each output's residual after the fit
    residual_lag1: np.ndarray | None = None
    #: lags of the Newey-West window over this log's rows (None: white intervals)
    bandwidth: int | None = None


@dataclass(frozen=True)
class IdentResult:
    """What `identify` found. Costs are 0.5 |r|^2 of the weighted residual."""

    config: str
    weights: str
    estimates: tuple
    correlation: np.ndarray
    cost_before: float
    cost_after: float
    s2: float
    dof: int
    nfev: int
    success: bool
    message: str
    logs: tuple
    warnings: tuple = field(default_factory=tuple)
    #: how the intervals were made (`statistics.METHODS`) and from how many samples
    intervals: str = "white"
    samples: int = 0

    @property
    def keys(self) -> list[str]:
        return [e.key for e in self.estimates]

    def values(self) -> np.ndarray:
        return np.array([e.value for e in self.estimates])

    def to_dict(self) -> dict:
        """JSON-ready summary (SI units; fits in %)."""
        per_axis = {}
        for name in ("fit_before", "fit_after"):
            per_axis[name] = {lf.log.name: getattr(lf, name) for lf in self.logs}
        return {
            "config": self.config,
            "weights": self.weights,
            "logs": [lf.log.path for lf in self.logs],
            "estimates": {e.key: {"value": e.value, "unit": e.unit, "initial": e.initial,
                                  "ci95": [e.value - e.ci95, e.value + e.ci95],
                                  "ci95_half_width": e.ci95,
                                  "change_pct": (100.0 * (e.value / e.initial - 1.0)
                                                 if e.initial else None),
                                  "bounds": [e.lower, e.upper], "at_bound": e.at_bound,
                                  "effective_samples": e.effective_samples,
                                  "white_ci95_half_width": e.white_ci95,
                                  "start_share": e.start_share}
                          for e in self.estimates},
            "uncertainty": {
                "method": self.intervals,
                "starts": "propagated from the rows each log's start is the mean of",
                "samples": self.samples,
                "effective_samples": {e.key: e.effective_samples for e in self.estimates},
                "per_log": {lf.log.name: {
                    "bandwidth_rows": lf.bandwidth,
                    "residual_lag1": dict(zip(OUTPUT_NAMES, lf.residual_lag1.tolist(),
                                              strict=True))}
                    for lf in self.logs}},
            "correlation": {"keys": self.keys, "matrix": self.correlation.tolist()},
            **per_axis,
            "cost_before": self.cost_before,
            "cost_after": self.cost_after,
            "cost_per_log": {lf.log.name: {"before": lf.cost_before, "after": lf.cost_after}
                             for lf in self.logs},
            "initial_state": {lf.log.name: _initial_dict(lf) for lf in self.logs
                              if lf.log.moving_axes},
            "s2": self.s2,
            "dof": self.dof,
            "nfev": self.nfev,
            "success": self.success,
            "message": self.message,
            "warnings": list(self.warnings),
        }


def _initial_dict(lf: LogFit) -> dict:
    """A moving log's estimated initial state (SI; half-widths NaN where not estimated)."""
    axes = ("roll", "pitch", "yaw")
    return {"moving_axes": [axes[a] for a in lf.log.moving_axes],
            "euler_rad": lf.initial[0].tolist(), "euler_rates_rad_s": lf.initial[1].tolist(),
            "ci95_euler_rad": lf.initial_ci95[0].tolist(),
            "ci95_euler_rates_rad_s": lf.initial_ci95[1].tolist()}


class _Evaluator:
    """Residual and forward-difference Jacobian of all logs at a point z, cached.

    z holds the free parameters (scaled), then each moving log's nuisance initial state:
    per moving axis its angle and its rate (scaled by `NUISANCE_SCALE`)."""

    def __init__(self, free, base, logs, config, weights, diff_step, imu_lag_steps,
                 nthread, batched=None):
        self.free, self.base, self.logs, self.config = free, base, logs, config
        self.ng = len(free)
        self.offsets, start = [], self.ng
        for log in logs:
            self.offsets.append(start)
            start += 2 * len(log.moving_axes)
        self.n = start
        self.scale = np.concatenate([[fp.scale for fp in free],
                                     np.full(self.n - self.ng, NUISANCE_SCALE)])
        self.lower = np.concatenate([[fp.lower for fp in free],
                                     np.full(self.n - self.ng, -np.inf)]) / self.scale
        self.upper = np.concatenate([[fp.upper for fp in free],
                                     np.full(self.n - self.ng, np.inf)]) / self.scale
        self.w = [channel_weights(log, base, weights) for log in logs]
        self.h = diff_step
        self.lag, self.nthread = imu_lag_steps, nthread
        self._cache: dict[bytes, tuple] = {}
        self.nfev = 0
        self.batched = batched  # called with nfev after each evaluation (progress)

    def z0(self) -> np.ndarray:
        """The starting point: the parameters' initial values, the logs' initial states."""
        z = np.array([fp.initial for fp in self.free] + [0.0] * (self.n - self.ng))
        for log, off in zip(self.logs, self.offsets, strict=True):
            for k, a in enumerate(log.moving_axes):
                z[off + 2 * k] = log.euler0[a]
                z[off + 2 * k + 1] = log.euler_rates0[a]
        return z / self.scale

    def initial_state(self, log: LogData, off: int, zn: np.ndarray) -> np.ndarray:
        """(ncase, 2, 3) initial angles and rates of a moving log's cases from their
        nuisance rows zn (ncase, 2 * moving axes), scaled."""
        init = np.empty((zn.shape[0], 2, 3))
        init[:, 0], init[:, 1] = log.euler0, log.euler_rates0
        vals = zn * self.scale[off:off + zn.shape[1]]
        for k, a in enumerate(log.moving_axes):
            init[:, 0, a], init[:, 1, a] = vals[:, 2 * k], vals[:, 2 * k + 1]
        return init

    def steps(self, z: np.ndarray) -> np.ndarray:
        """Signed steps: forward, backward where the forward step would leave the bounds."""
        h = np.full(z.size, self.h)
        return np.where(z + h > self.upper, -h, h)

    def fixed_start(self, log: LogData) -> list[tuple[int, int]]:
        """The start values of a log that the fit takes from its rows: (0 angle or 1 rate,
        axis) of every axis that is not moving (a moving axis's start is estimated)."""
        return [(kind, a) for a in range(3) if a not in log.moving_axes for kind in (0, 1)]

    def start_jacobians(self, z: np.ndarray) -> list[np.ndarray]:
        """Per log, (rows * 6, k) forward-difference Jacobian of its residual at z with
        respect to its k `fixed_start` values [rad, rad/s]: one batch of 1 + k runs."""
        out = []
        h = self.h * NUISANCE_SCALE
        for log, w, off in zip(self.logs, self.w, self.offsets, strict=True):
            fixed = self.fixed_start(log)
            k = 2 * len(log.moving_axes)
            init = np.repeat(self.initial_state(log, off, z[None, off:off + k]),
                             1 + len(fixed), axis=0)
            for j, (kind, a) in enumerate(fixed, start=1):
                init[j, kind, a] += h
            values = np.repeat(z[None, :self.ng] * self.scale[:self.ng], 1 + len(fixed), 0)
            cases = cases_for(self.free, self.base, values, base_speed=log.air_speed)
            sims = simulate_log(log, cases, self.base, self.config, imu_lag_steps=self.lag,
                                nthread=self.nthread, initial=init)
            r0 = weighted_error(sims[0], log, w)
            out.append(np.column_stack([(weighted_error(s, log, w) - r0) / h
                                        for s in sims[1:]]) if fixed
                       else np.zeros((r0.size, 0)))
        return out

    def evaluate(self, z: np.ndarray, *, jacobian: bool = True):
        key = np.asarray(z, dtype=float).tobytes()
        hit = self._cache.get(key)
        if hit is not None and (hit[1] is not None or not jacobian):
            return hit
        self.nfev += 1
        h = self.steps(z) if jacobian else np.zeros(self.n)
        res, jac, sims = [], [], []
        for log, w, off in zip(self.logs, self.w, self.offsets, strict=True):
            k = 2 * len(log.moving_axes)
            # this log's unknowns: the free parameters and its own nuisance values
            idx = np.r_[0:self.ng, off:off + k]
            zl, hl = z[idx], h[idx]
            points = np.vstack([zl, zl + np.diag(hl)]) if jacobian else zl[None, :]
            cases = cases_for(self.free, self.base, points[:, :self.ng] * self.scale[:self.ng],
                              base_speed=log.air_speed)
            init = self.initial_state(log, off, points[:, self.ng:]) if k else None
            out = simulate_log(log, cases, self.base, self.config, imu_lag_steps=self.lag,
                               nthread=self.nthread, initial=init)
            r0 = weighted_error(out[0], log, w)
            res.append(r0)
            sims.append(out[0])
            if jacobian:
                block = np.zeros((r0.size, self.n))
                for j, col in enumerate(idx):
                    block[:, col] = (weighted_error(out[1 + j], log, w) - r0) / hl[j]
                jac.append(block)
        entry = (np.concatenate(res), np.vstack(jac) if jacobian else None, sims)
        if len(self._cache) > 4:
            self._cache.clear()
        self._cache[key] = entry
        if self.batched is not None:
            self.batched(self.nfev)
        return entry


def start_covariance(log: LogData, fixed: Sequence[tuple[int, int]], noise: np.ndarray,
                     lag1: np.ndarray) -> np.ndarray:
    """(k, k) covariance of a log's `fixed` start values (0 angle or 1 rate, axis) as the
    log gives them: the mean of its first rows (`LogData.euler0`, `euler_rates0`).

    noise: (6,) each output's deviation [rad, rad/s] (the fit's residual), lag1: (6,)
    its lag-1 autocorrelation rho. N rows averaged count as N (1 - rho) / (1 + rho)
    independent ones (an AR(1) noise's variance of a long mean; never more than N, at
    least one row); the rates are the gyro's mean turned into gimbal rates
    (`euler_rates_from_body`, linear in the body rates)."""
    rows = log.start_rows if log.moving_axes else log.rest_rows
    rho = np.clip(lag1, 0.0, 0.97)
    var = noise ** 2 / np.maximum(rows * (1 - rho) / (1 + rho), 1.0)
    body = np.column_stack([euler_rates_from_body(log.euler0, e) for e in np.eye(3)])
    cov = np.zeros((2, 3, 2, 3))
    cov[0, :, 0, :] = np.diag(var[:3])
    cov[1, :, 1, :] = body @ np.diag(var[3:]) @ body.T
    idx = [kind * 3 + a for kind, a in fixed]
    return cov.reshape(6, 6)[np.ix_(idx, idx)]


def identify(logs: Sequence[LogData], free: Sequence[FreeParameter], base: Params, *,
             config: str = "rig", weights: str = "noise", diff_step: float = DIFF_STEP,
             imu_lag_steps: int = IMU_LAG_STEPS, max_nfev: int = 40, nthread: int = 0,
             intervals: str = "newey-west", evaluated=None) -> IdentResult:
    """Identify the free parameters from the logs (see the module docstring).

    intervals: the noise's share of the covariance, ``newey-west`` (residuals that may be
    correlated in time) or ``white`` (`statistics`); the starts' share is added to
    either. evaluated: ``evaluated(done, most)`` is called before the first evaluation
    (done 0), after each (a batch of simulations per log) and once all are done (done =
    most): the fit's evaluations, at most ``max_nfev`` and its start, then the starts'
    batch at the optimum."""
    most = max_nfev + 2  # the start, the optimiser's evaluations, the starts' batch
    ev = _Evaluator(free, base, list(logs), config, weights, diff_step, imu_lag_steps,
                    nthread, batched=None if evaluated is None else (
                        lambda nfev: evaluated(min(nfev, most - 1), most)))
    if evaluated is not None:
        evaluated(0, most)
    z0 = ev.z0()
    r0, _, sims0 = ev.evaluate(z0)

    sol = least_squares(lambda z: ev.evaluate(z)[0], z0, jac=lambda z: ev.evaluate(z)[1],
                        bounds=(ev.lower, ev.upper), method="trf", x_scale=1.0, xtol=1e-8,
                        ftol=1e-8, gtol=1e-8, max_nfev=max_nfev)
    z = sol.x
    r1, j1, sims1 = ev.evaluate(z)
    blocks, start = [], 0
    start_jacobians = ev.start_jacobians(z)
    if evaluated is not None:
        evaluated(most, most)
    for log, w, j0 in zip(ev.logs, ev.w, start_jacobians, strict=True):
        n = len(log) * 6
        rms, lag1 = channel_noise(r1[start:start + n], 6)
        blocks.append(LogBlock(first=start, rows=len(log), channels=6, start_jacobian=j0,
                               start_covariance=start_covariance(log, ev.fixed_start(log),
                                                                 rms / w, lag1)))
        start += n
    unc = uncertainty(j1, r1, ev.scale, method=intervals, logs=blocks)
    estimates = tuple(Estimate(key=fp.key, unit=fp.unit, initial=fp.initial,
                               value=float(z[i] * ev.scale[i]), ci95=float(unc.ci95[i]),
                               lower=fp.lower, upper=fp.upper,
                               white_ci95=float(unc.white_ci95[i]),
                               effective_samples=float(unc.effective_samples[i]),
                               start_share=float(unc.start_share[i]))
                      for i, fp in enumerate(free))
    ng = len(free)
    correlation = unc.correlation[:ng, :ng]
    fits, start = [], 0
    bandwidths = unc.bandwidths or (None,) * len(ev.logs)
    for log, s0, s1, off, lags in zip(ev.logs, sims0, sims1, ev.offsets, bandwidths,
                                      strict=True):
        k = 2 * len(log.moving_axes)
        init = ev.initial_state(log, off, z[None, off:off + k])[0]
        init_ci = np.full((2, 3), np.nan)
        for i, a in enumerate(log.moving_axes):
            init_ci[:, a] = unc.ci95[off + 2 * i:off + 2 * i + 2]
        n = len(log) * 6
        c0 = 0.5 * float(r0[start:start + n] @ r0[start:start + n])
        c1 = 0.5 * float(r1[start:start + n] @ r1[start:start + n])
        start += n
        fits.append(LogFit(log=log, before=s0, after=s1, fit_before=axis_fits(s0, log, base),
                           fit_after=axis_fits(s1, log, base), cost_before=c0,
                           cost_after=c1, initial=init, initial_ci95=init_ci,
                           residual_lag1=channel_noise(r1[start - n:start], 6)[1],
                           bandwidth=lags))
    warnings = correlation_warnings([fp.key for fp in free], correlation)
    warnings += [f"{e.key} ended at a bound ({e.value:.6g} {e.unit}): its interval is not "
                 "valid; widen the bounds" for e in estimates if e.at_bound]
    if unc.rank < ev.n:
        warnings.append(f"the Jacobian has rank {unc.rank} < {ev.n}: some combination "
                        "of the parameters (or of a moving log's initial state) does not "
                        "change the outputs at all")
    if not sol.success:
        warnings.append(f"the optimiser stopped: {sol.message}")
    return IdentResult(config=config, weights=weights, estimates=estimates,
                       correlation=correlation, cost_before=0.5 * float(r0 @ r0),
                       cost_after=0.5 * float(r1 @ r1), s2=unc.s2, dof=unc.dof,
                       nfev=ev.nfev, success=bool(sol.success), message=str(sol.message),
                       logs=tuple(fits), warnings=tuple(warnings), intervals=intervals,
                       samples=unc.samples)
