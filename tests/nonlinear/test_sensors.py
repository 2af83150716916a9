"""The IMU's sensor values from the gimbal's kinematics equal MuJoCo's own sensors."""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest

from finrocket_sim.nonlinear.model import build_model
from finrocket_sim.nonlinear.sensors import ImuSensors
from finrocket_sim.params import load_preset


@pytest.mark.parametrize("config", ["ideal", "rig"])
@pytest.mark.parametrize("order", ["zyx", "xyz", "zxy", "yxz"])
def test_kinematic_sensors_are_mujocos_sensors(config, order):
    """At random states (angles over +-3 rad, rates up to 30 rad/s, so the rig's gyro
    cutoff clips some), the closed forms give MuJoCo's gyro and framequat sensors after
    mj_forward, and the rocket's body rates of mj_objectVelocity, in every Euler order."""
    p = load_preset("paper")
    p = dataclasses.replace(p, gimbal=dataclasses.replace(p.gimbal, euler_order=order))
    m = build_model(p, config)
    d = mujoco.MjData(m)
    sensors = ImuSensors(m)
    rng = np.random.default_rng(4)
    n = 50
    qpos = rng.uniform(-3.0, 3.0, (n, m.nq))
    qvel = rng.uniform(-30.0, 30.0, (n, m.nv))
    values, rates = sensors.read(qpos, qvel)
    clipped = 0
    for k in range(n):
        d.qpos[:], d.qvel[:] = qpos[k], qvel[k]
        mujoco.mj_forward(m, d)
        # two routes to one vector: MuJoCo goes through the spatial velocity at the CoM
        # frame, these sum hinge axes; 1e-13 is a few dozen round-offs of a 30 rad/s rate
        np.testing.assert_allclose(values[k], d.sensordata, rtol=0, atol=1e-13)
        res = np.zeros(6)
        mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_XBODY, m.body("rocket").id, res, 1)
        np.testing.assert_allclose(rates[k], res[:3], rtol=0, atol=1e-13)
        clipped += np.any(np.abs(rates[k]) > np.abs(values[k, sensors.gyro]) + 1e-9)
    # the rig's gyro saturates at its range (the sensor's cutoff); ideal has none
    assert (clipped > 0) == (config == "rig" and m.sensor_cutoff[m.sensor("imu_gyro").id] > 0)


@pytest.mark.parametrize("config", ["ideal", "rig"])
def test_a_batch_reads_each_state_as_it_reads_it_alone(config):
    """The batch form gives every state the bits the one-state form gives it (a batch run
    must equal the simulator's run of the same rig), in every Euler order."""
    p = load_preset("paper")
    rng = np.random.default_rng(7)
    for order in ("zyx", "xyz", "zxy", "yxz"):
        q = dataclasses.replace(p, gimbal=dataclasses.replace(p.gimbal, euler_order=order))
        m = build_model(q, config)
        sensors = ImuSensors(m)
        qpos = rng.uniform(-3.0, 3.0, (40, m.nq))
        qvel = rng.uniform(-30.0, 30.0, (40, m.nv))
        values, rates = sensors.read(qpos, qvel)
        for k in range(qpos.shape[0]):
            one_values, one_rates = sensors.read(qpos[k:k + 1], qvel[k:k + 1])
            np.testing.assert_array_equal(values[k], one_values[0])
            np.testing.assert_array_equal(rates[k], one_rates[0])


def test_a_copied_or_pickled_reader_reads_from_its_own_arrays():
    """The compiled read-out is given the addresses of the reader's link arrays: a copy
    (or an unpickled reader, e.g. in a worker process) must use its own, not the
    original's, which may be gone."""
    import copy
    import gc
    import pickle

    m = build_model(load_preset("paper"), "rig")
    rng = np.random.default_rng(3)
    qpos, qvel = rng.uniform(-1, 1, (8, m.nq)), rng.uniform(-5, 5, (8, m.nv))
    original = ImuSensors(m)
    expected = original.read(qpos, qvel)
    copies = [copy.deepcopy(original), pickle.loads(pickle.dumps(original))]
    del original
    gc.collect()
    _ = [np.full(64, np.nan) for _ in range(1000)]  # reuse the freed memory
    for reader in copies:
        got = reader.read(qpos, qvel)
        np.testing.assert_array_equal(got[0], expected[0])
        np.testing.assert_array_equal(got[1], expected[1])
