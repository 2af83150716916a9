"""Play a scenario on a backend and get a `Trajectory` back.

Backends share one small protocol, `Backend` (``run(scenario) -> Trajectory``):

- ``linear``: the paper's analytic model (closed-form body integrals, as in the paper;
  ``LinearBackend(n_strips=...)`` uses the nonlinear model's strip sums instead), built
  at the scenario's mean air speed and discretised exactly (zero-order hold) at the
  sample period. It has no wind input: wind that varies in time, and cross-flow, are
  reported as ignored in `Trajectory.notes`.
- ``nonlinear``: the MuJoCo rig (`finrocket_sim.nonlinear.batch.RigBatch`, one run) in the
  scenario's configuration (``ideal`` or ``rig``), stepped inside the engine (one call
  per stretch of constant wind), the wind written into the aerodynamics plugin's state
  where it changes; the read-outs of a sample describe its instant (sensors and body
  rates of the state at t_k, not of the start of the last physics step).
- the real rig will come later through the same protocol.

Every backend samples its outputs at t_k = k / sample_rate and holds the fin command
(and the wind) over each sample period. Columns (unit in the name): ``t_s``,
``delta1_deg``..``delta4_deg`` (commanded), ``phi_deg, theta_deg, psi_deg`` (gimbal
angles, roll unwrapped), ``phidot_deg_s, thetadot_deg_s, psidot_deg_s``; the nonlinear
backend adds ``fin1_deg``..``fin4_deg`` (actual), ``p_deg_s, q_deg_s, r_deg_s`` (true body
rates), the IMU's ``imu_p_deg_s, imu_q_deg_s, imu_r_deg_s, imu_phi_deg, imu_theta_deg,
imu_psi_deg`` (IMU roll wrapped to +-180 deg) and the air it saw: ``air_speed_m_s``,
``wind_v_m_s``, ``wind_w_m_s``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from finrocket_sim.compare import metrics
from finrocket_sim.compare.resample import to_common_grid
from finrocket_sim.compare.stepinfo import step_info
from finrocket_sim.core.columns import FIN_COMMANDS, TIME, state_column
from finrocket_sim.core.errors import SimulationDiverged, UserError
from finrocket_sim.core.names import AXES, STATE_NAMES, STEP_SIGNAL
from finrocket_sim.core.trajectory import FrameRecord, Trajectory
from finrocket_sim.linear.discrete import zoh
from finrocket_sim.linear.model import LinearModel, linear_model
from finrocket_sim.runs.notes import linear_notes, rig_notes
from finrocket_sim.runs.scenario import Scenario, frame_steps
from finrocket_sim.runs.tracking import tracking_summary

__all__ = ["AXES", "BACKENDS", "Backend", "LinearBackend", "NonlinearBackend", "backend",
           "run_scenario", "summarize"]

ProgressFn = Callable[[float], None]

#: per axis: (angle column, rate column); the summary's step signal is the angle for pitch
#: and yaw, the rate for roll (the roll angle diverges)
_S = {n: i for i, n in enumerate(STATE_NAMES)}


@runtime_checkable
class Backend(Protocol):
    """Anything that plays a scenario: ``run(scenario) -> Trajectory``."""

    name: str

    def run(self, scenario: Scenario, *, progress: ProgressFn | None = None) -> Trajectory:
        """Play `scenario`; progress(fraction 0..1) may be called along the way."""
        ...


def _progress_every(n: int) -> int:
    return max(1, n // 200)


# ---------------------------------------------------------------------------------------
@dataclass(frozen=True)
class LinearBackend:
    """The paper's linear model. n_strips None: closed-form body integrals (the paper)."""

    n_strips: int | None = None
    name: str = "linear"

    def model(self, scenario: Scenario) -> LinearModel:
        """The linear model at the scenario's mean air speed (UserError at 0: the paper's
        model linearises about flight, a wind-off scenario is for the nonlinear backend)."""
        speed = scenario.mean_air_speed()
        if speed <= 0:
            raise UserError(f"{scenario.source}: 'wind' gives a mean air speed of {speed:g} "
                            "m/s; the linear model needs air speed > 0: run a wind-off "
                            "scenario on the nonlinear backend")
        return linear_model(scenario.params, speed=speed, n_strips=self.n_strips)

    def run(self, scenario: Scenario, *, progress: ProgressFn | None = None) -> Trajectory:
        traj = (_closed_loop(scenario, self.name, progress=progress)[0]
                if scenario.closed_loop else self._open_loop(scenario, progress))
        check_bounded(traj, scenario)
        return traj

    def _open_loop(self, scenario: Scenario, progress: ProgressFn | None) -> Trajectory:
        model = self.model(scenario)
        period = scenario.sample_period
        ad, bd = zoh(model.A, model.B, period)
        u = scenario.fin_commands()
        n = u.shape[0]
        x = np.zeros(len(STATE_NAMES))
        ini = scenario.initial
        x[[_S["phi"], _S["theta"], _S["psi"]]] = ini.euler
        x[[_S["phidot"], _S["thetadot"], _S["psidot"]]] = ini.euler_rates
        xs = np.empty((n, x.size))
        every = _progress_every(n)
        for k in range(n):
            xs[k] = x
            x = ad @ x + bd @ u[k]
            if progress is not None and k % every == 0:
                progress(k / max(n - 1, 1))
        if progress is not None:
            progress(1.0)
        deg = np.degrees
        cols = {TIME: scenario.times()}
        for i, name in enumerate(FIN_COMMANDS):
            cols[name] = deg(u[:, i])
        for state in ("phi", "theta", "psi", "phidot", "thetadot", "psidot"):
            cols[state_column(state)] = deg(xs[:, _S[state]])
        notes = linear_notes(scenario, model.speed)
        meta = {"air_speed_m_s": model.speed,
                "body_integrals": ("closed_form" if self.n_strips is None
                                   else f"{self.n_strips}_strips"),
                "discretisation": f"zero-order hold at {period:g} s"}
        return Trajectory(backend=self.name, scenario=scenario.name, columns=cols,
                          notes=tuple(notes), meta=meta)


#: where a linear run has left any meaning [deg, deg/s]: the model has no stops, so an
#: unstable loop grows without end (1e18 deg seen). 100 turns/s is ~25x the paper's
#: fastest roll (~1480 deg/s); 10 turns of pitch or yaw is far past the gimbal's travel.
RATE_BOUND_DEG_S = 36_000.0
TILT_BOUND_DEG = 3_600.0


def check_bounded(traj: Trajectory, scenario: Scenario) -> None:
    """SimulationDiverged naming the first sample, axis and value where a run's states
    are non-finite or beyond `RATE_BOUND_DEG_S` / `TILT_BOUND_DEG` (roll angle is free)."""
    bounds = {state_column(s): RATE_BOUND_DEG_S for s in ("phidot", "thetadot", "psidot")}
    bounds.update({state_column("theta"): TILT_BOUND_DEG, state_column("psi"): TILT_BOUND_DEG,
                   state_column("phi"): math.inf})
    first, where = None, None
    for column, bound in bounds.items():
        x = np.asarray(traj.columns[column])
        bad = np.flatnonzero(~(np.abs(x) <= bound))  # NaN fails too
        if bad.size and (first is None or bad[0] < first):
            first, where = int(bad[0]), (column, x[bad[0]], bound)
    if first is not None:
        column, value, bound = where
        t = np.asarray(traj.columns[TIME])[first]
        raise SimulationDiverged(
            f"scenario '{scenario.name}', {traj.backend} backend: {column} reached "
            f"{value:.4g} at t = {t:.4g} s (beyond {bound:g}: the run left the range the "
            "linear model can mean; is the loop unstable?)")


# ---------------------------------------------------------------------------------------
@dataclass(frozen=True)
class NonlinearBackend:
    """The MuJoCo rig in the scenario's configuration."""

    name: str = "nonlinear"

    def run(self, scenario: Scenario, *, progress: ProgressFn | None = None) -> Trajectory:
        return self.run_recording(scenario, progress=progress)[0]

    def run_recording(self, scenario: Scenario, *, fps: float | None = None,
                      progress: ProgressFn | None = None
                      ) -> tuple[Trajectory, FrameRecord | None]:
        """Run, and with fps also record the rig's pose at frame times k / fps.

        The scenario's fin commands are a held schedule played on the one rig
        (`finrocket_sim.runs.loop.RigPlant.play`, a batch of one): one engine call per
        stretch of constant wind, the states recorded and read out at the instant of each
        sample, so the trajectory is identical with or without frames (see
        `finrocket_sim.runs.scenario.frame_steps`).
        """
        if scenario.closed_loop:
            return _closed_loop(scenario, "nonlinear", fps=fps, progress=progress)
        from finrocket_sim.nonlinear.readouts import SimulationDiverged
        from finrocket_sim.runs.loop import RigPlant, RigRun, trajectory_columns

        p = scenario.params
        ts = p.simulation.timestep
        cmds = scenario.fin_commands() + np.asarray(scenario.fin_bias)
        air = scenario.air_velocity()
        fidx = fsteps = None
        if fps is not None:
            if fps * ts > 1.0:
                raise ValueError(f"fps {fps:g} exceeds the physics rate {1 / ts:g} Hz")
            fidx, fsteps = frame_steps(scenario.duration, fps, ts)
        plant = RigPlant([RigRun.of(scenario)], config=scenario.config, air=air[None],
                         nthread=1, frame_steps=fsteps)
        try:
            log = plant.play(cmds[None], scenario.steps_per_sample, progress=progress)
        except SimulationDiverged as exc:
            raise SimulationDiverged(
                f"scenario '{scenario.name}', nonlinear backend ({scenario.config}): {exc}"
            ) from exc
        if progress is not None:
            progress(1.0)
        out = {k: v[0] for k, v in log.items()}
        cols = {TIME: scenario.times(), **trajectory_columns(out, air)}

        meta = {"config": scenario.config, "timestep_s": ts,
                "integrator": p.simulation.integrator,
                "steps_per_sample": scenario.steps_per_sample,
                "mean_air_speed_m_s": scenario.mean_air_speed()}
        traj = Trajectory(backend=self.name, scenario=scenario.name, columns=cols,
                          notes=tuple(rig_notes(scenario, cols, meta)), meta=meta)
        frames = None
        if fps is not None:
            m = plant.batch.model
            frames = FrameRecord(fps=float(fps), timestep=ts, frame_index=fidx, steps=fsteps,
                                 times=fsteps * ts, qpos=plant.frames_qpos[0],
                                 joints=tuple(m.joint(j).name for j in range(m.njnt)),
                                 config=scenario.config)
        return traj, frames


def _closed_loop(scenario: Scenario, backend: str, **kw):
    """A closed-loop scenario (a controller flies it) on the linear or nonlinear plant."""
    # python-control (the controller interface): only a closed-loop scenario needs it
    from finrocket_sim.runs import closed_loop

    return closed_loop.fly_scenario(scenario, backend, **kw)


# ---------------------------------------------------------------------------------------
BACKENDS: dict[str, Callable[[], Backend]] = {"linear": LinearBackend,
                                              "nonlinear": NonlinearBackend}


def backend(name: str) -> Backend:
    """A backend by name (``linear``, ``nonlinear``)."""
    try:
        return BACKENDS[name]()
    except KeyError:
        raise ValueError(f"unknown backend {name!r}; choose from "
                         f"{', '.join(BACKENDS)}") from None


def run_scenario(scenario: Scenario, backend_: str | Backend = "linear", *,
                 progress: ProgressFn | None = None) -> Trajectory:
    """Play `scenario` on one backend (a name or a `Backend`)."""
    b = backend(backend_) if isinstance(backend_, str) else backend_
    return b.run(scenario, progress=progress)


# ---------------------------------------------------------------------------------------
#: a signal whose magnitude (or, for comparisons, range) stays below this, in its own
#: unit (deg, deg/s), is round-off: it gets no step figures or fit
_EXCITED = 1e-6


def _clean(x):
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def axis_summary(traj: Trajectory, axis: str) -> dict:
    name = STEP_SIGNAL[axis]
    y = traj[name]
    out = {"signal": name, "unit": traj.unit(name)}
    if not np.all(np.isfinite(y)) or float(np.max(np.abs(y))) < _EXCITED:
        out.update(excited=False, peak=None, peak_time_s=None, steady_state=None,
                   overshoot_pct=None, rise_time_s=None, settling_time_s=None)
        return out
    out["excited"] = True
    try:
        info = step_info(traj.t, y)
    except ValueError as exc:
        out.update(peak=metrics.peak_value(y), peak_time_s=None, steady_state=None,
                   overshoot_pct=None, rise_time_s=None, settling_time_s=None,
                   error=str(exc))
        return out
    figures = {"peak": info.peak, "peak_time_s": info.peak_time_s, "steady_state": info.final,
               "overshoot_pct": info.overshoot_pct, "rise_time_s": info.rise_time_s,
               "settling_time_s": info.settling_time_s}
    out.update({k: _clean(float(v)) for k, v in figures.items()})
    return out


def _compare(ref: Trajectory, model: Trajectory) -> dict:
    out = {}
    same = ref.t.shape == model.t.shape and np.array_equal(ref.t, model.t)
    if same:
        t, keep = ref.t, slice(None)
    else:
        lo, hi = model.t[0], model.t[-1]
        keep = (ref.t >= lo) & (ref.t <= hi)
        t = ref.t[keep]
    for axis, signals in AXES.items():
        out[axis] = {}
        for name in signals:
            if name not in ref or name not in model:
                continue
            y_ref = ref[name][keep]
            y_mod = model[name] if same else to_common_grid(t, model.t, model[name])
            e = metrics.error(y_mod, y_ref)
            excited = bool(np.ptp(y_ref) >= _EXCITED)
            fit = metrics.nrmse_fit(y_ref, y_mod) if excited else None
            out[axis][name] = {"excited": excited, "nrmse_fit_pct": _clean(fit),
                               "peak_error": metrics.peak_error(e),
                               "rms_error": metrics.rms_error(e),
                               "unit": ref.unit(name)}
    return out


def summarize(scenario: Scenario, trajectories: dict[str, Trajectory]) -> dict:
    """JSON-ready summary: step figures per backend and axis, and backend comparisons.

    Per axis the step signal is the angle (pitch, yaw) or the rate (roll), with
    `finrocket_sim.compare.stepinfo.step_info`: the default conventions of
    `finrocket_sim.core.step_figures.step_figures` (steady state = mean over the last 10 %
    of the record, crossings interpolated, times from t = 0). A figure is null where it is
    undefined: a response still outside the 2 % band at the end, a rise level never
    reached, or an axis that is not excited (below 1e-6 deg or deg/s).
    Comparisons take ``nonlinear`` (or the first backend) as the reference Y and each
    other backend as the model Y-hat: NRMSE fit [%], peak and RMS error.
    """
    out = {"scenario": scenario.name, "source": scenario.source, "preset": scenario.preset,
           "config": scenario.config, "duration_s": scenario.duration,
           "sample_rate_hz": scenario.sample_rate, "seed": scenario.seed,
           "mean_air_speed_m_s": scenario.mean_air_speed(), "backends": {}}
    for name, traj in trajectories.items():
        out["backends"][name] = {
            "notes": list(traj.notes), "meta": traj.meta,
            "axes": {axis: axis_summary(traj, axis) for axis in AXES}}
        if scenario.closed_loop:  # per axis: the final reference beside the step figures
            out["backends"][name]["tracking"] = tracking_summary(traj)
    if len(trajectories) > 1:
        ref_name = "nonlinear" if "nonlinear" in trajectories else next(iter(trajectories))
        out["comparison"] = {
            "reference": ref_name,
            "models": {name: _compare(trajectories[ref_name], traj)
                       for name, traj in trajectories.items() if name != ref_name}}
    return out
