"""The sampled-data loop: one controller flying a batch of plants, the one timing rule.

Every closed loop the project flies goes through `fly`: a closed-loop `run` (a batch of
one), the runs of a closed-loop sweep chunk, the margin bisection's perturbed runs. A plant
is anything with the `Plant` methods: `LinearPlant` (the paper's model, zero-order hold)
and `RigPlant` (the MuJoCo rig, `finrocket_sim.nonlinear.batch.RigBatch`).

The timing rule (`Timing`), in physics steps of the preset's time step:

- the controller samples at every multiple of ``controller_steps`` (its period, a whole
  number of physics steps); its own computation delay is its delay line (``delay``
  samples, inside `finrocket_sim.control.interface.Controller`);
- outputs are sampled at every multiple of ``sample_steps``; the scenario's open-loop
  inputs (disturbances) and its wind are sampled there and held;
- the plant is measured once at each instant that is a controller or an output sample
  (one IMU noise draw an instant); on a clock that is read (the real-time drive), a sample
  is taken in the first cycle at or after its time (`ClockSampler`);
- a run's transport delay of e physics steps (a computation delay that is not a whole
  number of controller periods): the servo command over physics step s is the output of
  controller sample floor((s - e) / controller_steps), the one held before the first
  sample while s < e; the disturbance of output sample floor(s / sample_steps) adds to it.

Saturation and anti-windup are the controller's (one place, `Controller.update`); a run
that diverged (non-strict plants) gets zero fin commands from then on.

Every product in a batch is computed a row at a time in one fixed order
(`finrocket_sim.core.linalg.rows_times`), so a run gives the same bits alone or in a batch
of any size, at any thread count and with any BLAS.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from finrocket_sim.control.interface import Controller, body_rates_from_euler
from finrocket_sim.core.columns import (
    AIR,
    BODY_RATES,
    CHANNEL_COMMANDS,
    EULER_ANGLES,
    EULER_RATES,
    FIN_ANGLES,
    FIN_COMMANDS,
    IMU_ANGLES,
    IMU_RATES,
)
from finrocket_sim.core.linalg import rows_times
from finrocket_sim.core.names import STATE_NAMES
from finrocket_sim.linear.discrete import zoh
from finrocket_sim.linear.model import linear_model
from finrocket_sim.params.schema import Params
from finrocket_sim.runs.scenario import InitialState, Scenario

__all__ = ["ClockSampler", "LinearPlant", "LoopRecord", "Plant", "RigPlant", "RigRun",
           "Timing", "fly", "in_engine", "trajectory_columns", "transport_steps"]

_S = {n: i for i, n in enumerate(STATE_NAMES)}
_ANG = [_S["phi"], _S["theta"], _S["psi"]]
_RATES = [_S["phidot"], _S["thetadot"], _S["psidot"]]
#: an actuator between the controller and the plant, called once per physics step with
#: the (nsim, 4) fin commands [rad] (a loop-breaking test: delay or gain on a channel)
Actuator = Callable[[np.ndarray], np.ndarray]


@dataclass(frozen=True)
class Timing:
    """The loop's clock, in physics steps (module docstring)."""

    timestep: float  # physics step [s]
    controller_steps: int  # physics steps per controller sample
    sample_steps: int  # physics steps per output sample
    samples: int  # output samples i = 0 ... samples - 1

    def __post_init__(self):
        if self.controller_steps < 1 or self.sample_steps < 1 or self.samples < 1:
            raise ValueError(f"a loop needs whole positive periods and samples, got {self}")

    @property
    def total_steps(self) -> int:
        return (self.samples - 1) * self.sample_steps

    @property
    def updates(self) -> int:
        """Controller samples from t = 0 to the end."""
        return self.total_steps // self.controller_steps + 1

    def sample_times(self) -> np.ndarray:
        return np.arange(self.samples) * self.sample_steps * self.timestep

    def controller_times(self) -> np.ndarray:
        return np.arange(self.updates) * self.controller_steps * self.timestep

    def instants(self) -> list[int]:
        """The physics steps at which the plant is measured: controller or output samples."""
        total = self.total_steps
        return sorted(set(range(0, total + 1, self.controller_steps))
                      | set(range(0, total + 1, self.sample_steps)))


class ClockSampler:
    """The controller's sampling rule on a clock that is read, not counted in physics steps
    (the real-time drive, whose cycles are finer than the controller's and jitter): sample k
    is due at k period and taken in the first cycle at or after it."""

    #: a sample due at exactly k period is taken despite the clock's round-off [s]
    EPS = 1e-9

    def __init__(self, period: float):
        self.period = float(period)
        self.k = 0  # the next sample

    def due(self, t: float) -> bool:
        return t >= self.k * self.period - self.EPS

    def take(self, t: float) -> None:
        """A sample is taken at t: the next is the first after it."""
        self.k = int(math.floor(t / self.period + self.EPS)) + 1


class Measured:
    """One measurement of a batch: the controller's rows and what the record keeps."""

    def __init__(self, rows: np.ndarray, log: dict):
        self.rows, self.log = rows, log


class Plant(Protocol):
    """What `fly` needs of a plant of ``nsim`` runs."""

    nsim: int
    diverged: np.ndarray  # (nsim,) bool

    def held_command(self) -> np.ndarray:
        """(nsim, 4) the fin commands held before the first controller sample [rad]."""

    def hold_sample(self, i: int) -> None:
        """Output sample i begins: take up its wind (or whatever else is held from it)."""

    def measure(self) -> Measured:
        """The measurement now: rows (nsim, nmeas) for the controller, and the log."""

    def advance(self, commands: np.ndarray) -> None:
        """Step (nsim, nstep, 4) fin commands [rad], one per physics step."""


@dataclass
class LoopRecord:
    """What a loop recorded, SI units, every array with a leading batch axis (nsim, ...).

    log: at every output sample, the plant's log entries (``euler``, ``euler_rates`` and,
    on the rig, ``body_rates``, ``fin_angles``, ``imu_gyro``, ``imu_euler``), each
    (nsim, samples, k); ``fins`` the servo commands over the step from each sample
    (controller, transport delay and disturbance), ``U`` the channel commands being
    applied. controller_fins: (nsim, updates, 4) what each controller sample returned.
    """

    log: dict
    controller_fins: np.ndarray
    diverged: np.ndarray
    #: (nsim,) runs whose compiled controller returned a bad command (fins neutral since)
    faulted: np.ndarray | None = None


def fly(plant: Plant, controller: Controller, timing: Timing, *, references: dict,
        disturbance: np.ndarray | None = None, transport_steps=None,
        actuator: Actuator | None = None, progress=None) -> LoopRecord:
    """Fly `controller` on `plant` by the timing rule (module docstring).

    references: name -> (updates,) reference at each controller sample [rad or rad/s];
    disturbance: (nsim or 1, samples, 4) fin commands added at the servo [rad];
    transport_steps: (nsim,) transport delays [physics steps] (None: none);
    progress: called with the fraction done.
    """
    nsim, cs, ss = plant.nsim, timing.controller_steps, timing.sample_steps
    total, n = timing.total_steps, timing.samples
    extra = (np.zeros(nsim, dtype=np.int64) if transport_steps is None
             else np.asarray(transport_steps, dtype=np.int64))
    if extra.shape != (nsim,) or np.any(extra < 0):
        raise ValueError(f"transport delays must be (nsim,) whole steps >= 0, got {extra}")
    dist = (np.zeros((1, n, 4)) if disturbance is None
            else np.asarray(disturbance, dtype=float).reshape(-1, n, 4))
    controller.reset(batch=nsim)
    if actuator is None and in_engine(plant, controller, timing, extra):
        from finrocket_sim.runs.engine_loop import fly_in_engine  # the rig's engine-side loop

        return LoopRecord(**fly_in_engine(plant, controller, timing, references=references,
                                          disturbance=dist, extra=extra, progress=progress))
    hist = np.empty((nsim, timing.updates + 1, 4))  # controller outputs; [0]: before the first
    hist[:, 0] = plant.held_command()
    rows = np.arange(nsim)[:, None]
    log: dict = {}
    every = max(1, n // 200)
    instants = timing.instants()
    for idx, step in enumerate(instants):
        i, at_sample = divmod(step, ss)
        at_sample = at_sample == 0
        if at_sample:
            plant.hold_sample(i)
        meas = plant.measure()
        if step % cs == 0:
            k = step // cs
            fins = controller.update(meas.rows, {name: v[k] for name, v in references.items()})
            # a run that diverged (or a law that did) commands nothing more
            hist[:, k + 1] = np.where(plant.diverged[:, None] | ~np.isfinite(fins), 0.0, fins)
        until = instants[idx + 1] if step < total else step + 1
        steps = np.arange(step, until)
        # the controller sample whose output drives each step; 0: the command held before
        # the first (a delay longer than a period reaches back past it)
        commands = hist[rows, np.maximum((steps[None, :] - extra[:, None]) // cs + 1, 0)]
        if actuator is not None:
            commands = np.stack([actuator(commands[:, j]) for j in range(steps.size)], axis=1)
        commands = commands + dist[:, steps // ss]
        if at_sample:
            _append(log, fins=commands[:, 0], U=controller.last["U_applied"], **meas.log)
            if progress is not None and i % every == 0:
                progress(i / max(n - 1, 1))
        if step < total:
            plant.advance(commands)
    if progress is not None:
        progress(1.0)
    faulted = getattr(controller, "faulted", None)  # a compiled controller's
    return LoopRecord(log={k: np.stack(v, axis=1) for k, v in log.items()},
                      controller_fins=hist[:, 1:].copy(), diverged=plant.diverged.copy(),
                      faulted=None if faulted is None else faulted.copy())


def in_engine(plant, controller, timing: Timing, extra: np.ndarray) -> bool:
    """Whether `fly` runs the loop inside the engine (`finrocket_sim.runs.engine_loop`): a
    rig built for it (`RigPlant` with ``law_state``, not stepped yet) and a controller the
    engine can step (a linear law, or a compiled one); else the per-sample path."""
    if not isinstance(plant, RigPlant) or not plant.batch.law_state or plant.batch.steps:
        return False
    if not getattr(controller, "engine_side", False):
        return False
    from finrocket_sim.runs.engine_loop import state_size

    need = state_size(controller, timing.controller_steps, int(extra.max(initial=0)),
                      plant.batch.params)
    return need <= plant.batch.law_state


def transport_steps(own_delay: float, delays, timestep: float) -> np.ndarray:
    """Each run's transport delay [physics steps]: its computation delay [s] (None: the
    controller's own, own_delay = ``delay`` periods of its delay line) beyond the
    controller's own, rounded (negative: a delay the controller cannot have)."""
    d = np.array([own_delay if x is None else x for x in delays], dtype=float)
    return np.rint((d - own_delay) / timestep).astype(np.int64)


#: the log entries each block of trajectory columns is read from, in file order
_BLOCKS = (("fins", FIN_COMMANDS), ("euler", EULER_ANGLES), ("euler_rates", EULER_RATES))
_RIG_BLOCKS = (("body_rates", BODY_RATES), ("fin_angles", FIN_ANGLES),
               ("imu_gyro", IMU_RATES), ("imu_euler", IMU_ANGLES))


def trajectory_columns(log: dict, air: np.ndarray | None) -> dict:
    """The trajectory columns (`finrocket_sim.core.columns`) of one run's log (each entry
    (samples, ...), SI) in the user's units: fin commands, gimbal angles and rates; on the
    rig the body rates, fin angles, IMU and (air (samples, 3) in tunnel axes, given) the
    air; in closed loop the channel commands applied."""
    rig = "body_rates" in log
    cols = {}
    for key, names in (*_BLOCKS, *(_RIG_BLOCKS if rig else ())):
        for i, name in enumerate(names):
            cols[name] = np.degrees(log[key][:, i])
    if rig and air is not None:
        air_speed, wind_v, wind_w = AIR
        cols[air_speed] = -air[:, 0]
        cols[wind_v], cols[wind_w] = air[:, 1], air[:, 2]
    if "U" in log:
        for i, name in enumerate(CHANNEL_COMMANDS):
            cols[name] = np.degrees(log["U"][:, i])
    return cols


def _append(log: dict, **values) -> None:
    # no copies: every value is a fresh array (a read-out, a slice of new commands, the
    # controller's newest diagnostics) that nothing writes to afterwards
    for key, v in values.items():
        log.setdefault(key, []).append(v)


# ---------------------------------------------------------------------------------------
class LinearPlant:
    """The paper's linear model as a sampled-data plant of nsim runs, advanced in blocks of
    ``block`` physics steps over which every command is held (the zero-order hold of the
    block is exact). The controller is given the Euler angles and the body rates the 3-2-1
    kinematics make of the Euler rates (it turns them back exactly)."""

    def __init__(self, params: Params, *, block: int, nsim: int = 1, euler=(0.0, 0.0, 0.0),
                 euler_rates=(0.0, 0.0, 0.0), speed: float | None = None):
        self.model = linear_model(params, speed=speed)
        dt = block * params.simulation.timestep
        ad, bd = zoh(self.model.A, self.model.B, dt)
        self._step = np.hstack([ad, bd])  # x[k+1] = [Ad Bd] (x[k], u[k])
        self.block, self.nsim = block, nsim
        self.x = np.zeros((nsim, len(STATE_NAMES)))
        self.x[:, _ANG] = euler
        self.x[:, _RATES] = euler_rates
        self.diverged = np.zeros(nsim, dtype=bool)
        self.meta = {"air_speed_m_s": self.model.speed,
                     "discretisation": f"zero-order hold at {dt:g} s"}

    def held_command(self) -> np.ndarray:
        return np.zeros((self.nsim, 4))

    def hold_sample(self, i: int) -> None:
        pass

    def measure(self) -> Measured:
        e, er = self.x[:, _ANG].copy(), self.x[:, _RATES].copy()
        return Measured(np.concatenate([e, body_rates_from_euler(e, er)], axis=1),
                        {"euler": e, "euler_rates": er})

    def advance(self, commands: np.ndarray) -> None:
        nstep = commands.shape[1]
        if nstep % self.block:
            raise ValueError(f"the linear plant steps in blocks of {self.block}, got {nstep}")
        for j in range(0, nstep, self.block):
            self.x = rows_times(np.hstack([self.x, commands[:, j]]), self._step)


@dataclass(frozen=True)
class RigRun:
    """One run of a rig plant: its preset, IMU noise seed, initial state and aerodynamic
    coefficient scales (fin lift, body lift, drag)."""

    params: Params
    imu_seed: int
    initial: InitialState = InitialState()
    aero_scales: tuple = (1.0, 1.0, 1.0)

    @classmethod
    def of(cls, scenario: Scenario) -> RigRun:
        return cls(params=scenario.params, imu_seed=scenario.rngs()[1],
                   initial=scenario.initial, aero_scales=tuple(scenario.aero_scales))


class RigPlant:
    """The MuJoCo rig as a plant: one `RigBatch` simulation per run, each with its own
    preset, aerodynamic scales, initial state, IMU seed and tunnel air (samples, 3); the
    controller reads the IMU (attitude, gyro) and the measured fin angles.

    frame_steps: physics steps whose full state (qpos) is kept for a video (`frames`).
    law_state: the engine-side loop's state size (`finrocket_sim.runs.engine_loop.
    state_size`; 0: the loop runs sample by sample from Python).
    """

    def __init__(self, runs: list[RigRun], *, config: str, air: np.ndarray | None,
                 nthread: int = 0, strict: bool = True, frame_steps=None, law_state: int = 0):
        # heavy (MuJoCo): only for the rig plants
        from finrocket_sim.nonlinear.batch import RigBatch

        first = runs[0]
        self.nsim = len(runs)
        self.batch = RigBatch(first.params, config, nsim=self.nsim, nthread=nthread,
                              seeds=[r.imu_seed for r in runs],
                              run_params=[r.params for r in runs], law_state=law_state)
        self.batch.reset(euler=np.array([r.initial.euler for r in runs]),
                         euler_rates=np.array([r.initial.euler_rates for r in runs]),
                         fins=np.array([r.initial.fins for r in runs]))
        scales = np.array([r.aero_scales for r in runs], dtype=float)
        self.batch.set_scales(fin_lift=scales[:, 0], body_lift=scales[:, 1],
                              drag=scales[:, 2])
        self.air = None if air is None else np.asarray(air, dtype=float)
        self.strict = strict
        self.frame_steps = (np.zeros(0, dtype=np.int64) if frame_steps is None
                            else np.asarray(frame_steps, dtype=np.int64))
        self.frames_qpos = np.empty((self.nsim, self.frame_steps.size, self.batch.model.nq))
        self.frames_qpos[:, self.frame_steps == 0] = self.batch.qpos()[:, None]
        self.meta = {"config": config, "integrator": first.params.simulation.integrator}

    @property
    def diverged(self) -> np.ndarray:
        return self.batch.diverged

    def held_command(self) -> np.ndarray:
        return self.batch.held_command()

    def hold_sample(self, i: int) -> None:
        # no air given: the preset's free stream, as built; a steady tunnel is set once
        if self.air is not None and (i == 0 or not np.array_equal(self.air[:, i],
                                                                  self.air[:, i - 1])):
            self.batch.set_air(self.air[:, i])

    def measure(self) -> Measured:
        o = self.batch.outputs()
        log = {"euler": o.euler, "euler_rates": o.euler_rates, "body_rates": o.body_rates,
               "fin_angles": o.fin_angles, "imu_gyro": o.imu_gyro, "imu_euler": o.imu_euler}
        return Measured(np.hstack([o.imu_euler, o.imu_gyro, o.fin_angles]), log)

    def advance(self, commands: np.ndarray, *, record: bool = False):
        """Step the commands; record: return the states after every step (qpos, qvel)."""
        start, nstep = self.batch.steps, commands.shape[1]
        here = (self.frame_steps > start) & (self.frame_steps <= start + nstep)
        rec = self.batch.advance(nstep, strict=self.strict, commands=commands,
                                 record=record or bool(here.any()))
        if rec is not None:
            self.record_frames(start, rec[0])
        return rec

    def record_frames(self, start: int, qpos: np.ndarray) -> None:
        """Keep the frames among the states (nsim, nstep, nq) after steps start + 1 ..."""
        here = (self.frame_steps > start) & (self.frame_steps <= start + qpos.shape[1])
        self.frames_qpos[:, here] = qpos[:, self.frame_steps[here] - start - 1]

    def play(self, schedule: np.ndarray, sample_steps: int, *, progress=None,
             gimbal_only: bool = False) -> dict:
        """An open loop: the schedule (nsim, n, 4) [rad], sample i's command held for
        sample_steps physics steps, measured at every sample as `measure` would (the loop's
        rule with no controller). Returns the log, each entry (nsim, n, ...); gimbal_only:
        only ``euler`` and ``euler_rates`` (the true gimbal state: no IMU, no noise drawn).

        One engine call a stretch of samples with the same air (a few calls for a steady
        tunnel; with progress, one per report), the states recorded and read out at once
        (`RigBatch.outputs_of`); a delayed IMU is read sample by sample, as it is reached.
        """
        b, per = self.batch, sample_steps
        nsim, n = schedule.shape[0], schedule.shape[1]
        one_by_one = b.imu_delayed and not gimbal_only
        if one_by_one:
            measured = [self.measure().log]
        qpos = np.empty((nsim, n, b.model.nq))
        qvel = np.empty((nsim, n, b.model.nv))
        reached = np.empty((nsim, n, 4))  # the command of the step that reached sample i
        qpos[:, 0], qvel[:, 0], reached[:, 0] = b.qpos(), b.qvel(), b.held_command()
        longest = max(1, _STATES_PER_CALL // (per * nsim))
        if progress is not None:
            longest = min(longest, max(1, (n - 1) // _CALLS_PER_RUN))
        if one_by_one:
            longest = 1
        air = np.zeros((nsim, n, 3)) if self.air is None else self.air
        for i0, i1 in _stretches(air[:, :-1], longest):
            self.hold_sample(i0)
            commands = np.repeat(schedule[:, i0:i1], per, axis=1)
            q, v = self.advance(commands, record=True)
            qpos[:, i0 + 1:i1 + 1], qvel[:, i0 + 1:i1 + 1] = q[:, per - 1::per], v[:, per - 1::per]
            reached[:, i0 + 1:i1 + 1] = commands[:, per - 1::per]
            if one_by_one:
                measured.append(self.measure().log)
            if progress is not None:
                progress(i1 / max(n - 1, 1))
        self.hold_sample(n - 1)
        if gimbal_only:
            euler, euler_rates = b.gimbal_of(qpos, qvel)
            log = {"euler": euler, "euler_rates": euler_rates}
        elif one_by_one:
            log = {k: np.stack([m[k] for m in measured], axis=1) for k in measured[0]}
        else:
            log = b.outputs_of(qpos, qvel, reached)
        return {**log, "fins": np.array(schedule)}


    def hold_and_read(self, commands: np.ndarray, change_steps, read_steps) -> tuple:
        """An open loop on an uneven time base (a log's rows): command k (nsim, n, 4) [rad]
        held from physics step change_steps[k] (before the first: the held command), the
        state read at physics step read_steps[k] (both non-decreasing). Returns the gimbal's
        (euler, euler_rates, body_rates) at the reads, each (nsim, n, 3): the true state,
        no IMU. One engine call per stretch of steps, all steps recorded."""
        b, nsim = self.batch, self.nsim
        change = np.asarray(change_steps, dtype=np.int64)
        reads = np.asarray(read_steps, dtype=np.int64)
        n = reads.size
        qpos = np.empty((nsim, n, b.model.nq))
        qvel = np.empty((nsim, n, b.model.nv))
        at_start = reads == b.steps
        qpos[:, at_start], qvel[:, at_start] = b.qpos()[:, None], b.qvel()[:, None]
        held = b.held_command()[:, None]
        total = int(reads[-1]) - b.steps if n else 0
        longest = max(1, _STATES_PER_CALL // nsim)
        for lo in range(0, total, longest):
            start = b.steps
            steps = np.arange(start, start + min(longest, total - lo))
            k = np.searchsorted(change, steps, side="right") - 1  # the command held over s
            cmds = np.where((k >= 0)[None, :, None], commands[:, np.maximum(k, 0)], held)
            q, v = self.advance(cmds, record=True)
            here = (reads > start) & (reads <= steps[-1] + 1)
            row = reads[here] - start - 1  # the state after that many steps of this call
            qpos[:, here], qvel[:, here] = q[:, row], v[:, row]
        return b.truth_of(qpos, qvel)


#: engine calls per open-loop run when nothing else splits it: one progress report per
#: call (each call costs ~0.1 ms of Python: 50 keep that near 3 % of the 13 s paper run)
_CALLS_PER_RUN = 50
#: most recorded physics steps per engine call, over the batch (bounds the memory of the
#: recorded states: about 30 MB of qpos and qvel)
_STATES_PER_CALL = 200_000


def _stretches(air: np.ndarray, longest: int):
    """(i0, i1) stretches of sample intervals over which no run's air (nsim, n, 3) changes
    (bit for bit), at most `longest` intervals each."""
    n = air.shape[1]
    change = np.flatnonzero(np.any(air[:, 1:] != air[:, :-1], axis=(0, 2))) + 1
    edges = np.concatenate([[0], change, [n]])
    for lo, hi in zip(edges[:-1], edges[1:], strict=True):
        for i0 in range(int(lo), int(hi), longest):
            yield i0, min(int(hi), i0 + longest)
