"""The nonlinear rig as a stepping simulator with named read-outs.

Names keep the three kinds of rate apart: ``euler_rates`` are the gimbal joint rates
(phidot, thetadot, psidot), ``body_rates`` the angular velocity in body axes (p, q, r),
``imu_gyro`` what the IMU reports (body rates, saturated per axis and noisy in ``rig``).

Read-outs describe the instant they are read at. After `mj_step` MuJoCo's derived fields
(sensors, body velocities) are those of the start of the last step, one step late; so the
IMU's sensor values and the body rates are computed from the current state by the
gimbal's kinematics (`finrocket_sim.nonlinear.sensors`, equal to MuJoCo's sensors at that
state to round-off), which leaves the state, and so the next step, untouched.

Stepping takes one engine call per `step`, however many physics steps it holds: the
``rig`` servo's slew limiter depends only on the command and its own previous output, so
its reference for every step is computed in advance (`servo_inputs`, the same recurrence
as `finrocket_sim.nonlinear.imperfections.slew_sequence`) and handed to the engine as a control
sequence (`mujoco.rollout`): the same `mj_step` calls in the same order as stepping one
at a time, bit for bit.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from mujoco import rollout as mj_rollout

from finrocket_sim.core.linalg import rows_times
from finrocket_sim.nonlinear.imperfections import (
    ImuDelay,
    ServoInput,
    gyro_bias,
    slew_sequence,
)
from finrocket_sim.nonlinear.layout import RigLayout
from finrocket_sim.nonlinear.model import build_model
from finrocket_sim.nonlinear.sensors import ImuSensors
from finrocket_sim.params.schema import Params

PAPER_STATE = ("x", "y", "z", "xdot", "ydot", "zdot",
               "phi", "theta", "psi", "phidot", "thetadot", "psidot")


class SimulationDiverged(RuntimeError):
    """The physics produced non-finite numbers or MuJoCo raised a warning mid-run."""


@dataclass(frozen=True)
class Outputs:
    """One sample of the rig's named outputs (SI units)."""

    time: float  # [s]
    euler: np.ndarray  # (3,) gimbal angles (phi, theta, psi) [rad], roll unwrapped
    euler_rates: np.ndarray  # (3,) gimbal joint rates (phidot, thetadot, psidot) [rad/s]
    body_rates: np.ndarray  # (3,) angular velocity in body axes (p, q, r) [rad/s]
    fin_commands: np.ndarray  # (4,) commanded deflections [rad]
    fin_angles: np.ndarray  # (4,) actual deflections [rad] (= command in ``ideal``)
    imu_gyro: np.ndarray  # (3,) IMU body rates [rad/s]: saturated and noisy in ``rig``
    imu_euler: np.ndarray  # (3,) IMU attitude as 3-2-1 angles [rad], roll wrapped to +-pi


#: the engine state a recorded step holds (time, qpos, qvel, act, plugin state, ...)
STATE_SPEC = mujoco.mjtState.mjSTATE_FULLPHYSICS
_CTRL_SPEC = int(mujoco.mjtState.mjSTATE_CTRL)


def state_fields(model: mujoco.MjModel, states: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(qpos (n, nq), qvel (n, nv)) views of engine states (n, `STATE_SPEC` size): the
    state vector holds its components in the order of their mjtState bits."""
    q0 = mujoco.mj_stateSize(model, mujoco.mjtState.mjSTATE_TIME)
    v0 = q0 + model.nq
    return states[:, q0:v0], states[:, v0:v0 + model.nv]


def quat_to_euler_zyx(q: np.ndarray) -> np.ndarray:
    """(phi, theta, psi) [rad] of a unit quaternion (w, x, y, z), R = Rz(psi) Ry(theta) Rx(phi)."""
    w, x, y, z = q
    phi = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    theta = np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0))
    psi = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return np.array([phi, theta, psi])


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product a (4,) times b (4, n): the (4, n) quaternions (w, x, y, z), in the
    operation order of `mujoco.mju_mulQuat` (so the same bits)."""
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.array([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
                     w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
                     w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2])


def imu_readings(gyro: np.ndarray, quat: np.ndarray, tunnel_inv: np.ndarray,
                 noise: np.ndarray | None = None, *, gyro_noise=0.0, attitude_noise=0.0,
                 gyro_range=np.inf, bias=0.0) -> tuple[np.ndarray, np.ndarray]:
    """What the IMU reports from its sensors' values: (n, 3) gyro [rad/s] and attitude
    (phi, theta, psi) [rad] from (n, 3) `imu_gyro` and (n, 4) `imu_quat` sensor values.

    The attitude is relative to the tunnel (tunnel_inv: the inverse of its quaternion).
    With noise ((n, 2, 3) standard normal draws: gyro, then attitude; ``rig``) the gyro
    gets its bias [rad/s] and gyro_noise times the first draws and saturates at
    gyro_range, the attitude attitude_noise times the second, and roll is wrapped to
    +-pi. The figures are scalars or (n, 1), one per row (a batch's runs).
    """
    att = quat_to_euler_zyx(quat_mul(tunnel_inv, quat.T)).T
    gyro = gyro.copy()
    if noise is not None:
        gyro = np.clip(gyro + bias + gyro_noise * noise[:, 0], -gyro_range, gyro_range)
        att = att + attitude_noise * noise[:, 1]
        att[:, 0] = (att[:, 0] + np.pi) % (2 * np.pi) - np.pi  # noise must not leave +-pi
    return gyro, att


def world_air(layout: RigLayout, air_tunnel: np.ndarray) -> np.ndarray:
    """Air velocities (..., 3) in the tunnel's axes [m/s] turned into the world frame (the
    same bits for one row or many)."""
    return rows_times(air_tunnel, layout.tunnel_to_world())


class RigSimulator:
    """The MuJoCo rig of a preset in one configuration, stepped with fin commands.

    Args:
        params: the preset.
        config: ``ideal`` or ``rig`` (see finrocket_sim.nonlinear.model).
        seed: seed of the IMU noise generator (``rig``); the same seed gives the same run.
        aero: False removes the aerodynamics plugin (bare engine).
        scene: build with the tunnel scene (cameras, lights) for rendering.
    """

    def __init__(self, params: Params, config: str = "ideal", *, seed: int = 0,
                 aero: bool = True, scene: bool = False):
        self.params = params
        self.config = config
        self.model = build_model(params, config, aero=aero, scene=scene)
        self.data = mujoco.MjData(self.model)
        m = self.model
        self.layout = lay = RigLayout.of(m)
        self._hinge_qpos, self._hinge_dof = lay.hinge_qpos, lay.hinge_dof
        self._act, self._fin_qpos = lay.actuators, lay.fin_qpos
        self._tunnel_inv = lay.tunnel_inv
        self._sensors = ImuSensors(m)
        self._gyro, self._quat = self._sensors.gyro, self._sensors.quat
        self._aero_state = lay.aero_state
        self._dmax = params.servo.rate_limit * m.opt.timestep
        self._slew = None
        if config == "rig":
            self._slew = slew_sequence
        # rig imperfections, by the rules RigBatch applies too (nonlinear/imperfections.py)
        self._servo_input = ServoInput(params, m.opt.timestep)
        self._imu_delay = ImuDelay(params)
        self._gyro_bias = gyro_bias(params)
        self._engine = mj_rollout.Rollout(nthread=0)  # on the calling thread
        self._state = np.empty(mujoco.mj_stateSize(m, STATE_SPEC))
        self.seed = seed
        self.reset()

    # --- state -----------------------------------------------------------------------
    def reset(self, *, euler=(0.0, 0.0, 0.0), euler_rates=(0.0, 0.0, 0.0),
              fins=(0.0, 0.0, 0.0, 0.0)) -> None:
        """Reset to gimbal angles (phi, theta, psi) [rad], their rates [rad/s], fin angles."""
        mujoco.mj_resetDataKeyframe(self.model, self.data, 0)
        self.data.qpos[self._hinge_qpos] = euler
        self.data.qvel[self._hinge_dof] = euler_rates
        fins = np.asarray(fins, dtype=float)
        if self._fin_qpos is not None:
            self.data.qpos[self._fin_qpos] = fins
        self.data.ctrl[self._act] = fins
        self._command = fins.copy()
        self._servo_input.reset(fins)
        self._steps = 0
        self.rng = np.random.default_rng(self.seed)
        mujoco.mj_forward(self.model, self.data)
        self._imu_delay.reset(self._readings()[0])

    @property
    def time(self) -> float:
        return float(self.data.time)

    def set_wind(self, wind_world: np.ndarray) -> None:
        """Air velocity in the world frame [m/s]; the tunnel's is (-v, 0, 0)."""
        self.data.plugin_state[self._aero_state][:3] = wind_world

    def set_air(self, air_tunnel: np.ndarray) -> None:
        """Air velocity in the tunnel's axes [m/s]: (-v, 0, 0) is the free stream."""
        self.set_wind(world_air(self.layout, air_tunnel))

    def wind(self) -> np.ndarray:
        return self.data.plugin_state[self._aero_state][:3].copy()

    def set_scales(self, *, fin_lift: float = 1.0, body_lift: float = 1.0,
                   drag: float = 1.0) -> None:
        """Per-simulation coefficient scales of the aerodynamics (1 = preset)."""
        self.data.plugin_state[self._aero_state][3:6] = (fin_lift, body_lift, drag)

    def get_state(self) -> np.ndarray:
        """The engine state now (`STATE_SPEC`: time, qpos, qvel, act, plugin state, ...)."""
        out = np.empty_like(self._state)
        mujoco.mj_getState(self.model, self.data, out, STATE_SPEC)
        return out

    # --- stepping --------------------------------------------------------------------
    def command(self, fins: np.ndarray) -> None:
        """Set the fin command [rad]; in ``rig`` clipped to the deflection range."""
        fins = np.asarray(fins, dtype=float)
        if self.config == "rig":
            lim = self.params.servo.deflection_range
            fins = np.clip(fins, -lim, lim)
        self._command = fins

    def step(self, fins: np.ndarray | None = None, nstep: int = 1) -> None:
        """Advance nstep physics steps holding the fin command [rad], in one engine call.

        In ``rig`` the servo reference slews towards the command at the servo's rate
        limit (the servo controller's own slew limiter), then the position servo tracks it.
        """
        if fins is not None:
            self.command(fins)
        if nstep <= 0:
            return
        self.advance(self.servo_inputs(self._command[None], nstep))

    def servo_inputs(self, commands: np.ndarray, per: int) -> np.ndarray:
        """The engine's ctrl for the next ``len(commands) * per`` physics steps, each
        command (k, 4) [rad, as `command` sets them] held over ``per`` steps.

        ``ideal`` takes the command as the fin angle; in ``rig`` the position servo's
        reference slews at the rate limit, starting from the current reference. An
        interval whose first slew step leaves the reference as it is holds it throughout
        (the slew is at its fixed point), so the recurrence runs only while the fins move.
        """
        d = self.data
        n = commands.shape[0]
        ctrl = np.empty((n, per, self.model.nu))
        ctrl[:] = d.ctrl
        if self.config != "rig":
            ctrl[:, :, self._act] = commands[:, None, :]
            return ctrl.reshape(n * per, -1)
        ref = d.ctrl[self._act][None].copy()
        servo = self._servo_input
        for i in range(n):
            cmd = commands[i][None]
            if servo.active:  # frame hold and deadband: a target per physics step
                seq = self._slew(ref, servo.targets(cmd, self._steps + i * per, per),
                                 self._dmax, per)[0]
                ctrl[i][:, self._act] = seq
                ref = seq[-1:]
                continue
            first = self._slew(ref, cmd, self._dmax, 1)[:, 0]
            if first.tobytes() == ref.tobytes():  # bit for bit, signed zeros included
                ctrl[i][:, self._act] = first[0]
            else:
                seq = self._slew(ref, cmd, self._dmax, per)[0]
                ctrl[i][:, self._act] = seq
                first = seq[-1:]
            ref = first
        return ctrl.reshape(n * per, -1)

    def advance(self, ctrl: np.ndarray, states: np.ndarray | None = None) -> None:
        """Advance ``len(ctrl)`` physics steps in one engine call, the actuators' inputs of
        step j being ctrl[j] (nu,); states (len(ctrl), state size), if given, receives the
        engine state (`STATE_SPEC`) after each step.

        Raises SimulationDiverged on a non-finite state or a MuJoCo warning (the engine
        stops at the first warning).
        """
        m, d = self.model, self.data
        nstep = ctrl.shape[0]
        if nstep == 0:
            return
        mujoco.mj_getState(m, d, self._state, STATE_SPEC)
        delay = self.imu_delayed
        if delay and states is None:  # each instant's state, for the delayed IMU
            states = np.empty((nstep, self._state.size))
        self._engine.rollout([m], [d], self._state[None], ctrl[None],
                             control_spec=_CTRL_SPEC, nstep=nstep, skip_checks=True,
                             initial_warmstart=d.qacc_warmstart[None].copy(),
                             state=None if states is None else states[None])
        self._steps += nstep
        if delay:
            qpos, qvel = state_fields(m, states[-self._imu_delay.lookback:])
            self._imu_delay.record_sequence(self._sensors.read(qpos, qvel)[0])
        self._check()

    def refresh_derived(self) -> None:
        """Recompute the position and velocity stages (sensors, body velocities) at the
        current state (`mujoco.mj_step1`: no state changes), for readers of the live data."""
        mujoco.mj_step1(self.model, self.data)

    def _check(self) -> None:
        d = self.data
        if not (np.all(np.isfinite(d.qpos)) and np.all(np.isfinite(d.qvel))):
            raise SimulationDiverged(f"non-finite state at t = {d.time:.4f} s")
        counts = d.warning.number
        if counts.any():
            bad = [mujoco.mjtWarning(i).name for i in np.flatnonzero(counts)]
            raise SimulationDiverged(
                f"MuJoCo warning(s) {', '.join(bad)} by t = {d.time:.4f} s")

    # --- read-outs -------------------------------------------------------------------
    def _readings(self) -> tuple[np.ndarray, np.ndarray]:
        """(sensor values (nsensordata,), body rates (3,)) at the current state."""
        sd, rates = self._sensors.read(self.data.qpos[None], self.data.qvel[None])
        return sd[0], rates[0]

    def body_rates(self) -> np.ndarray:
        """(p, q, r) [rad/s]: rocket angular velocity in body axes, now."""
        return self._readings()[1]

    def fin_angles(self) -> np.ndarray:
        if self._fin_qpos is None:
            return self.data.ctrl[self._act].copy()
        return self.data.qpos[self._fin_qpos].copy()

    def imu(self, sensors: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(gyro (3,) [rad/s], attitude (phi, theta, psi) [rad]) as the IMU reports them now
        (sensors: this instant's sensor values, when the caller has them)."""
        if self.imu_delayed:  # the values of instant t - D
            sd = self._imu_delay.delayed()
        else:
            sd = self._readings()[0] if sensors is None else sensors
        gyro, att = self._imu_report(sd[None, self._gyro], sd[None, self._quat])
        return gyro[0], att[0]

    def _imu_report(self, gyro: np.ndarray, quat: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """`imu_readings` of n sensor rows; in ``rig`` each row draws its noise from this
        simulator's generator, in row order (the same stream as one row at a time)."""
        if self.config != "rig":
            return imu_readings(gyro, quat, self._tunnel_inv)
        imu = self.params.imu
        return imu_readings(gyro, quat, self._tunnel_inv,
                            self.rng.standard_normal((gyro.shape[0], 2, 3)),
                            gyro_noise=imu.gyro_noise, attitude_noise=imu.attitude_noise,
                            gyro_range=imu.gyro_range, bias=self._gyro_bias)

    def outputs(self) -> Outputs:
        """The named outputs now (draws IMU noise in ``rig``: call once per sample)."""
        sensors, rates = self._readings()
        gyro, att = self.imu(sensors)
        d = self.data
        return Outputs(time=self.time, euler=d.qpos[self._hinge_qpos].copy(),
                       euler_rates=d.qvel[self._hinge_dof].copy(),
                       body_rates=rates, fin_commands=self._command.copy(),
                       fin_angles=self.fin_angles(), imu_gyro=gyro, imu_euler=att)

    @property
    def imu_delayed(self) -> bool:
        """Whether the IMU reports late (``imu.filter_delay`` in ``rig``): its read-outs
        then need the steps in between (`imu`), not only the states (`outputs_of`)."""
        return self.config == "rig" and self._imu_delay.active

    def outputs_of(self, states: np.ndarray, *,
                   imu: tuple[np.ndarray, np.ndarray] | None = None) -> dict[str, np.ndarray]:
        """The read-outs of many engine states at once (n, `STATE_SPEC` size), as `outputs`
        gives them one state at a time: ``euler``, ``euler_rates``, ``body_rates``,
        ``imu_gyro``, ``imu_euler``, each (n, 3). IMU noise (``rig``) is drawn row by row
        from this simulator's generator, as n calls of `outputs` would draw it; imu:
        (gyro, attitude) (n, 3) each, read by `imu` as the states were reached, instead
        (a delayed IMU).

        The sensor values come from the gimbal's kinematics, as `outputs` reads them.
        """
        m = self.model
        qpos, qvel = state_fields(m, states)
        sd, rates = self._sensors.read(qpos, qvel)
        if imu is not None:
            gyro, att = imu
        elif self.imu_delayed:
            raise ValueError("outputs_of reads each state at its own instant; an IMU delay "
                             "(imu.filter_delay) needs the read-outs taken along the way (imu=)")
        else:
            gyro, att = self._imu_report(sd[:, self._gyro], sd[:, self._quat])
        return {"euler": qpos[:, self._hinge_qpos], "euler_rates": qvel[:, self._hinge_dof],
                "body_rates": rates, "imu_gyro": gyro, "imu_euler": att}

    def fin_angles_of(self, states: np.ndarray, ctrl: np.ndarray) -> np.ndarray:
        """(n, 4) fin angles [rad] of engine states reached by steps whose last ctrl rows
        were ctrl (n, nu), as `fin_angles` reads them: the fin joints in ``rig``, the
        commanded angle (the ctrl, not part of the state) in ``ideal``."""
        if self._fin_qpos is None:
            return ctrl[:, self._act]
        return state_fields(self.model, states)[0][:, self._fin_qpos]

    def paper_state(self) -> np.ndarray:
        """(12,) state in the paper's order; r and rdot are zero (the gimbal holds the CM)."""
        x = np.zeros(12)
        x[6:9] = self.data.qpos[self._hinge_qpos]
        x[9:12] = self.data.qvel[self._hinge_dof]
        return x
