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

The uncertainty is `statistics.uncertainty` at the optimum.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import least_squares

from finrocket_sim.ident.logdata import LogData
from finrocket_sim.ident.parameters import FreeParameter, cases_for
from finrocket_sim.ident.residuals import axis_fits, channel_weights, weighted_error
from finrocket_sim.ident.simulate import IMU_LAG_STEPS, simulate_log
from finrocket_sim.ident.statistics import correlation_warnings, uncertainty
from finrocket_sim.params.schema import Params

__all__ = ["DIFF_STEP", "Estimate", "IdentResult", "LogFit", "identify"]

#: relative finite-difference step: far above the round-off of a 1 ms RK4 run (the
#: outputs are smooth in the parameters to about 1e-10), small enough that the forward
#: difference's own error (of order the step) stays below the intervals' width
DIFF_STEP = 1e-3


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
                                  "bounds": [e.lower, e.upper], "at_bound": e.at_bound}
                          for e in self.estimates},
            "correlation": {"keys": self.keys, "matrix": self.correlation.tolist()},
            **per_axis,
            "cost_before": self.cost_before,
            "cost_after": self.cost_after,
            "cost_per_log": {lf.log.name: {"before": lf.cost_before, "after": lf.cost_after}
                             for lf in self.logs},
            "s2": self.s2,
            "dof": self.dof,
            "nfev": self.nfev,
            "success": self.success,
            "message": self.message,
            "warnings": list(self.warnings),
        }


class _Evaluator:
    """Residual and forward-difference Jacobian of all logs at a point z, cached."""

    def __init__(self, free, base, logs, config, weights, diff_step, imu_lag_steps,
                 nthread):
        self.free, self.base, self.logs, self.config = free, base, logs, config
        self.scale = np.array([fp.scale for fp in free])
        self.upper = np.array([fp.upper for fp in free]) / self.scale
        self.w = [channel_weights(log, base, weights) for log in logs]
        self.h = diff_step
        self.lag, self.nthread = imu_lag_steps, nthread
        self._cache: dict[bytes, tuple] = {}
        self.nfev = 0

    def steps(self, z: np.ndarray) -> np.ndarray:
        """Signed steps: forward, backward where the forward step would leave the bounds."""
        h = np.full(z.size, self.h)
        return np.where(z + h > self.upper, -h, h)

    def evaluate(self, z: np.ndarray, *, jacobian: bool = True):
        key = np.asarray(z, dtype=float).tobytes()
        hit = self._cache.get(key)
        if hit is not None and (hit[1] is not None or not jacobian):
            return hit
        self.nfev += 1
        h = self.steps(z) if jacobian else np.zeros(0)
        points = np.vstack([z, z + np.diag(h)]) if jacobian else z[None, :]
        values = points * self.scale
        res, jac, sims = [], [], []
        for log, w in zip(self.logs, self.w, strict=True):
            cases = cases_for(self.free, self.base, values, base_speed=log.air_speed)
            out = simulate_log(log, cases, self.base, self.config, imu_lag_steps=self.lag,
                               nthread=self.nthread)
            r0 = weighted_error(out[0], log, w)
            res.append(r0)
            sims.append(out[0])
            if jacobian:
                cols = [(weighted_error(out[1 + j], log, w) - r0) / h[j]
                        for j in range(len(self.free))]
                jac.append(np.column_stack(cols))
        entry = (np.concatenate(res), np.vstack(jac) if jacobian else None, sims)
        if len(self._cache) > 4:
            self._cache.clear()
        self._cache[key] = entry
        return entry


def identify(logs: Sequence[LogData], free: Sequence[FreeParameter], base: Params, *,
             config: str = "rig", weights: str = "noise", diff_step: float = DIFF_STEP,
             imu_lag_steps: int = IMU_LAG_STEPS, max_nfev: int = 40, nthread: int = 0
             ) -> IdentResult:
    """Identify the free parameters from the logs (see the module docstring)."""
    ev = _Evaluator(free, base, list(logs), config, weights, diff_step, imu_lag_steps,
                    nthread)
    z0 = np.array([fp.initial for fp in free]) / ev.scale
    lower = np.array([fp.lower for fp in free]) / ev.scale
    r0, _, sims0 = ev.evaluate(z0)

    sol = least_squares(lambda z: ev.evaluate(z)[0], z0, jac=lambda z: ev.evaluate(z)[1],
                        bounds=(lower, ev.upper), method="trf", x_scale=1.0, xtol=1e-8,
                        ftol=1e-8, gtol=1e-8, max_nfev=max_nfev)
    z = sol.x
    r1, j1, sims1 = ev.evaluate(z)
    unc = uncertainty(j1, r1, ev.scale)
    estimates = tuple(Estimate(key=fp.key, unit=fp.unit, initial=fp.initial,
                               value=float(z[i] * ev.scale[i]), ci95=float(unc.ci95[i]),
                               lower=fp.lower, upper=fp.upper) for i, fp in enumerate(free))
    fits, start = [], 0
    for log, s0, s1 in zip(ev.logs, sims0, sims1, strict=True):
        n = len(log) * 6
        c0 = 0.5 * float(r0[start:start + n] @ r0[start:start + n])
        c1 = 0.5 * float(r1[start:start + n] @ r1[start:start + n])
        start += n
        fits.append(LogFit(log=log, before=s0, after=s1, fit_before=axis_fits(s0, log, base),
                           fit_after=axis_fits(s1, log, base), cost_before=c0,
                           cost_after=c1))
    warnings = correlation_warnings([fp.key for fp in free], unc.correlation)
    warnings += [f"{e.key} ended at a bound ({e.value:.6g} {e.unit}): its interval is not "
                 "valid; widen the bounds" for e in estimates if e.at_bound]
    if unc.rank < len(free):
        warnings.append(f"the Jacobian has rank {unc.rank} < {len(free)}: some combination "
                        "of the parameters does not change the outputs at all")
    if not sol.success:
        warnings.append(f"the optimiser stopped: {sol.message}")
    return IdentResult(config=config, weights=weights, estimates=estimates,
                       correlation=unc.correlation, cost_before=0.5 * float(r0 @ r0),
                       cost_after=0.5 * float(r1 @ r1), s2=unc.s2, dof=unc.dof,
                       nfev=ev.nfev, success=bool(sol.success), message=str(sol.message),
                       logs=tuple(fits), warnings=tuple(warnings))
