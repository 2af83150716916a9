"""The rig: 1 or N simulations stepped inside the engine, the one class every run uses.

``nsim`` simulations of one preset and configuration, each with its own wind, aerodynamic
coefficient scales, initial state, fin commands and IMU noise (and its own compiled model
where its preset differs), advanced by one engine call per stretch of steps: on
`mujoco.batch.Batch` (all cores), or, as a live rig (``live=True``, one simulation), by
`mujoco.rollout` on an MjData the caller sees (the dm_control physics wraps it). A single
run is a batch of one.

Why a stretch is one engine call and the same physics as stepping one `mj_step` at a time:
the ``rig`` servo's slew limiter depends only on the command and on its own previous
output, never on the state, so the servo reference of every physics step of a stretch is
computed in advance (`slew_sequence`) and handed to the engine as the control sequence;
the engine then runs the same `mj_step` calls in the same order (bit-identical to a serial
loop at any thread count, and the batch engine to the live one).

Read-outs describe the instant they are read at: the IMU's sensor values and the body
rates are computed from the state the engine returned by the gimbal's kinematics
(`finrocket_sim.nonlinear.sensors`), not taken from the engine's sensors, which describe
the start of the last step; so an advance is one engine call, with no second one to bring
the sensors up to date.

Shapes: ``(nsim, 3)`` gimbal angles (phi, theta, psi) [rad] and rates [rad/s]; ``(nsim, 4)``
fin commands and angles [rad]; ``(nsim, 3)`` wind in the world frame [m/s].
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from mujoco import batch as mj_batch
from mujoco import rollout as mj_rollout

from finrocket_sim.nonlinear.imperfections import (
    ImuDelay,
    ServoInput,
    gyro_bias,
    slew_sequence,
)
from finrocket_sim.nonlinear.layout import RigLayout
from finrocket_sim.nonlinear.model import build_model, build_spec
from finrocket_sim.nonlinear.plugins import CONTROLLER_IO, CONTROLLER_PLUGIN
from finrocket_sim.nonlinear.readouts import (
    STATE_SPEC,
    SimulationDiverged,
    imu_readings,
    state_fields,
    world_air,
)
from finrocket_sim.nonlinear.sensors import ImuSensors
from finrocket_sim.params.schema import Params

#: samples of IMU noise drawn per run at once (one Python call per run per block)
NOISE_BLOCK = 256


@dataclass(frozen=True)
class BatchOutputs:
    """One sample of every simulation's named outputs (SI units), arrays over nsim."""

    time: float  # [s], the same for all simulations
    euler: np.ndarray  # (nsim, 3) gimbal angles [rad], roll unwrapped
    euler_rates: np.ndarray  # (nsim, 3) gimbal joint rates [rad/s]
    body_rates: np.ndarray  # (nsim, 3) angular velocity in body axes (p, q, r) [rad/s]
    fin_commands: np.ndarray  # (nsim, 4) commanded deflections [rad]
    fin_angles: np.ndarray  # (nsim, 4) actual deflections [rad]
    imu_gyro: np.ndarray  # (nsim, 3) IMU body rates [rad/s], saturated and noisy in `rig`
    imu_euler: np.ndarray  # (nsim, 3) IMU attitude (3-2-1) [rad], roll wrapped to +-pi


def _engine_model(params: Params, config: str, law_state: int = 0) -> mujoco.MjModel:
    """The model a batch steps: the engine's sensors are off, since the read-outs come from
    the returned state (`ImuSensors`); they do not act on the physics. law_state > 0: with
    the engine-side loop (`CONTROLLER_PLUGIN`, that many plugin_state entries, and its
    per-step user data)."""
    if not law_state:
        m = build_model(params, config)
    else:
        spec = build_spec(params, config)
        spec.activate_plugin(CONTROLLER_PLUGIN)
        law = spec.add_plugin(name="controller", plugin_name=CONTROLLER_PLUGIN, active=True)
        law.config = {"nstate": str(int(law_state))}
        spec.nuserdata = CONTROLLER_IO
        m = spec.compile()
    m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_SENSOR)
    return m


class LiveEngine:
    """The batch engine's calls (`bind`, `reset`, `forward`, `rollout`) on one simulation
    whose `mujoco.MjData` the caller sees and may edit, as dm_control's physics does (named
    indexing, rendering, its state): stepped by `mujoco.rollout` on the calling thread,
    the same `mj_step` calls as the batch makes, and its model fields may be edited between
    calls (a domain randomisation)."""

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData):
        self.model, self.data = model, data
        self._engine = mj_rollout.Rollout(nthread=0)
        self._state = np.empty(mujoco.mj_stateSize(model, STATE_SPEC))

    def bind(self, name: str) -> np.ndarray:
        """A live (1, ...) view of the data's field."""
        return getattr(self.data, name)[None]

    def reset(self, *, keyframe: int, stage) -> None:
        del stage  # nothing is computed at a reset, as in the batch with mjSTAGE_NONE
        mujoco.mj_resetDataKeyframe(self.model, self.data, keyframe)

    def forward(self) -> None:
        mujoco.mj_forward(self.model, self.data)

    def rollout(self, nstep: int, *, control: np.ndarray, control_spec, record) -> dict:
        """nstep steps of the (1, nstep, nu) control; the recorded items (nsim, nstep, ...),
        as `mujoco.batch.Batch.rollout` gives them. The data holds the last state after."""
        m, d = self.model, self.data
        mujoco.mj_getState(m, d, self._state, STATE_SPEC)
        states = np.empty((1, nstep, self._state.size))
        self._engine.rollout([m], [d], self._state[None], control, control_spec=int(control_spec),
                             nstep=nstep, skip_checks=True,
                             initial_warmstart=d.qacc_warmstart[None].copy(), state=states)
        qpos, qvel = state_fields(m, states[0])
        out = {"qpos": qpos[None], "qvel": qvel[None]}
        # the engine stops at a warning: the clock it reports falls behind, as in the batch
        out[mujoco.mjtState.mjSTATE_TIME] = states[:, :, :1]
        return {k: out[k] for k in record}


class RigBatch:
    """nsim rigs of one preset in one configuration on `mujoco.batch.Batch`.

    Args:
        params: the preset.
        config: ``ideal`` or ``rig``.
        nsim: number of simulations.
        nthread: engine threads (0: all CPUs); results do not depend on it.
        seeds: (nsim,) seeds of each simulation's IMU noise (``rig``); default 0..nsim-1.
        run_params: optional (nsim,) presets of one structure, one per simulation: each
            simulation gets its own servo slew limit and deflection range and its own IMU
            noise and range from its preset, and the model compiled from it, one per
            distinct preset object (runs given ``params`` itself run on the batch's model;
            see `Batch.set_models`). The physics time step must be the preset's.
        law_state: plugin_state entries of the engine-side loop (0: none; see
            `finrocket_sim.runs.engine_loop`): its models carry the controller plugin.
    """

    def __init__(self, params: Params, config: str = "ideal", nsim: int = 1, *,
                 nthread: int = 0, seeds=None, run_params=None, live: bool = False,
                 scene: bool = False, law_state: int = 0):
        self.params = params
        self.config = config
        self.nsim = int(nsim)
        if live and (self.nsim != 1 or run_params is not None):
            raise ValueError("a live rig is one simulation of its preset")
        # live: the engine's sensors stay on (a dm_control physics reads them) and the
        # scene (cameras, lights) can be built for rendering
        if live and law_state:
            raise ValueError("a live rig steps its controller from outside the engine")
        self.law_state = int(law_state)
        self.model = (build_model(params, config, scene=scene) if live
                      else _engine_model(params, config, self.law_state))
        m = self.model
        runp = [params] * self.nsim if run_params is None else list(run_params)
        if len(runp) != self.nsim:
            raise ValueError(f"run_params must hold {self.nsim} presets, got {len(runp)}")
        if any(q.simulation.timestep != params.simulation.timestep for q in runp):
            raise ValueError("every simulation of a batch steps at the preset's time step")
        models = None
        if any(q is not params for q in runp):
            # one model per distinct preset: runs that share one share its model
            compiled = {id(params): self.model}
            models = [compiled.get(id(q)) or compiled.setdefault(
                id(q), _engine_model(q, config, self.law_state)) for q in runp]
        # per-run models: one MjData per simulation (persistent). The plugins keep their
        # parsed configuration in the MjData, so a data shared across models parses it
        # again at every switch between runs; persistent data costs ~0.2 MB a run and
        # measured 4-6 % faster in a closed-loop sweep (benchmarks/bench_sweep.py)
        #: the one simulation's MjData (a live rig), or None (its state is the batch's)
        self.data = mujoco.MjData(m) if live else None
        if live:
            self.batch = LiveEngine(m, self.data)
        else:
            self.batch = mj_batch.Batch(m, nsim=self.nsim, nthread=nthread,
                                        persistent=models is not None)
        if models is not None:
            self.batch.set_models(models)
        self._qpos = self.batch.bind("qpos")
        self._qvel = self.batch.bind("qvel")
        self._ctrl = self.batch.bind("ctrl")
        self._plugin_state = self.batch.bind("plugin_state")
        if self.law_state:
            law = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_PLUGIN, "controller")
            adr = int(m.plugin_stateadr[law])
            self._law = slice(adr, adr + int(m.plugin_statenum[law]))
            self._userdata = self.batch.bind("userdata")
        self.layout = lay = RigLayout.of(m)
        self._hinge_qpos, self._hinge_dof = lay.hinge_qpos, lay.hinge_dof
        self._act, self._fin_qpos = lay.actuators, lay.fin_qpos
        self._sensors = ImuSensors(m)
        self._gyro, self._quat = self._sensors.gyro, self._sensors.quat
        self._aero = lay.aero_state
        self._tunnel_inv = lay.tunnel_inv
        # per-simulation limits and noise, (nsim, 1) so they broadcast over fins and axes
        def column(get):
            return np.array([[float(get(q))] for q in runp])

        self._dmax = column(lambda q: q.servo.rate_limit * m.opt.timestep)
        self._deflection = column(lambda q: q.servo.deflection_range)
        self._gyro_noise = column(lambda q: q.imu.gyro_noise)
        self._gyro_range = column(lambda q: q.imu.gyro_range)
        self._attitude_noise = column(lambda q: q.imu.attitude_noise)
        # rig imperfections, by the rules of nonlinear/imperfections.py:
        # the servo's frame hold and deadband and the IMU's delay are the batch's own
        # (one setting for every run), the gyro bias is each run's
        same = [(q.servo.frame_period, q.servo.deadband, q.imu.filter_delay) for q in runp]
        if len(set(same)) > 1:
            raise ValueError("the runs of a batch share servo.frame_period, servo.deadband "
                             "and imu.filter_delay; vary them across batches")
        self._servo_input = ServoInput(runp[0], m.opt.timestep)
        self._imu_delay = ImuDelay(runp[0])
        self._imu_delayed = config == "rig" and self._imu_delay.active
        self._gyro_bias = np.array([gyro_bias(q) for q in runp])
        self._dt = float(m.opt.timestep)  # [s]
        self.seeds = np.arange(self.nsim) if seeds is None else np.asarray(seeds)
        if self.seeds.shape != (self.nsim,):
            raise ValueError(f"seeds must have shape ({self.nsim},), got {self.seeds.shape}")
        self.steps = 0
        self.reset()

    # --- state -----------------------------------------------------------------------
    def reset(self, *, euler=(0.0, 0.0, 0.0), euler_rates=(0.0, 0.0, 0.0),
              fins=(0.0, 0.0, 0.0, 0.0)) -> None:
        """Reset every simulation to gimbal angles [rad], rates [rad/s] and fin angles [rad]
        (each broadcast to (nsim, ...)); wind and scales go back to the preset's."""
        self.batch.reset(keyframe=0, stage=mujoco.mjtStage.mjSTAGE_NONE)
        n = self.nsim
        self._qpos[:, self._hinge_qpos] = np.broadcast_to(euler, (n, 3))
        self._qvel[:, self._hinge_dof] = np.broadcast_to(euler_rates, (n, 3))
        fins = np.array(np.broadcast_to(np.asarray(fins, dtype=float), (n, 4)))
        if self._fin_qpos is not None:
            self._qpos[:, self._fin_qpos] = fins
        self._ctrl[:, self._act] = fins
        self._command = fins.copy()
        self._servo_input.reset(fins)
        self.rngs = [np.random.default_rng(int(s)) for s in self.seeds]
        self._noise = np.empty((self.nsim, 0, 6))  # drawn IMU noise rows not yet used
        self._noise_row = 0
        self.steps = 0
        self.diverged = np.zeros(self.nsim, dtype=bool)
        self.batch.forward()
        self._imu_delay.reset(self._sensors.read(self._qpos, self._qvel)[0])

    @property
    def time(self) -> float:
        return self.steps * self._dt

    def set_wind(self, wind_world) -> None:
        """Air velocity in the world frame [m/s], (3,) or (nsim, 3); the tunnel's is (-v, 0, 0)."""
        self._plugin_state[:, self._aero.start:self._aero.start + 3] = np.broadcast_to(
            wind_world, (self.nsim, 3))

    def set_air(self, air_tunnel) -> None:
        """Air velocity in the tunnel's axes [m/s], (3,) or (nsim, 3): (-v, 0, 0) is the
        tunnel's free stream, (0, w_y, w_z) a cross wind. The one place the tunnel frame is
        turned into the world's, the same bits for a run alone or in a batch."""
        air = np.broadcast_to(np.asarray(air_tunnel, dtype=float), (self.nsim, 3))
        self.set_wind(world_air(self.layout, air))

    def set_scales(self, *, fin_lift=1.0, body_lift=1.0, drag=1.0) -> None:
        """Per-simulation coefficient scales of the aerodynamics (scalars or (nsim,))."""
        s = self._aero.start
        for k, v in enumerate((fin_lift, body_lift, drag)):
            self._plugin_state[:, s + 3 + k] = np.broadcast_to(v, (self.nsim,))

    # --- stepping --------------------------------------------------------------------
    def _clip(self, fins: np.ndarray) -> np.ndarray:
        """Commands clipped to each simulation's deflection range (``rig``'s servo)."""
        if self.config != "rig":
            return fins
        lim = self._deflection if fins.ndim == 2 else self._deflection[:, :, None]
        return np.minimum(np.maximum(fins, -lim), lim)  # np.clip, cheaper per call

    def command(self, fins) -> None:
        """Set every simulation's fin command [rad] ((4,) or (nsim, 4)); clipped to the
        deflection range in ``rig``."""
        fins = np.array(np.broadcast_to(np.asarray(fins, dtype=float), (self.nsim, 4)))
        self._command = self._clip(fins)

    def _servo_references(self, ref: np.ndarray, held: np.ndarray, nstep: int) -> np.ndarray:
        """The slew limiter's references of the next nstep steps (`slew_sequence`). A held
        command whose first step leaves every reference as it is (the servos at their
        target: the slew's fixed point, bit for bit, signed zeros included) holds them
        throughout, without the recurrence."""
        if held.ndim == 2:
            first = slew_sequence(ref, held, self._dmax, 1)[:, 0]
            if first.tobytes() == ref.tobytes():
                return np.broadcast_to(ref[:, None, :], (self.nsim, nstep, ref.shape[1]))
        return slew_sequence(ref, held, self._dmax, nstep)

    def advance(self, nstep: int, *, strict: bool = True, commands=None, record: bool = False):
        """Advance every simulation nstep physics steps, in one engine call.

        The fins hold the last `command`, or follow ``commands``: (nsim, nstep, 4) fin
        commands [rad], one per physics step (a command that changes between samples, e.g.
        after a computation delay of a few physics steps, or a whole stretch of an open-loop
        run: one call for many samples); the last one is held after.

        record: return the engine state after every step, (qpos (nsim, nstep, nq), qvel
        (nsim, nstep, nv)); `gimbal_of` reads the gimbal's part.

        A simulation whose state goes non-finite or that raises a MuJoCo warning is marked in
        `diverged` (the engine stops stepping it); strict raises SimulationDiverged naming
        them, otherwise the others go on.
        """
        if nstep <= 0:
            return None
        if commands is not None:
            commands = self._clip(np.asarray(commands, dtype=float))
            if commands.shape != (self.nsim, nstep, 4):
                raise ValueError(f"commands must have shape ({self.nsim}, {nstep}, 4), got "
                                 f"{commands.shape}")
            self._command = commands[:, -1].copy()
        held = self._command if commands is None else commands
        ctrl = np.repeat(self._ctrl[:, None, :], nstep, axis=1)
        if self.config == "rig":
            ref = self._ctrl[:, self._act].copy()
            if self._servo_input.active:  # frame hold and deadband: a target per step
                held = self._servo_input.targets(held, self.steps, nstep)
            ctrl[:, :, self._act] = self._servo_references(ref, held, nstep)
        else:
            ctrl[:, :, self._act] = held if commands is not None else held[:, None, :]
        # a state already non-finite when handed over: MuJoCo would reset it at its first
        # warning and step on from there, leaving no trace in the records
        self.diverged |= ~self._finite()
        clock = mujoco.mjtState.mjSTATE_TIME
        delay = self._imu_delayed
        # each instant's state: asked for, or for the delayed IMU
        items = [clock, "qpos", "qvel"] if record or delay else [clock]
        rec = self.batch.rollout(nstep, control=ctrl,
                                 control_spec=mujoco.mjtState.mjSTATE_CTRL, record=items)
        if delay:
            last = min(nstep, self._imu_delay.lookback)
            qpos, qvel = rec["qpos"][:, -last:], rec["qvel"][:, -last:]
            sd = self._sensors.read(qpos.reshape(-1, qpos.shape[-1]),
                                    qvel.reshape(-1, qvel.shape[-1]))[0]
            self._imu_delay.record_sequence(sd.reshape(self.nsim, last, -1))
        self.steps += nstep
        self._mark_diverged(rec[clock], strict)
        if record:
            return rec["qpos"], rec["qvel"]
        return None

    def _mark_diverged(self, clock: np.ndarray, strict: bool) -> None:
        """After an engine call: mark the simulations that diverged (the recorded clock
        (nsim, nstep, 1)); strict raises SimulationDiverged naming them."""
        # the engine stops a simulation whose warning counters rise: its clock falls behind
        stopped = clock[:, -1, 0] < self.time - 0.5 * self._dt
        self.diverged |= stopped | ~self._finite() | self._warned()
        if strict and np.any(self.diverged):
            ids = np.flatnonzero(self.diverged)
            raise SimulationDiverged(
                f"simulation(s) {', '.join(map(str, ids[:10]))}"
                f"{' ...' if ids.size > 10 else ''} diverged (non-finite state or a MuJoCo "
                f"warning) by t = {self.time:.4f} s")

    # --- the engine-side loop --------------------------------------------------------
    def start_law(self, state: np.ndarray, inputs: np.ndarray) -> np.ndarray:
        """Hand the engine-side loop its state ((nsim, law_state), `engine_loop` layout) and
        the user data of the state now ((nsim, CONTROLLER_IO)); it acts at once (a forward
        pass: no step). Returns the user data it wrote (nsim, CONTROLLER_IO)."""
        self._plugin_state[:, self._law] = state
        self._userdata[:] = inputs
        self.batch.forward()
        return self._userdata.copy()

    def law_state_now(self) -> np.ndarray:
        """(nsim, law_state) the engine-side loop's state now (a copy)."""
        return self._plugin_state[:, self._law].copy()

    def advance_law(self, inputs: np.ndarray, *, strict: bool = True) -> tuple:
        """Advance every simulation inputs.shape[1] physics steps under the engine-side loop,
        in one engine call: the (nsim, nstep, CONTROLLER_IO) user data of each step (the
        draws and references of the state it reaches) set before it, the loop's commands
        written by the loop. Returns the states after every step (qpos (nsim, nstep, nq),
        qvel (nsim, nstep, nv)) and the user data the loop wrote (nsim, nstep, IO).
        Divergence as in `advance`."""
        nstep = inputs.shape[1]
        self.diverged |= ~self._finite()
        clock = mujoco.mjtState.mjSTATE_TIME
        rec = self.batch.rollout(nstep, control=inputs,
                                 control_spec=mujoco.mjtState.mjSTATE_USERDATA,
                                 record=[clock, "qpos", "qvel", "userdata"])
        self.steps += nstep
        self._mark_diverged(rec[clock], strict)
        return rec["qpos"], rec["qvel"], rec["userdata"]

    def end_law(self, command: np.ndarray) -> None:
        """The engine-side loop is over: the servos hold `command` (nsim, 4) [rad] and the
        plugin stops acting (its state stays readable)."""
        self._command = np.array(command, dtype=float)
        self._plugin_state[:, self._law.start] = 0.0

    # --- read-outs -------------------------------------------------------------------
    def gimbal(self) -> tuple[np.ndarray, np.ndarray]:
        """(euler, euler_rates), each (nsim, 3) [rad, rad/s], now: the true gimbal state,
        without the IMU (no noise drawn)."""
        return self._qpos[:, self._hinge_qpos].copy(), self._qvel[:, self._hinge_dof].copy()

    def qpos(self) -> np.ndarray:
        """(nsim, nq) the engine's positions now (a copy)."""
        return self._qpos.copy()

    def qvel(self) -> np.ndarray:
        """(nsim, nv) the engine's velocities now (a copy)."""
        return self._qvel.copy()

    @property
    def imu_delayed(self) -> bool:
        """Whether the IMU reports late (``imu.filter_delay`` in ``rig``): it is then read as
        the states are reached (`outputs`), not afterwards (`outputs_of`)."""
        return self._imu_delayed

    def _finite(self) -> np.ndarray:
        """(nsim,) whether each state is finite: a row sum is finite iff every entry is
        (short of overflow, which is divergence too)."""
        return np.isfinite(self._qpos.sum(axis=1) + self._qvel.sum(axis=1))

    def _warned(self) -> np.ndarray:
        """(nsim,) whether MuJoCo raised a warning in the last engine call (a live rig reads
        its data's counters; the batch engine stops such a simulation, whose clock then
        falls behind)."""
        if self.data is None:
            return np.zeros(self.nsim, dtype=bool)
        return np.array([bool(self.data.warning.number.any())])

    def gimbal_of(self, qpos: np.ndarray, qvel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(euler, euler_rates) [rad, rad/s] of recorded states (..., nq) and (..., nv)."""
        return qpos[..., self._hinge_qpos], qvel[..., self._hinge_dof]

    def body_rates(self) -> np.ndarray:
        """(nsim, 3) angular velocity in body axes (p, q, r) [rad/s], now."""
        return self._sensors.read(self._qpos, self._qvel)[1]

    def wind(self) -> np.ndarray:
        """(nsim, 3) air velocity in the world frame [m/s], as the aerodynamics sees it."""
        return self._plugin_state[:, self._aero.start:self._aero.start + 3].copy()

    def refresh_derived(self) -> None:
        """A live rig: recompute the position and velocity stages (MuJoCo's sensors, body
        velocities) at the current state (`mujoco.mj_step1`: no state changes), for readers
        of the live data."""
        if self.data is None:
            raise ValueError("only a live rig has data of its own to refresh")
        mujoco.mj_step1(self.model, self.data)

    def held_command(self) -> np.ndarray:
        """(nsim, 4) the fin commands the servos hold now [rad] (clipped in ``rig``)."""
        return self._command.copy()

    def fin_angles(self) -> np.ndarray:
        if self._fin_qpos is None:
            return self._ctrl[:, self._act].copy()
        return self._qpos[:, self._fin_qpos].copy()

    def _noise_rows(self, k: int) -> np.ndarray:
        """(nsim, k, 6) standard normal IMU noise of the next k samples, each run from its
        own generator. Drawn `NOISE_BLOCK` samples at a time: a generator gives the same
        numbers in one call of (k, 6) as in k calls of 6, so k samples read at once draw
        what k samples read one by one would."""
        out = np.empty((self.nsim, k, 6))
        done = 0
        while done < k:
            if self._noise_row == self._noise.shape[1]:
                self._noise = np.stack([r.standard_normal((NOISE_BLOCK, 6))
                                        for r in self.rngs])
                self._noise_row = 0
            take = min(k - done, self._noise.shape[1] - self._noise_row)
            out[:, done:done + take] = self._noise[:, self._noise_row:self._noise_row + take]
            self._noise_row += take
            done += take
        return out

    def _imu(self, sd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(gyro, attitude) (nsim, k, 3) the IMU reports from sensor values (nsim, k, ns);
        in ``rig`` each run draws k samples of noise."""
        k = sd.shape[1]
        rows = sd.reshape(self.nsim * k, -1)
        if self.config != "rig":
            gyro, att = imu_readings(rows[:, self._gyro], rows[:, self._quat], self._tunnel_inv)
        else:
            def per_row(x):  # each run's figure on each of its k rows
                return np.repeat(np.broadcast_to(x, (self.nsim, 1)), k, axis=0)

            gyro, att = imu_readings(rows[:, self._gyro], rows[:, self._quat],
                                     self._tunnel_inv, self._noise_rows(k).reshape(-1, 2, 3),
                                     gyro_noise=per_row(self._gyro_noise),
                                     attitude_noise=per_row(self._attitude_noise),
                                     gyro_range=per_row(self._gyro_range),
                                     bias=np.repeat(self._gyro_bias, k, axis=0))
        return gyro.reshape(self.nsim, k, 3), att.reshape(self.nsim, k, 3)

    def outputs(self) -> BatchOutputs:
        """The named outputs now (draws IMU noise in ``rig``: call once per sample)."""
        sd, rates = self._sensors.read(self._qpos, self._qvel)
        if self._imu_delayed:  # the values of instant t - D
            sd = self._imu_delay.delayed()
        gyro, att = self._imu(sd[:, None])
        return BatchOutputs(time=self.time, euler=self._qpos[:, self._hinge_qpos].copy(),
                            euler_rates=self._qvel[:, self._hinge_dof].copy(),
                            body_rates=rates, fin_commands=self._command.copy(),
                            fin_angles=self.fin_angles(), imu_gyro=gyro[:, 0],
                            imu_euler=att[:, 0])

    def truth_of(self, qpos: np.ndarray, qvel: np.ndarray) -> tuple:
        """(euler, euler_rates, body_rates), each (nsim, k, 3) [rad, rad/s], of recorded
        states qpos (nsim, k, nq) and qvel (nsim, k, nv): the gimbal's true state, no IMU."""
        k = qpos.shape[1]
        rates = self._sensors.read(qpos.reshape(self.nsim * k, -1),
                                   qvel.reshape(self.nsim * k, -1))[1]
        return (qpos[..., self._hinge_qpos], qvel[..., self._hinge_dof],
                rates.reshape(self.nsim, k, 3))

    def outputs_of(self, qpos: np.ndarray, qvel: np.ndarray, commands: np.ndarray) -> dict:
        """The read-outs of recorded states, as `outputs` would give them had each been read
        as it was reached: qpos (nsim, k, nq), qvel (nsim, k, nv) and the fin commands
        (nsim, k, 4) of the step that reached each (in ``ideal`` the fin angles). Returns
        ``euler``, ``euler_rates``, ``body_rates``, ``fin_angles``, ``imu_gyro``,
        ``imu_euler``, each (nsim, k, ...); draws k samples of
        IMU noise per run. An IMU delay needs each instant's past: read those with
        `outputs` as they are reached."""
        if self._imu_delayed:
            raise ValueError("a delayed IMU (imu.filter_delay) is read as the states are "
                             "reached (outputs), not afterwards")
        k = qpos.shape[1]
        sd, rates = self._sensors.read(qpos.reshape(self.nsim * k, -1),
                                       qvel.reshape(self.nsim * k, -1))
        gyro, att = self._imu(sd.reshape(self.nsim, k, -1))
        fins = commands if self._fin_qpos is None else qpos[..., self._fin_qpos]
        return {"euler": qpos[..., self._hinge_qpos], "euler_rates": qvel[..., self._hinge_dof],
                "body_rates": rates.reshape(self.nsim, k, 3), "fin_angles": fins,
                "imu_gyro": gyro, "imu_euler": att}
