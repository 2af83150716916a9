"""One chunk of a sweep's runs on the batch engine: a pure function of (sweep, scenario,
run indices), so a chunk retried anywhere gives the same bytes.

Every run of the chunk is one simulation of a `RigBatch` (its own model, servo limits,
IMU noise and seed, aerodynamic scales and wind): open loop, the scenario's fin commands
plus the run's fin bias, a few engine calls a chunk; closed loop, the controller's
commands through the one loop (`finrocket_sim.runs.loop`), the law stepping inside the
engine (`finrocket_sim.runs.engine_loop`: one engine call per stretch of steps). Run i is
`dispersed_scenario` i flown alone: a run gives the same bits in any chunk.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from finrocket_sim.core.columns import EULER_ANGLES, EULER_RATES, TIME, state_column
from finrocket_sim.core.names import STEP_SIGNAL
from finrocket_sim.core.trajectory import Trajectory
from finrocket_sim.params.presets import check_physics
from finrocket_sim.params.schema import ParamError
from finrocket_sim.runs.engine_loop import state_size
from finrocket_sim.runs.loop import RigPlant, RigRun, Timing, fly, transport_steps
from finrocket_sim.runs.scenario import Scenario
from finrocket_sim.runs.sweep import closed_loop
from finrocket_sim.runs.sweep.spec import RunSpec, Sweep, SweepError, run_seed, run_spec, sample

#: step figures of each collected axis (open loop), in results-table order
FIGURES = ("peak", "peak_time_s", "steady_state", "overshoot_pct", "rise_time_s",
           "settling_time_s")
#: what each run records per sample: attitude and Euler rates
RECORDED = (*EULER_ANGLES, *EULER_RATES)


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


def dispersed_scenario(sweep: Sweep, scenario: Scenario, run: int,
                       spec: RunSpec | None = None) -> Scenario:
    """Run i of the sweep as a scenario of its own: the base scenario with the run's
    preset, aerodynamic scales, fin bias, computation delay and IMU seed (and its air
    speed, where the sweep varies it). `run` of it gives run i's trajectory, bit for bit."""
    if spec is None:
        spec = run_spec(sweep, scenario.params, sample(sweep, scenario.params)[run])
    wind = scenario.wind
    if any(v.key == "air.speed" for v in sweep.variations):
        wind = dataclasses.replace(wind, speed=spec.params.air.speed)
    scales = tuple(float(spec.scales[k]) for k in ("fin_lift", "body_lift", "drag"))
    return dataclasses.replace(scenario, params=spec.params, wind=wind, aero_scales=scales,
                               fin_bias=tuple(float(b) for b in spec.bias),
                               computation_delay=spec.delay, imu_seed=run_seed(sweep, run))


def run_chunk(sweep: Sweep, scenario: Scenario, runs: np.ndarray, *, nthread: int = 0,
              engine: bool = True) -> dict:
    """Simulate the runs (indices) of one chunk together; pure in (sweep, scenario, runs).

    engine: a closed loop runs inside the engine where its controller allows it
    (`finrocket_sim.runs.engine_loop`; the same bits as False, sample by sample).

    Returns {"runs", "samples" (n, ncol), "metrics" (n, nmetric), "diverged" (n,),
    "trajectories" (n, nt, 6) or None, "steps"}.
    """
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
        closed_loop.extra_delay_steps(loop, delays, scenario.timestep, runs, sweep.source,
                                      SweepError)  # a delay below the controller's: one line
    each = [dispersed_scenario(sweep, scenario, int(r), s)
            for r, s in zip(runs, specs, strict=True)]
    times = scenario.times()
    n, per = times.size, scenario.steps_per_sample
    law_state = 0 if loop is None else _law_state(scenario, each, engine)
    plant = RigPlant([RigRun.of(sc) for sc in each], config=scenario.config,
                     air=np.stack([sc.air_velocity(times) for sc in each]), nthread=nthread,
                     strict=False, law_state=law_state)
    disturbance = np.stack([sc.fin_commands(times) + np.asarray(sc.fin_bias) for sc in each])
    if loop is None:
        log = plant.play(disturbance, per, gimbal_only=True)
        rec = np.concatenate([log["euler"], log["euler_rates"]], axis=2)
    else:
        rec, saturation = _fly_closed_loop(loop, scenario, each, plant, disturbance)
    deg = np.degrees(rec)
    deg[plant.diverged] = np.nan
    met = (_open_loop_figures(sweep, scenario, times, deg) if loop is None else
           _closed_loop_figures(loop, times, deg, saturation, plant.diverged))
    keep = deg[:, ::sweep.downsample] if sweep.keep == "trajectories" else None
    return {"runs": runs, "samples": table, "metrics": met,
            "diverged": plant.diverged.copy(), "trajectories": keep,
            "steps": runs.size * (n - 1) * per}


def _law_state(scenario: Scenario, each: list, engine: bool) -> int:
    """The engine-side loop's state size for the chunk's runs (0: sample by sample)."""
    ctl = scenario.new_controller()
    if not engine or not ctl.engine_side:
        return 0
    ts = scenario.timestep
    extra = transport_steps(ctl.delay * ctl.dt, [sc.computation_delay for sc in each], ts)
    return state_size(ctl, ctl.steps_per_sample(ts), int(extra.max()), scenario.params)


def _fly_closed_loop(loop, scenario: Scenario, each: list, plant, disturbance):
    """The runs through the one loop: ((nsim, n, 6) euler and Euler rates, (nsim,)
    saturation time [s]: how long a fin command stands at its limit)."""
    ctl = scenario.new_controller()
    ts = scenario.timestep
    timing = Timing(timestep=ts, controller_steps=ctl.steps_per_sample(ts),
                    sample_steps=scenario.steps_per_sample, samples=scenario.n_samples)
    record = fly(plant, ctl, timing, references=scenario.reference_values(
                     timing.controller_times()), disturbance=disturbance,
                 transport_steps=transport_steps(ctl.delay * ctl.dt,
                                                 [sc.computation_delay for sc in each], ts))
    limits = np.array([min(loop.fin_limit, sc.params.servo.deflection_range)
                       if scenario.config == "rig" else loop.fin_limit for sc in each])
    at_limit = np.abs(record.controller_fins) >= (limits * (1.0 - 1e-12))[:, None, None]
    saturation = np.any(at_limit, axis=2).sum(axis=1) * loop.period
    rec = np.concatenate([record.log["euler"], record.log["euler_rates"]], axis=2)
    return rec, saturation


def _open_loop_figures(sweep, scenario, times, deg) -> np.ndarray:
    from finrocket_sim.runs.runner import axis_summary  # the runner and its models: open loop only

    met = np.full((deg.shape[0], len(metric_columns(sweep))), np.nan)
    for r in range(deg.shape[0]):
        traj = Trajectory(backend="nonlinear", scenario=scenario.name,
                          columns={TIME: times, **{c: deg[r, :, k]
                                                    for k, c in enumerate(RECORDED)}})
        row = []
        for axis in sweep.axes:
            s = axis_summary(traj, axis)
            row += [np.nan if s.get(f) is None else float(s[f]) for f in FIGURES]
        met[r] = row
    return met


def _closed_loop_figures(loop, times, deg, saturation, diverged) -> np.ndarray:
    k = RECORDED.index(STEP_SIGNAL[loop.axis] if loop.signal != "phi" else state_column("phi"))
    met = np.full((deg.shape[0], len(loop.columns())), np.nan)
    for r in range(deg.shape[0]):
        if not diverged[r]:
            met[r] = [*closed_loop.figures(loop, times, deg[:, :, k][r]), saturation[r]]
    return met
