"""The previous implementation of the nonlinear run, kept for the benchmarks only.

Before the run stepped inside the engine, `NonlinearBackend` made one Python call per
sample and the one-rig simulator's step one per physics step (the ``rig`` servo's slew
limiter in Python before every `mj_step`), and read the sensors as `mj_step` left them
(from the start of the last physics step). This is that loop, as it was, on today's model:
the benchmark's baseline for what the engine-stepped run gains. It runs on the MjData of a
live rig (`RigBatch(..., live=True)`), which gives it the model, the reset, the wind and the
command clipping, and steps that data itself. Not used by the package.
"""

from __future__ import annotations

import mujoco
import numpy as np

from finrocket_sim.nonlinear.batch import RigBatch
from finrocket_sim.nonlinear.readouts import SimulationDiverged, quat_to_euler_zyx


class PreviousRig:
    """A live rig stepped the previous way (Python per physics step), read the previous way
    (MuJoCo's sensors and body velocity as the last `mj_step` left them)."""

    def __init__(self, params, config: str, *, seed: int = 0):
        self.params, self.config = params, config
        self.rig = RigBatch(params, config, live=True, seeds=[seed])
        m = self.model = self.rig.model
        self.data = self.rig.data
        lay = self.rig.layout
        self._act, self._hinge_qpos, self._hinge_dof = lay.actuators, lay.hinge_qpos, lay.hinge_dof
        self._tunnel_inv = lay.tunnel_inv
        gyro, quat = int(m.sensor("imu_gyro").adr[0]), int(m.sensor("imu_quat").adr[0])
        self._gyro, self._quat = slice(gyro, gyro + 3), slice(quat, quat + 4)
        self._rocket = m.body("rocket").id
        self.rng = self.rig.rngs[0]

    def reset(self, **state) -> None:
        self.rig.reset(**state)
        self.rng = self.rig.rngs[0]  # the seed's generator, drawn from here only

    def step(self, nstep: int = 1) -> None:
        m, d = self.model, self.data
        command = self.rig.held_command()[0]  # clipped to the deflection range in rig
        dmax = self.params.servo.rate_limit * m.opt.timestep
        for _ in range(nstep):
            if self.config == "rig":
                ref = d.ctrl[self._act]
                d.ctrl[self._act] = ref + np.clip(command - ref, -dmax, dmax)
            else:
                d.ctrl[self._act] = command
            mujoco.mj_step(m, d)
        if not (np.all(np.isfinite(d.qpos)) and np.all(np.isfinite(d.qvel))):
            raise SimulationDiverged(f"non-finite state at t = {d.time:.4f} s")
        if d.warning.number.any():
            raise SimulationDiverged(f"MuJoCo warning(s) by t = {d.time:.4f} s")

    def previous_outputs(self) -> np.ndarray:
        """(19,) euler, euler rates, body rates, fin angles, gyro, attitude, as read then."""
        d = self.data
        res = np.zeros(6)
        mujoco.mj_objectVelocity(self.model, d, mujoco.mjtObj.mjOBJ_XBODY, self._rocket, res, 1)
        gyro = d.sensordata[self._gyro].copy()
        quat = np.zeros(4)
        mujoco.mju_mulQuat(quat, self._tunnel_inv, d.sensordata[self._quat])
        att = quat_to_euler_zyx(quat)
        if self.config == "rig":
            imu = self.params.imu
            gyro = np.clip(gyro + imu.gyro_noise * self.rng.standard_normal(3),
                           -imu.gyro_range, imu.gyro_range)
            att = att + imu.attitude_noise * self.rng.standard_normal(3)
            att[0] = (att[0] + np.pi) % (2 * np.pi) - np.pi
        return np.concatenate([d.qpos[self._hinge_qpos], d.qvel[self._hinge_dof], res[:3],
                               self.rig.fin_angles()[0], gyro, att])


def previous_run(scenario) -> np.ndarray:
    """(n, 22) rows per sample, in the previous loop's order (no video frames)."""
    p = scenario.params
    sim = PreviousRig(p, scenario.config, seed=scenario.rngs()[1])
    ini = scenario.initial
    sim.reset(euler=ini.euler, euler_rates=ini.euler_rates, fins=ini.fins)
    cmds = scenario.fin_commands()
    air = scenario.air_velocity()
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, sim.model.body("tunnel").quat)
    wind_world = air @ rot.reshape(3, 3).T
    n, per = cmds.shape[0], scenario.steps_per_sample
    rec = np.empty((n, 22))
    for i in range(n):
        sim.rig.set_wind(wind_world[i])
        sim.rig.command(cmds[i])
        rec[i] = np.concatenate([sim.previous_outputs(), air[i]])
        if i == n - 1:
            break
        sim.step(per)
    return rec
