"""Many rigs at once, stepped inside the engine on `mujoco.batch.Batch`.

The batch counterpart of `RigSimulator`: ``nsim`` simulations of one preset and
configuration, each with its own wind, aerodynamic coefficient scales, initial state, fin
commands and IMU noise, advanced between controller samples by one engine call
(`Batch.rollout` with the control sequence), on all cores.

Why the physics is identical to `RigSimulator` stepped one sample at a time: the `rig`
servo's slew limiter depends only on the command and on its own previous output, never on
the state, so the servo reference of every physics step of an interval is computed in
advance (`slew_sequence`) and handed to the engine as the control sequence; the engine then
runs the same `mj_step` calls in the same order (the batch is bit-identical to a serial loop
at any thread count).

Read-outs describe the instant they are read at: after each advance the position and
velocity stages are recomputed (``mjSTAGE_VEL``), so sensors and body rates are those of
the new state, not of the start of the last step.

Shapes: ``(nsim, 3)`` gimbal angles (phi, theta, psi) [rad] and rates [rad/s]; ``(nsim, 4)``
fin commands and angles [rad]; ``(nsim, 3)`` wind in the world frame [m/s].
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from mujoco import batch as mj_batch

from finrocket_sim.core.names import FIN_NAMES, GIMBAL_JOINTS
from finrocket_sim.nonlinear.imperfections import ImuDelay, ServoInput, gyro_bias
from finrocket_sim.nonlinear.model import build_model
from finrocket_sim.nonlinear.plugins import aero_state_slice
from finrocket_sim.nonlinear.simulator import SimulationDiverged, quat_to_euler_zyx
from finrocket_sim.params.schema import Params


def slew_sequence(ref: np.ndarray, command: np.ndarray, dmax: float, nstep: int) -> np.ndarray:
    """Servo references of the next nstep physics steps, ``(nsim, nstep, 4)`` [rad].

    Each step moves the reference towards the command by at most dmax [rad], the servo
    controller's own slew limiter (as `RigSimulator.step` applies it before every step).
    """
    out = np.empty((ref.shape[0], nstep, ref.shape[1]))
    r = ref.copy()
    for k in range(nstep):
        target = command[:, k] if command.ndim == 3 else command  # (nsim, nstep, 4): per step
        r = r + np.clip(target - r, -dmax, dmax)
        out[:, k] = r
    return out


def _quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product a (4,) times b (4, n): the (4, n) quaternions (w, x, y, z)."""
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.array([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
                     w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
                     w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2])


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


class RigBatch:
    """nsim rigs of one preset in one configuration on `mujoco.batch.Batch`.

    Args:
        params: the preset.
        config: ``ideal`` or ``rig``.
        nsim: number of simulations.
        nthread: engine threads (0: all CPUs); results do not depend on it.
        seeds: (nsim,) seeds of each simulation's IMU noise (``rig``); default 0..nsim-1.
        models: optional per-simulation models compiled from the same spec (parameters that
            change the model, e.g. inertia or friction), see `Batch.set_models`.
    """

    def __init__(self, params: Params, config: str = "ideal", nsim: int = 1, *,
                 nthread: int = 0, seeds=None, models=None):
        self.params = params
        self.config = config
        self.nsim = int(nsim)
        self.model = build_model(params, config)
        m = self.model
        self.batch = mj_batch.Batch(m, nsim=self.nsim, nthread=nthread)
        if models is not None:
            self.batch.set_models(models)
        self._qpos = self.batch.bind("qpos")
        self._qvel = self.batch.bind("qvel")
        self._ctrl = self.batch.bind("ctrl")
        self._plugin_state = self.batch.bind("plugin_state")
        self._sensordata = self.batch.bind("sensordata")
        self._hinge_qpos = np.array([m.joint(n).qposadr[0] for n in GIMBAL_JOINTS])
        self._hinge_dof = np.array([m.joint(n).dofadr[0] for n in GIMBAL_JOINTS])
        self._act = np.array([m.actuator(n).id for n in FIN_NAMES])
        self._fin_qpos = (np.array([m.joint(n).qposadr[0] for n in FIN_NAMES])
                          if config == "rig" else None)
        gyro, quat = m.sensor("imu_gyro").adr[0], m.sensor("imu_quat").adr[0]
        self._gyro = slice(gyro, gyro + 3)
        self._quat = slice(quat, quat + 4)
        self._aero = aero_state_slice(m, "aero")
        inv = np.zeros(4)
        mujoco.mju_negQuat(inv, m.body("tunnel").quat)
        self._tunnel_inv = inv
        self._dmax = params.servo.rate_limit * m.opt.timestep
        # rig imperfections, by the rules RigSimulator applies (nonlinear/imperfections.py)
        self._servo_input = ServoInput(params, m.opt.timestep)
        self._imu_delay = ImuDelay(params)
        self._gyro_bias = gyro_bias(params)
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
        self._imu_delay.reset()
        self.rngs = [np.random.default_rng(int(s)) for s in self.seeds]
        self.steps = 0
        self.diverged = np.zeros(self.nsim, dtype=bool)
        self.batch.forward()

    @property
    def time(self) -> float:
        return self.steps * float(self.model.opt.timestep)

    def set_wind(self, wind_world) -> None:
        """Air velocity in the world frame [m/s], (3,) or (nsim, 3); the tunnel's is (-v, 0, 0)."""
        self._plugin_state[:, self._aero.start:self._aero.start + 3] = np.broadcast_to(
            wind_world, (self.nsim, 3))

    def set_scales(self, *, fin_lift=1.0, body_lift=1.0, drag=1.0) -> None:
        """Per-simulation coefficient scales of the aerodynamics (scalars or (nsim,))."""
        s = self._aero.start
        for k, v in enumerate((fin_lift, body_lift, drag)):
            self._plugin_state[:, s + 3 + k] = np.broadcast_to(v, (self.nsim,))

    # --- stepping --------------------------------------------------------------------
    def command(self, fins) -> None:
        """Set every simulation's fin command [rad] ((4,) or (nsim, 4)); clipped to the
        deflection range in ``rig``."""
        fins = np.array(np.broadcast_to(np.asarray(fins, dtype=float), (self.nsim, 4)))
        if self.config == "rig":
            lim = self.params.servo.deflection_range
            fins = np.clip(fins, -lim, lim)
        self._command = fins

    def advance(self, nstep: int, *, strict: bool = True) -> None:
        """Advance every simulation nstep physics steps holding its command, in one engine
        call; then make the read-outs current.

        A simulation whose state goes non-finite or that raises a MuJoCo warning is marked in
        `diverged` (the engine stops stepping it); strict raises SimulationDiverged naming
        them, otherwise the others go on.
        """
        if nstep <= 0:
            return
        ctrl = np.repeat(self._ctrl[:, None, :], nstep, axis=1)
        if self.config == "rig":
            ref = self._ctrl[:, self._act].copy()
            target = (self._servo_input.targets(self._command, self.steps, nstep)
                      if self._servo_input.active else self._command)
            ctrl[:, :, self._act] = slew_sequence(ref, target, self._dmax, nstep)
        else:
            ctrl[:, :, self._act] = self._command[:, None, :]
        clock = mujoco.mjtState.mjSTATE_TIME
        delay = self._imu_delay.active and self.config == "rig"
        rec = self.batch.rollout(nstep, control=ctrl,
                                 control_spec=mujoco.mjtState.mjSTATE_CTRL,
                                 record=[clock, "sensordata"] if delay else [clock])
        if delay:  # each step's sensors, for the IMU's delayed read-outs
            self._imu_delay.record_sequence(rec["sensordata"])
        self.steps += nstep
        self.batch.forward(stage=mujoco.mjtStage.mjSTAGE_VEL)
        # the engine stops a simulation whose warning counters rise: its clock falls behind
        stopped = rec[clock][:, -1, 0] < self.time - 0.5 * float(self.model.opt.timestep)
        finite = (np.all(np.isfinite(self._qpos), axis=1)
                  & np.all(np.isfinite(self._qvel), axis=1))
        self.diverged |= stopped | ~finite
        if strict and np.any(self.diverged):
            ids = np.flatnonzero(self.diverged)
            raise SimulationDiverged(
                f"simulation(s) {', '.join(map(str, ids[:10]))}"
                f"{' ...' if ids.size > 10 else ''} diverged (non-finite state or a MuJoCo "
                f"warning) by t = {self.time:.4f} s")

    # --- read-outs -------------------------------------------------------------------
    def fin_angles(self) -> np.ndarray:
        if self._fin_qpos is None:
            return self._ctrl[:, self._act].copy()
        return self._qpos[:, self._fin_qpos].copy()

    def outputs(self) -> BatchOutputs:
        """The named outputs now (draws IMU noise in ``rig``: call once per sample)."""
        sd = self._sensordata
        rates = sd[:, self._gyro].copy()
        if self.config == "rig" and self._imu_delay.active:  # the values of instant t - D
            sd = self._imu_delay.delayed(sd)
        att = quat_to_euler_zyx(_quat_mul(self._tunnel_inv, sd[:, self._quat].T)).T
        gyro = sd[:, self._gyro].copy()
        if self.config == "rig":
            imu = self.params.imu
            noise = np.array([(r.standard_normal(3), r.standard_normal(3)) for r in self.rngs])
            gyro = np.clip(gyro + self._gyro_bias + imu.gyro_noise * noise[:, 0],
                           -imu.gyro_range, imu.gyro_range)
            att = att + imu.attitude_noise * noise[:, 1]
            att[:, 0] = (att[:, 0] + np.pi) % (2 * np.pi) - np.pi
        return BatchOutputs(time=self.time, euler=self._qpos[:, self._hinge_qpos].copy(),
                            euler_rates=self._qvel[:, self._hinge_dof].copy(),
                            body_rates=rates, fin_commands=self._command.copy(),
                            fin_angles=self.fin_angles(), imu_gyro=gyro, imu_euler=att)
