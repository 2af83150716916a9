"""The weighted output error of a simulation against a log, and the per-axis fit.

Each sample's residual is ``w_c (y_model - y_log)`` for the six outputs c (phi, theta, psi
[rad]; p, q, r [rad/s]). The weights, per channel:

- ``noise`` (default): ``w_c = 1 / sigma_c`` with sigma the preset's IMU noise
  (``imu.attitude_noise`` for the angles, ``imu.gyro_noise`` for the rates). With white
  noise of that size this is the maximum-likelihood weighting, the residual is in units
  of noise deviations and a correct model leaves s^2 = |r|^2 / (m - n) near 1. Use it for
  synthetic logs and for rigs whose IMU noise the preset states.
- ``range``: ``w_c = 1 / max(range of the channel in the log, floor_c)``: every channel
  counts by its excursion (a model error of 1 % weighs the same on any axis), the floors
  (1 deg, 1 deg/s) keep a channel the log does not excite from being blown up to the size
  of the excited ones. Use it where the noise is not known; s^2 then has no absolute
  meaning and the intervals scale with the residual left over.
"""

from __future__ import annotations

import math

import numpy as np

from finrocket_sim.compare.metrics import nrmse_fit
from finrocket_sim.core.errors import UserError
from finrocket_sim.ident.logdata import LogData
from finrocket_sim.params.schema import Params

__all__ = ["AXIS_OUTPUT", "WEIGHTINGS", "axis_fits", "channel_weights", "weighted_error"]

WEIGHTINGS = ("noise", "range")
#: output each axis is judged by (as the paper's table: pitch and yaw angles, roll rate)
AXIS_OUTPUT = {"pitch": 1, "yaw": 2, "roll": 3}
_RANGE_FLOOR = np.radians([1.0, 1.0, 1.0, 1.0, 1.0, 1.0])  # 1 deg, 1 deg/s
#: residual of a sample the simulation did not reach (it diverged), in weighted units
DIVERGED_RESIDUAL = 1e3
#: an axis is judged only where the log moves it by this many noise deviations
EXCITED_NOISE_MULTIPLE = 20.0


def _noise(base: Params) -> np.ndarray:
    imu = base.imu
    return np.array([imu.attitude_noise] * 3 + [imu.gyro_noise] * 3)


def channel_weights(log: LogData, base: Params, mode: str = "noise") -> np.ndarray:
    """(6,) weights of the outputs (see the module docstring)."""
    if mode == "noise":
        sigma = _noise(base)
        if np.any(sigma <= 0):
            raise UserError(f"{base.source}: weights 'noise' need imu.attitude_noise and "
                            "imu.gyro_noise > 0; use --weights range")
        return 1.0 / sigma
    if mode == "range":
        return 1.0 / np.maximum(np.ptp(log.outputs, axis=0), _RANGE_FLOOR)
    raise UserError(f"unknown weighting '{mode}'; choose from {', '.join(WEIGHTINGS)}")


def weighted_error(sim: np.ndarray, log: LogData, weights: np.ndarray) -> np.ndarray:
    """Flat residual of one simulation ((n, 6), SI) against the log; a diverged sample
    (NaN) counts `DIVERGED_RESIDUAL` on every channel."""
    e = (sim - log.outputs) * weights
    return np.where(np.isfinite(e), e, DIVERGED_RESIDUAL).ravel()


def axis_fits(sim: np.ndarray, log: LogData, base: Params) -> dict[str, float | None]:
    """NRMSE fit [%] of each axis's output (pitch, yaw: angle; roll: rate); None where the
    log does not excite the axis (range below `EXCITED_NOISE_MULTIPLE` noise deviations)."""
    sigma = _noise(base)
    out: dict[str, float | None] = {}
    for axis, c in AXIS_OUTPUT.items():
        y = log.outputs[:, c]
        floor = EXCITED_NOISE_MULTIPLE * max(sigma[c], 1e-9)
        if np.ptp(y) < floor or not np.all(np.isfinite(sim[:, c])):
            out[axis] = None
            continue
        fit = nrmse_fit(y, sim[:, c])
        out[axis] = float(fit) if math.isfinite(fit) else None
    return out
