"""Closed-loop runs: a `Controller` flying a plant, tracking reference signals.

Plants (``PLANTS``):

- ``linear``: the paper's analytic model (`finrocket_sim.linear.model.linear_model`) as a
  sampled-data system: the continuous plant holds each fin command between events (a
  controller sample, an output sample), which the zero-order hold
  (`finrocket_sim.linear.discrete.zoh`) makes exact. The controller is given the plant's
  Euler angles and the body rates the 3-2-1 kinematics make of its Euler rates (the
  controller turns them back exactly).
- ``ideal`` and ``rig``: the MuJoCo rig (`finrocket_sim.runs.loop.RigPlant`, a batch of one)
  in that configuration; the controller reads the IMU (attitude and gyro: noisy and
  saturating in ``rig``) and the measured fin angles.

Timing, the same on every plant and in every sweep: the one loop's rule
(`finrocket_sim.runs.loop`). The open-loop inputs of a scenario are disturbances added to
the controller's command, sampled at the output samples and held, like the wind; sample i
of the trajectory is the state at t_i and the command held from t_i.

Columns: ``t_s``; ``delta1_deg``..``delta4_deg`` (the fin command applied: controller plus
disturbance); the true ``phi_deg, theta_deg, psi_deg`` and ``phidot_deg_s, thetadot_deg_s,
psidot_deg_s``; ``ref_<signal>`` and ``err_<signal>`` (reference minus true value) for every
tracked signal (``theta_deg``, ``psi_deg``, and ``phi_deg`` or ``phidot_deg_s``); the
channel commands the controller applies, ``U_theta_deg, U_psi_deg, U_phi_deg``. The rig
plants add ``fin1_deg``..``fin4_deg`` (actual), ``p_deg_s, q_deg_s, r_deg_s``, the IMU's
``imu_*`` columns and the air (``air_speed_m_s, wind_v_m_s, wind_w_m_s``).

`run_closed_loop` flies a controller on a plant from Python; `fly_scenario` flies a
closed-loop scenario (``controller:`` and ``references:``) on the ``linear`` or the
``nonlinear`` backend, and is what the runner's backends call for one.
"""

from __future__ import annotations

import math

import numpy as np

from finrocket_sim.control.interface import Controller
from finrocket_sim.core.columns import (
    TIME,
    error_column,
    reference_column,
    state_column,
)
from finrocket_sim.core.trajectory import FrameRecord, Trajectory
from finrocket_sim.params.schema import Params
from finrocket_sim.runs.engine_loop import state_size
from finrocket_sim.runs.loop import (
    Actuator,
    LinearPlant,
    RigPlant,
    RigRun,
    Timing,
    fly,
    trajectory_columns,
    transport_steps,
)
from finrocket_sim.runs.notes import linear_notes, rig_notes
from finrocket_sim.runs.scenario import InitialState, Scenario, frame_steps, reference_values

__all__ = ["PLANTS", "fly_scenario", "run_closed_loop"]

PLANTS = ("linear", "ideal", "rig")


def run_closed_loop(controller: Controller, params: Params, plant: str = "linear",
                    references=(), duration: float = 5.0, *, seed: int = 0,
                    euler=(0.0, 0.0, 0.0), actuator: Actuator | None = None) -> Trajectory:
    """Fly `controller` on `plant` for `duration` [s], sampled at its own rate.

    references: `finrocket_sim.runs.scenario.ReferenceTerm` terms; euler: initial gimbal
    angles (phi, theta, psi) [rad]; actuator: see `Actuator`.
    """
    if plant not in PLANTS:
        raise ValueError(f"plant must be one of {', '.join(PLANTS)}, got {plant!r}")
    controller.reset()
    cols, meta, _ = _fly(controller, params, plant, duration=duration,
                         sample_period=controller.dt, references=tuple(references), seed=seed,
                         initial=InitialState(euler=tuple(euler)), actuator=actuator)
    meta["plant"] = plant
    return Trajectory(backend=f"closed_loop_{plant}", scenario=controller.name, columns=cols,
                      meta=meta)


def fly_scenario(scenario: Scenario, backend: str = "linear", *, fps: float | None = None,
                 progress=None, engine: bool = True) -> tuple[Trajectory, FrameRecord | None]:
    """Fly a closed-loop scenario on the ``linear`` or ``nonlinear`` backend.

    fps: also record the rig's pose at frame times k / fps (nonlinear only), between the
    same physics steps as without recording; engine: see `_fly`. Returns (trajectory,
    frames or None).
    """
    # MuJoCo's SimulationDiverged: the nonlinear backend imports the simulator anyway
    from finrocket_sim.nonlinear.readouts import SimulationDiverged

    if backend not in ("linear", "nonlinear"):
        raise ValueError(f"backend must be linear or nonlinear, got {backend!r}")
    plant = "linear" if backend == "linear" else scenario.config
    if fps is not None and plant == "linear":
        raise ValueError("frames are recorded on the nonlinear backend only")
    times = scenario.times()
    rng, imu_seed = scenario.rngs()
    air = None if plant == "linear" else scenario.wind.air_velocity(times, rng)
    try:
        cols, meta, frames = _fly(
            scenario.new_controller(), scenario.params, plant, duration=scenario.duration,
            sample_period=scenario.sample_period, references=scenario.references,
            disturbance=scenario.fin_commands(times) + np.asarray(scenario.fin_bias),
            air=air, seed=imu_seed,
            initial=scenario.initial, speed=scenario.mean_air_speed(), fps=fps,
            progress=progress, scenario=scenario, engine=engine)
    except SimulationDiverged as exc:
        raise SimulationDiverged(f"scenario '{scenario.name}', {backend} backend "
                                 f"({plant}), closed loop: {exc}") from exc
    notes = (linear_notes(scenario, scenario.mean_air_speed()) if plant == "linear"
             else rig_notes(scenario, cols, meta))
    meta["mean_air_speed_m_s"] = scenario.mean_air_speed()
    traj = Trajectory(backend=backend, scenario=scenario.name, columns=cols,
                      notes=tuple(notes), meta=meta)
    return traj, frames


# ---------------------------------------------------------------------------------------
def _fly(controller: Controller, params: Params, plant: str, *, duration: float,
         sample_period: float, references=(), disturbance=None, air=None, seed: int = 0,
         initial: InitialState | None = None, speed: float | None = None,
         actuator: Actuator | None = None, fps: float | None = None, progress=None,
         scenario: Scenario | None = None, engine: bool = True):
    """One closed-loop run through the one loop (`finrocket_sim.runs.loop`): (columns,
    meta, frames). scenario, when given, supplies the rig run (its draws: scales, fin bias,
    computation delay, IMU seed). engine: on the rig, the loop inside the engine where the
    controller allows it (`finrocket_sim.runs.engine_loop`); False: sample by sample."""
    initial = InitialState() if initial is None else initial
    ts = params.simulation.timestep
    timing = Timing(timestep=ts, controller_steps=controller.steps_per_sample(ts),
                    sample_steps=int(round(sample_period / ts)),
                    samples=int(round(duration / sample_period)) + 1)
    tracked = controller.reference_names
    refs = reference_values(references, tracked, timing.controller_times())
    n = timing.samples
    dist = np.zeros((n, 4)) if disturbance is None else np.asarray(disturbance, dtype=float)
    delays = [None if scenario is None else scenario.computation_delay]
    extra = transport_steps(controller.delay * controller.dt, delays, ts)
    if extra[0] < 0:
        raise ValueError(f"a computation delay of {delays[0] * 1e3:g} ms is below the "
                         f"controller's own {controller.delay * controller.dt * 1e3:g} ms")
    frames = None
    if plant == "linear":
        block = 1 if actuator is not None else math.gcd(timing.controller_steps,
                                                        timing.sample_steps, int(extra[0]))
        plant_ = LinearPlant(params, block=block, euler=initial.euler,
                             euler_rates=initial.euler_rates, speed=speed)
    else:
        run = (RigRun.of(scenario) if scenario is not None
               else RigRun(params=params, imu_seed=seed, initial=initial))
        if fps is not None:
            if fps * ts > 1.0:
                raise ValueError(f"fps {fps:g} exceeds the physics rate {1 / ts:g} Hz")
            fidx, fsteps = frame_steps(duration, fps, ts)
        law_state = (state_size(controller, timing.controller_steps, int(extra[0]), params)
                     if engine and actuator is None and controller.engine_side else 0)
        plant_ = RigPlant([run], config=plant, air=None if air is None else air[None],
                          nthread=1, frame_steps=None if fps is None else fsteps,
                          law_state=law_state)
    rec = fly(plant_, controller, timing, references=refs, disturbance=dist[None],
              transport_steps=extra, actuator=actuator, progress=progress)
    log = {k: v[0] for k, v in rec.log.items()}
    t_out = timing.sample_times()
    cols = {TIME: t_out, **trajectory_columns(log, None if air is None else np.asarray(air))}
    for name, r in reference_values(references, tracked, t_out).items():
        col = state_column(name)
        cols[reference_column(col)] = np.degrees(r)
        cols[error_column(col)] = np.degrees(r) - cols[col]
    meta = {"closed_loop": {"controller": controller.name, "kind": controller.law.kind,
                            "controller_rate_hz": 1.0 / controller.dt,
                            "delay_samples": controller.delay, "tracked": list(tracked),
                            "roll_mode": controller.law.roll_mode,
                            "faulted": rec.faulted is not None and bool(rec.faulted[0])},
            "timestep_s": ts, "steps_per_sample": timing.sample_steps,
            "steps_per_controller_sample": timing.controller_steps, **plant_.meta}
    if plant != "linear" and fps is not None:
        m = plant_.batch.model
        frames = FrameRecord(fps=float(fps), timestep=ts, frame_index=fidx, steps=fsteps,
                             times=fsteps * ts, qpos=plant_.frames_qpos[0],
                             joints=tuple(m.joint(j).name for j in range(m.njnt)),
                             config=plant)
    return cols, meta, frames
