"""The nonlinear model over a log's own commands: many parameter cases in one batch.

Each case of a batch is one run of the rig plant (`finrocket_sim.runs.loop.RigPlant`: its
own compiled model where a model parameter differs, its own aero scales and air speed).
All of them start from the log's initial state (attitude, rates, fin angles:
`LogData.euler0`; or each its own, where the fit estimates the initial state of a log
that starts moving), advance to each row's time in whole physics steps
(``round(t_k / timestep)``, as the rig's model bank does), are read, and then get that
row's command, held until the next row: the loop's held schedule on the log's time base
(`RigPlant.hold_and_read`).

What is compared with the log is what the IMU would report without its noise: the
attitude (the gimbal's 3-2-1 angles, roll unwrapped) and the body rates clipped to the
gyro's range. Noise is not simulated: the log carries its own.

The IMU lag: the simulated rig's IMU (`RigBatch.outputs`, and so every synthetic log)
describes the instant of its row. ``imu_lag_steps`` (default 0) reads the model that many
physics steps before each row's time, for a real rig whose IMU reports late.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from finrocket_sim.core.errors import UserError
from finrocket_sim.ident.logdata import LogData
from finrocket_sim.ident.parameters import Case
from finrocket_sim.params.schema import Params
from finrocket_sim.runs.loop import RigPlant, RigRun
from finrocket_sim.runs.scenario import InitialState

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
    if initial is None:
        start = [(log.euler0, log.euler_rates0)] * n
    else:
        initial = np.asarray(initial, dtype=float)
        start = [(initial[k, 0], initial[k, 1]) for k in range(n)]
    # each case its own preset (its model, and its servo's slew limit and range too)
    runs = [RigRun(params=c.params, imu_seed=k,
                   initial=InitialState(euler=tuple(e), euler_rates=tuple(r),
                                        fins=tuple(log.fins0)),
                   aero_scales=tuple(c.scales[s] for s in ("fin_lift", "body_lift", "drag")))
            for k, (c, (e, r)) in enumerate(zip(cases, start, strict=True))]
    plant = RigPlant(runs, config=config, air=None, nthread=nthread, strict=False)
    air = np.zeros((n, 3))
    air[:, 0] = -np.array([c.speed for c in cases])  # the free stream, (-v, 0, 0)
    plant.batch.set_air(air)
    ts = float(base.simulation.timestep)
    # row k's command acts from its time on (the model never steps back: a row at or
    # before the one above acts from there); the model is read imu_lag_steps earlier
    reached = np.maximum.accumulate(np.rint(log.t / ts).astype(np.int64))
    reads = np.maximum(reached - imu_lag_steps, np.concatenate([[0], reached[:-1]]))
    euler, _, body_rates = plant.hold_and_read(
        np.broadcast_to(log.commands, (n, *log.commands.shape)), reached, reads)
    gyro_range = base.imu.gyro_range if config == "rig" else np.inf
    out = np.concatenate([euler, np.clip(body_rates, -gyro_range, gyro_range)], axis=2)
    # a diverged simulation stops stepping; its samples from then on mean nothing
    out[plant.diverged] = np.nan
    return out
