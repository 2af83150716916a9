"""Closed-loop runs: a `Controller` flying a plant, tracking reference signals.

Plants (``PLANTS``):

- ``linear``: the paper's analytic model (`finrocket_sim.linear.model.linear_model`) as a
  sampled-data system: the continuous plant holds each fin command between events (a
  controller sample, an output sample), which the zero-order hold
  (`finrocket_sim.linear.discrete.zoh`) makes exact. The controller is given the plant's
  Euler angles and the body rates the 3-2-1 kinematics make of its Euler rates (the
  controller turns them back exactly).
- ``ideal`` and ``rig``: the MuJoCo rig (`finrocket_sim.nonlinear.simulator.RigSimulator`)
  in that configuration; the controller reads the IMU (attitude and gyro: noisy and
  saturating in ``rig``) and the measured fin angles.

Timing, the same on every plant: the controller samples at t = k dt (dt its period, a
whole number of physics steps); at each sample the plant is measured, the controller is
updated and the fin command it returns (computed ``delay`` samples earlier) is held until
its next sample. Outputs are sampled at t_i = i T (T the sample period, also whole physics
steps; the controller's period by default). The open-loop inputs of a scenario are
disturbances added to the controller's command, sampled at t_i and held, like the wind.
Sample i of the trajectory is the state at t_i and the command held from t_i.

Columns: ``t_s``; ``delta1_deg``..``delta4_deg`` (the fin command applied: controller plus
disturbance); the true ``phi_deg, theta_deg, psi_deg`` and ``phidot_deg_s, thetadot_deg_s,
psidot_deg_s``; ``ref_<signal>`` and ``err_<signal>`` (reference minus true value) for every
tracked signal (``theta_deg``, ``psi_deg``, and ``phi_deg`` or ``phidot_deg_s``); the
channel commands the controller applies, ``U_theta_deg, U_psi_deg, U_phi_deg``. The rig
plants add ``fin1_deg``..``fin4_deg`` (actual), ``p_deg_s, q_deg_s, r_deg_s``, the IMU's
``imu_*`` columns and the air (``air_speed_m_s, wind_v_m_s, wind_w_m_s``).

`run_closed_loop` flies a controller on a plant from Python; `run_scenario` flies a
closed-loop scenario (``controller:`` and ``references:``) on the ``linear`` or the
``nonlinear`` backend, and is what the runner's backends call for one.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from finrocket_sim.control.interface import Controller, body_rates_from_euler
from finrocket_sim.control.mixing import COMMAND_NAMES
from finrocket_sim.core.names import STATE_NAMES
from finrocket_sim.core.trajectory import FrameRecord, Trajectory
from finrocket_sim.linear.discrete import zoh
from finrocket_sim.linear.model import linear_model
from finrocket_sim.params.schema import Params
from finrocket_sim.runs.runner import linear_notes
from finrocket_sim.runs.scenario import InitialState, Scenario, frame_steps, reference_values

__all__ = ["PLANTS", "UNITS", "run_closed_loop", "run_scenario"]

PLANTS = ("linear", "ideal", "rig")
#: the unit suffix of each tracked signal's columns
UNITS = {"theta": "deg", "psi": "deg", "phi": "deg", "phidot": "deg_s"}
_S = {n: i for i, n in enumerate(STATE_NAMES)}
_ANG = [_S["phi"], _S["theta"], _S["psi"]]
_RATES = [_S["phidot"], _S["thetadot"], _S["psidot"]]
#: an actuator between the controller and the plant, called once per physics step with
#: the controller's fin command [rad] (a loop-breaking test: delay or gain on a channel)
Actuator = Callable[[np.ndarray], np.ndarray]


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


def run_scenario(scenario: Scenario, backend: str = "linear", *, fps: float | None = None,
                 progress=None) -> tuple[Trajectory, FrameRecord | None]:
    """Fly a closed-loop scenario on the ``linear`` or ``nonlinear`` backend.

    fps: also record the rig's pose at frame times k / fps (nonlinear only), between the
    same physics steps as without recording. Returns (trajectory, frames or None).
    """
    # MuJoCo's SimulationDiverged: the nonlinear backend imports the simulator anyway
    from finrocket_sim.nonlinear.simulator import SimulationDiverged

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
            disturbance=scenario.fin_commands(times), air=air, seed=imu_seed,
            initial=scenario.initial, speed=scenario.mean_air_speed(), fps=fps,
            progress=progress)
    except SimulationDiverged as exc:
        raise SimulationDiverged(f"scenario '{scenario.name}', {backend} backend "
                                 f"({plant}), closed loop: {exc}") from exc
    notes = (linear_notes(scenario, scenario.mean_air_speed()) if plant == "linear"
             else _rig_notes(scenario, cols, meta))
    meta["mean_air_speed_m_s"] = scenario.mean_air_speed()
    traj = Trajectory(backend=backend, scenario=scenario.name, columns=cols,
                      notes=tuple(notes), meta=meta)
    return traj, frames


# ---------------------------------------------------------------------------------------
def _fly(controller: Controller, params: Params, plant: str, *, duration: float,
         sample_period: float, references=(), disturbance=None, air=None, seed: int = 0,
         initial: InitialState | None = None, speed: float | None = None,
         actuator: Actuator | None = None, fps: float | None = None, progress=None):
    """The loop of every closed-loop run (module docstring): (columns, meta, frames)."""
    initial = InitialState() if initial is None else initial
    ts = params.simulation.timestep
    cs = controller.steps_per_sample(ts)
    ss = int(round(sample_period / ts))
    n = int(round(duration / sample_period)) + 1
    total = (n - 1) * ss
    h = 1 if actuator is not None else math.gcd(cs, ss)
    tracked = controller.law.reference_names
    t_out = np.arange(n) * ss * ts
    ref_ctl = reference_values(references, tracked, np.arange(total // cs + 1) * cs * ts)
    dist = np.zeros((n, 4)) if disturbance is None else np.asarray(disturbance, dtype=float)
    plant_ = (_LinearPlant(params, h * ts, initial, speed) if plant == "linear"
              else _RigPlant(params, plant, seed, initial, air, duration, fps))
    every = max(1, n // 200)
    rec: dict = {}
    u_ctl = np.zeros(4)
    meas = None
    for step in range(0, total + 1, h):
        out_sample = step % ss == 0
        if out_sample:
            plant_.sample(step // ss)  # the sample's wind, held from now
        if step % cs == 0:
            meas = plant_.measure()
            k = step // cs
            u_ctl = controller.update(meas.row, {name: float(v[k]) for name, v in
                                                 ref_ctl.items()})
        applied = (actuator(u_ctl) if actuator is not None else u_ctl) + dist[step // ss]
        if out_sample:
            i = step // ss
            m = meas if step % cs == 0 else plant_.measure()
            _record(rec, fins=applied, U=controller.last["U_applied"][0], **m.log)
            if progress is not None and i % every == 0:
                progress(i / max(n - 1, 1))
        if step == total:
            break
        plant_.advance(applied, h)
    if progress is not None:
        progress(1.0)
    cols = {"t_s": t_out, **_columns(rec)}
    refs = reference_values(references, tracked, t_out)
    for name, r in refs.items():
        col = f"{name}_{UNITS[name]}"
        cols[f"ref_{col}"] = np.degrees(r)
        cols[f"err_{col}"] = np.degrees(r) - cols[col]
    meta = {"closed_loop": {"controller": controller.name, "kind": controller.law.kind,
                            "controller_rate_hz": 1.0 / controller.dt,
                            "delay_samples": controller.delay, "tracked": list(tracked),
                            "roll_mode": controller.law.roll_mode},
            "timestep_s": ts, "steps_per_sample": ss, "steps_per_controller_sample": cs,
            **plant_.meta}
    return cols, meta, plant_.frames()


class _Measured:
    """One measurement: the controller's row and what the trajectory records."""

    def __init__(self, row: np.ndarray, log: dict):
        self.row, self.log = row, log


class _LinearPlant:
    """The linear model as a sampled-data plant, advanced in blocks of `dt` [s]."""

    def __init__(self, params: Params, dt: float, initial: InitialState, speed):
        self.model = linear_model(params, speed=speed)
        self.ad, self.bd = zoh(self.model.A, self.model.B, dt)
        self.dt = dt
        self.x = np.zeros(len(STATE_NAMES))
        self.x[_ANG] = initial.euler
        self.x[_RATES] = initial.euler_rates
        self.meta = {"air_speed_m_s": self.model.speed,
                     "discretisation": f"zero-order hold at {dt:g} s"}

    def measure(self) -> _Measured:
        e, er = self.x[_ANG].copy(), self.x[_RATES].copy()
        return _Measured(np.concatenate([e, body_rates_from_euler(e, er)]),
                         {"euler": e, "euler_rates": er})

    def sample(self, i: int) -> None:
        pass

    def advance(self, fins: np.ndarray, n: int) -> None:
        """One block (n physics steps, the block the ZOH was built for)."""
        self.x = self.ad @ self.x + self.bd @ fins

    def frames(self):
        return None


class _RigPlant:
    """The MuJoCo rig; the wind (tunnel axes, one row per output sample) set at each
    output sample; poses recorded at frame times when fps is given."""

    def __init__(self, params: Params, config: str, seed: int, initial: InitialState,
                 air, duration: float, fps):
        # heavy (MuJoCo): only for the rig plants
        import mujoco

        from finrocket_sim.nonlinear.simulator import RigSimulator

        self.sim = RigSimulator(params, config, seed=seed)
        self.sim.reset(euler=initial.euler, euler_rates=initial.euler_rates, fins=initial.fins)
        self.params, self.config = params, config
        self.air = None
        if air is not None:
            rot = np.zeros(9)
            mujoco.mju_quat2Mat(rot, self.sim.model.body("tunnel").quat)
            self.air = np.asarray(air, dtype=float)
            self.wind_world = self.air @ rot.reshape(3, 3).T
        self.step = self.i = 0
        self.fps = fps
        ts = params.simulation.timestep
        if fps is not None:
            if fps * ts > 1.0:
                raise ValueError(f"fps {fps:g} exceeds the physics rate {1 / ts:g} Hz")
            self.fidx, self.fsteps = frame_steps(duration, fps, ts)
        else:
            self.fidx = self.fsteps = np.zeros(0, dtype=np.int64)
        self.qpos = np.empty((self.fsteps.size, self.sim.model.nq))
        self.fi = 0
        self._grab()
        self.meta = {"config": config, "integrator": params.simulation.integrator}

    def _grab(self) -> None:
        while self.fi < self.fsteps.size and self.fsteps[self.fi] == self.step:
            self.qpos[self.fi] = self.sim.data.qpos
            self.fi += 1

    def measure(self) -> _Measured:
        o = self.sim.outputs()
        log = {"euler": o.euler, "euler_rates": o.euler_rates, "fin_angles": o.fin_angles,
               "body_rates": o.body_rates, "imu_gyro": o.imu_gyro, "imu_euler": o.imu_euler}
        if self.air is not None:
            log["air"] = self.air[self.i]
        return _Measured(np.concatenate([o.imu_euler, o.imu_gyro, o.fin_angles]), log)

    def sample(self, i: int) -> None:
        self.i = i
        if self.air is not None:
            self.sim.set_wind(self.wind_world[i])

    def advance(self, fins: np.ndarray, n: int) -> None:
        self.sim.command(fins)
        target = self.step + n
        while self.step < target:
            nxt = target
            if self.fi < self.fsteps.size:
                nxt = min(target, int(self.fsteps[self.fi]))
            self.sim.step(None, nxt - self.step)
            self.step = nxt
            self._grab()

    def frames(self) -> FrameRecord | None:
        if self.fps is None:
            return None
        m, ts = self.sim.model, self.params.simulation.timestep
        return FrameRecord(fps=float(self.fps), timestep=ts, frame_index=self.fidx,
                           steps=self.fsteps, times=self.fsteps * ts, qpos=self.qpos,
                           joints=tuple(m.joint(j).name for j in range(m.njnt)),
                           config=self.config)


def _record(rec: dict, **values) -> None:
    for key, v in values.items():
        rec.setdefault(key, []).append(np.asarray(v, dtype=float).copy())


def _columns(rec: dict) -> dict:
    deg = np.degrees
    e, er = np.array(rec["euler"]), np.array(rec["euler_rates"])
    fins, u = np.array(rec["fins"]), np.array(rec["U"])
    cols = {f"delta{i + 1}_deg": deg(fins[:, i]) for i in range(4)}
    for i, s in enumerate(("phi", "theta", "psi")):
        cols[f"{s}_deg"] = deg(e[:, i])
    for i, s in enumerate(("phi", "theta", "psi")):
        cols[f"{s}dot_deg_s"] = deg(er[:, i])
    if "body_rates" in rec:
        br, fa = np.array(rec["body_rates"]), np.array(rec["fin_angles"])
        gy, att = np.array(rec["imu_gyro"]), np.array(rec["imu_euler"])
        for i, s in enumerate("pqr"):
            cols[f"{s}_deg_s"] = deg(br[:, i])
        for i in range(4):
            cols[f"fin{i + 1}_deg"] = deg(fa[:, i])
        for i, s in enumerate("pqr"):
            cols[f"imu_{s}_deg_s"] = deg(gy[:, i])
        for i, s in enumerate(("phi", "theta", "psi")):
            cols[f"imu_{s}_deg"] = deg(att[:, i])
        if "air" in rec:
            air = np.array(rec["air"])
            cols["air_speed_m_s"] = -air[:, 0]
            cols["wind_v_m_s"], cols["wind_w_m_s"] = air[:, 1], air[:, 2]
    for i, name in enumerate(COMMAND_NAMES):
        cols[f"{name}_deg"] = deg(u[:, i])
    return cols


# ---------------------------------------------------------------------------------------
def _rig_notes(sc: Scenario, cols: dict, meta: dict) -> list[str]:
    if sc.config != "rig":
        return []
    p, notes = sc.params, []
    lim = math.degrees(p.servo.deflection_range)
    cmd = np.column_stack([cols[f"delta{i}_deg"] for i in range(1, 5)])
    if np.any(np.abs(cmd) > lim):
        notes.append(f"fin commands beyond the servo range +-{lim:g} deg were clipped "
                     "(delta*_deg is the command as given)")
    gy = np.column_stack([cols[f"imu_{s}_deg_s"] for s in "pqr"])
    sat = float(np.mean(np.any(np.abs(gy) >= math.degrees(p.imu.gyro_range) * (1 - 1e-9),
                               axis=1)))
    meta["gyro_saturated_pct"] = 100 * sat
    if sat > 0:
        notes.append(f"IMU gyro saturated at +-{math.degrees(p.imu.gyro_range):g} deg/s in "
                     f"{100 * sat:.1f} % of the samples")
    return notes
