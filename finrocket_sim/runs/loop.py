"""The sampled-data loop of every closed-loop run (being unified)."""

from __future__ import annotations

import numpy as np


def fly(rb, loop,  scenario, air_world: np.ndarray, offsets: np.ndarray,
        extra: np.ndarray, limits: np.ndarray, rec: np.ndarray) -> np.ndarray:
    """Fly the controller on the batch through the scenario, recording into rec.

    air_world: (nsim, n, 3) wind per run and sample; offsets: (nsim, n, 4) fin commands
    added at the servo (scenario inputs, bias); extra: (nsim,) transport delays [steps];
    limits: (nsim,) the fin limit of each run [rad]; rec: (nsim, n, 6) euler and Euler
    rates. Returns (nsim,) saturation time [s].
    """
    ctl = scenario.new_controller()
    nsim, n = rec.shape[0], rec.shape[1]
    # at least two rows: numpy's matrix product takes another route for a single row
    # (matrix-vector), whose rounding differs, and a run must not depend on its chunk
    pad = max(0, 2 - nsim)
    ctl.reset(batch=nsim + pad)
    m, per = loop.samples_per_update, scenario.steps_per_sample
    period_steps = m * per
    r = loop.reference().values(scenario.times())
    nupd = (n - 1) // m + 1
    hist = np.empty((nsim, nupd + 1, 4))  # controller outputs; [0]: before the first
    hist[:, 0] = rb.held_command()
    rows = np.arange(nsim)[:, None]
    at_limit = np.zeros(nsim)
    lim = (limits * (1.0 - 1e-12))[:, None]
    for i in range(n):
        rb.set_wind(air_world[:, i])
        o = rb.outputs()
        rec[:, i, :3] = o.euler
        rec[:, i, 3:] = o.euler_rates
        if i % m == 0:
            meas = np.hstack([o.imu_euler, o.imu_gyro, o.fin_angles])
            if pad:
                meas = np.vstack([meas, meas[-1:].repeat(pad, axis=0)])
            fins = ctl.update(meas, {loop.signal: r[i]})[:nsim]
            fins = np.where(rb.diverged[:, None] | ~np.isfinite(fins), 0.0, fins)
            hist[:, i // m + 1] = fins
            at_limit += np.any(np.abs(fins) >= lim, axis=1)
        if i < n - 1:
            steps = i * per + np.arange(per)
            j = (steps[None, :] - extra[:, None]) // period_steps  # output on the servo
            rb.advance(per, strict=False, commands=hist[rows, j + 1] + offsets[:, i, None, :])
    return at_limit * loop.period


