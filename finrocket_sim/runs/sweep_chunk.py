"""One chunk of a sweep's runs on the batch engine: a pure function of (sweep, scenario,
run indices), so a chunk retried anywhere gives the same bytes.

Every run of the chunk is one simulation of a `RigBatch` (its own model, servo limits,
IMU noise and seed, aerodynamic scales and wind), advanced one engine call per scenario
sample: open loop, the scenario's fin commands plus the run's fin bias; closed loop, the
controller's commands (`finrocket_sim.runs.sweep_loop`).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from finrocket_sim.core.names import STEP_SIGNAL
from finrocket_sim.core.trajectory import Trajectory
from finrocket_sim.params.presets import check_physics
from finrocket_sim.params.schema import ParamError
from finrocket_sim.runs import loop as sampled_loop
from finrocket_sim.runs import sweep_loop
from finrocket_sim.runs.sweep import Sweep, SweepError, run_seed, run_spec, sample

#: step figures of each collected axis (open loop), in results-table order
FIGURES = ("peak", "peak_time_s", "steady_state", "overshoot_pct", "rise_time_s",
           "settling_time_s")
#: what each run records per sample: attitude and Euler rates
RECORDED = ("phi_deg", "theta_deg", "psi_deg", "phidot_deg_s", "thetadot_deg_s",
            "psidot_deg_s")


def metric_columns(sweep: Sweep) -> list[str]:
    """Results-table metric columns, with units: the closed-loop figures of the reference
    axis, or the step figures of each collected axis."""
    if sweep.closed_loop is not None:
        return sweep.closed_loop.columns()
    cols = []
    for axis in sweep.axes:
        unit = "deg_s" if STEP_SIGNAL[axis].endswith("_deg_s") else "deg"
        for fig in FIGURES:
            suffix = "" if fig.endswith(("_s", "_pct")) else f"_{unit}"
            cols.append(f"{axis}_{fig}{suffix}")
    return cols


def run_chunk(sweep: Sweep, scenario, runs: np.ndarray, *, nthread: int = 0) -> dict:
    """Simulate the runs (indices) of one chunk together; pure in (sweep, scenario, runs).

    Returns {"runs", "samples" (n, ncol), "metrics" (n, nmetric), "diverged" (n,),
    "trajectories" (n, nt, 6) or None, "steps"}.
    """
    import mujoco  # the engine: only where runs run

    from finrocket_sim.nonlinear.batch import RigBatch

    runs = np.asarray(runs, dtype=np.int64)
    table = sample(sweep, scenario.params)[runs]
    specs = [run_spec(sweep, scenario.params, row) for row in table]
    for r, s in zip(runs, specs, strict=True):
        try:
            check_physics(s.params)
        except ParamError as exc:
            raise SweepError(f"{sweep.source}: run {r} draws a rig that is not physical "
                             f"({exc}); narrow the distributions in 'vary'") from None
    loop = sweep.closed_loop
    if loop is not None:
        delays = [loop.design_delay if s.delay is None else s.delay for s in specs]
        extra = sweep_loop.extra_delay_steps(loop, delays, scenario.timestep, runs,
                                             sweep.source, SweepError)
    rb = RigBatch(scenario.params, scenario.config, nsim=runs.size, nthread=nthread,
                  seeds=[run_seed(sweep, int(r)) for r in runs],
                  run_params=[s.params for s in specs])
    ini = scenario.initial
    rb.reset(euler=ini.euler, euler_rates=ini.euler_rates, fins=ini.fins)
    rb.set_scales(**{k: np.array([s.scales[k] for s in specs]) for k in specs[0].scales})
    times = scenario.times()
    cmds = scenario.fin_commands()
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, rb.model.body("tunnel").quat)
    # each run's tunnel air: the scenario's wind (seeded turbulence), at the run's air.speed
    # where the sweep varies it, turned into the world frame as the runner does
    varies_speed = any(v.key == "air.speed" for v in sweep.variations)
    air = np.stack([dataclasses.replace(
        scenario.wind, speed=s.params.air.speed if varies_speed else scenario.wind.speed
    ).air_velocity(times, scenario.rngs()[0]) @ rot.reshape(3, 3).T for s in specs])
    bias = np.stack([s.bias for s in specs])
    n, per = times.size, scenario.steps_per_sample
    rec = np.empty((runs.size, n, 6))
    if loop is None:
        rec[:] = rb.play(cmds[None] + bias[:, None], air, per, strict=False)
    else:
        limits = np.array([min(loop.fin_limit, s.params.servo.deflection_range)
                           if scenario.config == "rig" else loop.fin_limit for s in specs])
        saturation = sampled_loop.fly(rb, loop, scenario, air, cmds[None] + bias[:, None],
                                    extra, limits, rec)
    deg = np.degrees(rec)
    deg[rb.diverged] = np.nan
    met = (_open_loop_figures(sweep, scenario, times, deg) if loop is None else
           _closed_loop_figures(loop, times, deg, saturation, rb.diverged))
    keep = deg[:, ::sweep.downsample] if sweep.keep == "trajectories" else None
    return {"runs": runs, "samples": table, "metrics": met, "diverged": rb.diverged.copy(),
            "trajectories": keep, "steps": runs.size * (n - 1) * per}


def _open_loop_figures(sweep, scenario, times, deg) -> np.ndarray:
    from finrocket_sim.runs.runner import axis_summary  # the runner and its models: open loop only

    met = np.full((deg.shape[0], len(metric_columns(sweep))), np.nan)
    for r in range(deg.shape[0]):
        traj = Trajectory(backend="nonlinear", scenario=scenario.name,
                          columns={"t_s": times, **{c: deg[r, :, k]
                                                    for k, c in enumerate(RECORDED)}})
        row = []
        for axis in sweep.axes:
            s = axis_summary(traj, axis)
            row += [np.nan if s.get(f) is None else float(s[f]) for f in FIGURES]
        met[r] = row
    return met


def _closed_loop_figures(loop, times, deg, saturation, diverged) -> np.ndarray:
    k = RECORDED.index(STEP_SIGNAL[loop.axis] if loop.signal != "phi" else "phi_deg")
    met = np.full((deg.shape[0], len(loop.columns())), np.nan)
    for r in range(deg.shape[0]):
        if not diverged[r]:
            met[r] = [*sweep_loop.figures(loop, times, deg[:, :, k][r]), saturation[r]]
    return met
