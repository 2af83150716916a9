"""The nonlinear model over a log's own commands: many parameter cases in one batch.

Each case of a batch is one simulation of `RigBatch` (its own compiled model where a
model parameter differs, its own aero scales and air speed). All of them start from the
log's initial state (attitude, rates, fin angles: `LogData.euler0`; or each its own,
where the fit estimates the initial state of a log that starts moving), advance to each
row's time in whole physics steps (``round(t_k / timestep)``, as the rig's model bank
does), are read, and then get that row's command, held until the next row.

What is compared with the log is what the IMU would report without its noise: the
attitude (the gimbal's 3-2-1 angles, roll unwrapped) and the body rates clipped to the
gyro's range. Noise is not simulated: the log carries its own.

The IMU lag: the simulated rig's IMU (`RigSimulator.outputs`, and so every synthetic log)
describes the instant of its row. ``imu_lag_steps`` (default 0) reads the model that many
physics steps before each row's time, for a real rig whose IMU reports late.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from finrocket_sim.core.errors import UserError
from finrocket_sim.ident.logdata import LogData
from finrocket_sim.ident.parameters import Case
from finrocket_sim.nonlinear.batch import RigBatch
from finrocket_sim.params.schema import Params

__all__ = ["simulate_log"]


#: physics steps the simulated IMU reports behind its row (see the module docstring)
IMU_LAG_STEPS = 0


def simulate_log(log: LogData, cases: Sequence[Case], base: Params, config: str = "rig",
                 *, imu_lag_steps: int = IMU_LAG_STEPS, nthread: int = 0,
                 initial: np.ndarray | None = None) -> np.ndarray:
    """(ncase, n, 6) noise-free outputs of every case over the log (SI, `OUTPUT_NAMES`
    order); NaN from the sample a simulation diverged at.

    initial: optional (ncase, 2, 3) gimbal angles [rad] and rates [rad/s] each case starts
    from (default: the log's `euler0`, `euler_rates0` for all)."""
    if base.gimbal.euler_order != "zyx":
        raise UserError(f"{base.source}: identification compares the log's 3-2-1 attitude "
                        "with the gimbal angles, which needs gimbal.euler_order zyx")
    n = len(cases)
    # each case its own preset: its model, and its servo's slew limit and range too
    rb = RigBatch(base, config, nsim=n, nthread=nthread, run_params=[c.params for c in cases])
    if initial is None:
        rb.reset(euler=log.euler0, euler_rates=log.euler_rates0, fins=log.fins0)
    else:
        initial = np.asarray(initial, dtype=float)
        rb.reset(euler=initial[:, 0], euler_rates=initial[:, 1], fins=log.fins0)
    rb.set_scales(**{k: np.array([c.scales[k] for c in cases]) for k in cases[0].scales})
    air = np.zeros((n, 3))
    air[:, 0] = -np.array([c.speed for c in cases])  # the free stream, (-v, 0, 0)
    rb.set_air(air)
    ts = float(base.simulation.timestep)
    targets = np.rint(log.t / ts).astype(np.int64)
    gyro_range = base.imu.gyro_range if config == "rig" else np.inf
    out = np.empty((n, len(log), 6))
    for k in range(len(log)):
        read_at = max(int(targets[k]) - imu_lag_steps, 0)
        rb.advance(read_at - rb.steps, strict=False)
        o = rb.outputs()
        out[:, k, :3] = o.euler
        out[:, k, 3:] = np.clip(o.body_rates, -gyro_range, gyro_range)
        rb.advance(int(targets[k]) - rb.steps, strict=False)
        rb.command(log.commands[k])
    # a diverged simulation stops stepping; its samples from then on mean nothing
    out[rb.diverged] = np.nan
    return out
