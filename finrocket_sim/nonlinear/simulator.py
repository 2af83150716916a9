"""The nonlinear rig as a stepping simulator with named read-outs.

Names keep the three kinds of rate apart: ``euler_rates`` are the gimbal joint rates
(phidot, thetadot, psidot), ``body_rates`` the angular velocity in body axes (p, q, r),
``imu_gyro`` what the IMU reports (body rates, saturated per axis and noisy in ``rig``).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from finrocket_sim.nonlinear.imperfections import ImuDelay, ServoInput, gyro_bias
from finrocket_sim.nonlinear.model import FIN_NAMES, GIMBAL_JOINTS, build_model
from finrocket_sim.nonlinear.plugins import aero_state_slice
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


def quat_to_euler_zyx(q: np.ndarray) -> np.ndarray:
    """(phi, theta, psi) [rad] of a unit quaternion (w, x, y, z), R = Rz(psi) Ry(theta) Rx(phi)."""
    w, x, y, z = q
    phi = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    theta = np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0))
    psi = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return np.array([phi, theta, psi])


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
        self._hinge_qpos = np.array([m.joint(n).qposadr[0] for n in GIMBAL_JOINTS])
        self._hinge_dof = np.array([m.joint(n).dofadr[0] for n in GIMBAL_JOINTS])
        self._act = np.array([m.actuator(n).id for n in FIN_NAMES])
        self._fin_qpos = (np.array([m.joint(n).qposadr[0] for n in FIN_NAMES])
                          if config == "rig" else None)
        self._rocket = m.body("rocket").id
        self._tunnel_quat = m.body("tunnel").quat.copy()
        self._gyro = slice(m.sensor("imu_gyro").adr[0], m.sensor("imu_gyro").adr[0] + 3)
        self._quat = slice(m.sensor("imu_quat").adr[0], m.sensor("imu_quat").adr[0] + 4)
        self._aero_state = aero_state_slice(m, "aero") if aero else None
        # rig imperfections (nonlinear/imperfections.py): servo frame hold and deadband,
        # IMU delay and bias; all off with the paper preset's defaults
        self._servo_input = ServoInput(params, m.opt.timestep)
        self._imu_delay = ImuDelay(params)
        self._gyro_bias = gyro_bias(params)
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
        self._imu_delay.reset()
        self._steps = 0
        self.rng = np.random.default_rng(self.seed)
        mujoco.mj_forward(self.model, self.data)

    @property
    def time(self) -> float:
        return float(self.data.time)

    def set_wind(self, wind_world: np.ndarray) -> None:
        """Air velocity in the world frame [m/s]; the tunnel's is (-v, 0, 0)."""
        self.data.plugin_state[self._aero_state][:3] = wind_world

    def wind(self) -> np.ndarray:
        return self.data.plugin_state[self._aero_state][:3].copy()

    def set_scales(self, *, fin_lift: float = 1.0, body_lift: float = 1.0,
                   drag: float = 1.0) -> None:
        """Per-simulation coefficient scales of the aerodynamics (1 = preset)."""
        self.data.plugin_state[self._aero_state][3:6] = (fin_lift, body_lift, drag)

    # --- stepping --------------------------------------------------------------------
    def command(self, fins: np.ndarray) -> None:
        """Set the fin command [rad]; in ``rig`` clipped to the deflection range."""
        fins = np.asarray(fins, dtype=float)
        if self.config == "rig":
            lim = self.params.servo.deflection_range
            fins = np.clip(fins, -lim, lim)
        self._command = fins

    def step(self, fins: np.ndarray | None = None, nstep: int = 1) -> None:
        """Advance nstep physics steps holding the fin command [rad].

        In ``rig`` the servo reference slews towards the command at the servo's rate
        limit (the servo controller's own slew limiter), then the position servo tracks it.
        """
        if fins is not None:
            self.command(fins)
        m, d = self.model, self.data
        dmax = self.params.servo.rate_limit * m.opt.timestep
        servo, delay = self._servo_input, self._imu_delay
        for _ in range(nstep):
            if self.config == "rig":
                target = (servo.target_at(self._command, self._steps) if servo.active
                          else self._command)
                ref = d.ctrl[self._act]
                d.ctrl[self._act] = ref + np.clip(target - ref, -dmax, dmax)
            else:
                d.ctrl[self._act] = self._command
            mujoco.mj_step(m, d)
            self._steps += 1
            if delay.active and self.config == "rig":
                delay.record(d.sensordata)
        self._check()

    def _check(self) -> None:
        d = self.data
        if not (np.all(np.isfinite(d.qpos)) and np.all(np.isfinite(d.qvel))):
            raise SimulationDiverged(f"non-finite state at t = {d.time:.4f} s")
        bad = [mujoco.mjtWarning(i).name for i in range(len(d.warning))
               if d.warning[i].number > 0]
        if bad:
            raise SimulationDiverged(f"MuJoCo warning(s) {', '.join(bad)} by t = {d.time:.4f} s")

    # --- read-outs -------------------------------------------------------------------
    def body_rates(self) -> np.ndarray:
        """(p, q, r) [rad/s]: rocket angular velocity in body axes."""
        res = np.zeros(6)
        mujoco.mj_objectVelocity(self.model, self.data, mujoco.mjtObj.mjOBJ_XBODY,
                                 self._rocket, res, 1)
        return res[:3].copy()

    def fin_angles(self) -> np.ndarray:
        if self._fin_qpos is None:
            return self.data.ctrl[self._act].copy()
        return self.data.qpos[self._fin_qpos].copy()

    def imu(self) -> tuple[np.ndarray, np.ndarray]:
        """(gyro (3,) [rad/s], attitude (phi, theta, psi) [rad]) as the IMU reports them."""
        d = self.data
        sensors = d.sensordata
        if self.config == "rig" and self._imu_delay.active:  # the values of instant t - D
            sensors = self._imu_delay.delayed(d.sensordata)
        gyro = sensors[self._gyro].copy()
        quat = np.zeros(4)
        inv = np.zeros(4)
        mujoco.mju_negQuat(inv, self._tunnel_quat)
        mujoco.mju_mulQuat(quat, inv, sensors[self._quat])
        att = quat_to_euler_zyx(quat)
        if self.config == "rig":
            imu = self.params.imu
            gyro = np.clip(gyro + self._gyro_bias + imu.gyro_noise * self.rng.standard_normal(3),
                           -imu.gyro_range, imu.gyro_range)
            att = att + imu.attitude_noise * self.rng.standard_normal(3)
            att[0] = (att[0] + np.pi) % (2 * np.pi) - np.pi  # noise must not leave +-pi
        return gyro, att

    def outputs(self) -> Outputs:
        """The named outputs now (draws IMU noise in ``rig``: call once per sample)."""
        gyro, att = self.imu()
        d = self.data
        return Outputs(time=self.time, euler=d.qpos[self._hinge_qpos].copy(),
                       euler_rates=d.qvel[self._hinge_dof].copy(),
                       body_rates=self.body_rates(), fin_commands=self._command.copy(),
                       fin_angles=self.fin_angles(), imu_gyro=gyro, imu_euler=att)

    def paper_state(self) -> np.ndarray:
        """(12,) state in the paper's order; r and rdot are zero (the gimbal holds the CM)."""
        x = np.zeros(12)
        x[6:9] = self.data.qpos[self._hinge_qpos]
        x[9:12] = self.data.qvel[self._hinge_dof]
        return x
