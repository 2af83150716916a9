"""The previous implementation of the nonlinear run, kept for the benchmarks only.

Before the run stepped inside the engine, `NonlinearBackend` made one Python call per
sample and `RigSimulator.step` one per physics step (the ``rig`` servo's slew limiter in
Python before every `mj_step`), and read the sensors as `mj_step` left them (from the
start of the last physics step). This is that loop, as it was, on today's model: the
benchmark's baseline for what the engine-stepped run gains. Not used by the package.
"""

from __future__ import annotations

import mujoco
import numpy as np

from finrocket_sim.nonlinear.simulator import RigSimulator, quat_to_euler_zyx


class PreviousRigSimulator(RigSimulator):
    """RigSimulator with the previous stepping (Python per physics step) and read-outs."""

    def step(self, fins=None, nstep: int = 1) -> None:
        if fins is not None:
            self.command(fins)
        m, d = self.model, self.data
        dmax = self.params.servo.rate_limit * m.opt.timestep
        for _ in range(nstep):
            if self.config == "rig":
                ref = d.ctrl[self._act]
                d.ctrl[self._act] = ref + np.clip(self._command - ref, -dmax, dmax)
            else:
                d.ctrl[self._act] = self._command
            mujoco.mj_step(m, d)
        self._check()

    def previous_outputs(self) -> np.ndarray:
        """(19,) euler, euler rates, body rates, fin angles, gyro, attitude, as read then."""
        d = self.data
        res = np.zeros(6)
        mujoco.mj_objectVelocity(self.model, d, mujoco.mjtObj.mjOBJ_XBODY,
                                 self.model.body("rocket").id, res, 1)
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
                               self.fin_angles(), gyro, att])


def previous_run(scenario) -> np.ndarray:
    """(n, 22) rows per sample, in the previous loop's order (no video frames)."""
    p = scenario.params
    sim = PreviousRigSimulator(p, scenario.config, seed=scenario.rngs()[1])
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
        sim.set_wind(wind_world[i])
        sim.command(cmds[i])
        rec[i] = np.concatenate([sim.previous_outputs(), air[i]])
        if i == n - 1:
            break
        sim.step(None, per)
    return rec
