"""The batch engine (finrocket_sim.nonlinear.batch) against live rigs: `RigBatch` with
``live=True``, one simulation on an MjData of its own stepped by `mujoco.rollout`, a
different engine from `mujoco.batch.Batch`, expected to give the same bits."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from finrocket_sim.nonlinear.batch import RigBatch
from finrocket_sim.nonlinear.imperfections import slew_sequence
from finrocket_sim.nonlinear.readouts import SimulationDiverged
from finrocket_sim.params import load_preset

P = load_preset("paper")
DEG = math.pi / 180


def _commands(k: int, nsim: int) -> np.ndarray:
    """Different fin commands per simulation and per interval [rad] (rig range: 25 deg)."""
    i = np.arange(nsim)[:, None]
    return DEG * np.array([8.0, 3.0, -8.0, -3.0]) * np.cos(0.3 * k + i) * (1 + 0.5 * i)


@pytest.mark.parametrize("config", ["ideal", "rig"])
def test_batch_steps_exactly_like_live_rigs(config):
    """Same commands, wind and scales per simulation: the same bits as live rigs stepped one
    physics step at a time on their own MjData (the engine runs the same mj_step calls; the
    servo slew of a whole interval is precomputed, not approximated)."""
    nsim, per = 3, 7
    winds = np.array([[-P.air.speed * s, 0.3 * s, 0.0] for s in (1.0, 0.9, 1.1)])
    scales = np.array([1.0, 0.85, 1.2])
    rb = RigBatch(P, config, nsim=nsim, nthread=2)
    rb.reset(euler=(0.0, 0.05, -0.03))
    rb.set_wind(winds)
    rb.set_scales(fin_lift=scales, body_lift=scales[::-1])
    lives = []
    for i in range(nsim):
        s = RigBatch(P, config, live=True)
        s.reset(euler=(0.0, 0.05, -0.03))
        s.set_wind(winds[i])
        s.set_scales(fin_lift=scales[i], body_lift=scales[::-1][i])
        lives.append(s)
    for k in range(40):
        u = _commands(k, nsim)
        rb.command(u)
        rb.advance(per)
        for i, s in enumerate(lives):
            s.command(u[i])
            for _ in range(per):
                s.advance(1)
    out = rb.outputs()
    for i, s in enumerate(lives):
        lay = s.layout
        np.testing.assert_array_equal(out.euler[i], s.data.qpos[lay.hinge_qpos])
        np.testing.assert_array_equal(out.euler_rates[i], s.data.qvel[lay.hinge_dof])
        np.testing.assert_array_equal(out.fin_angles[i], s.fin_angles()[0])
        np.testing.assert_array_equal(rb.qpos()[i], s.data.qpos)  # the whole state
        np.testing.assert_array_equal(rb.qvel()[i], s.data.qvel)
    assert out.time == pytest.approx(40 * per * P.simulation.timestep, abs=1e-12)
    assert lives[0].data.time == pytest.approx(out.time, abs=1e-12)


def test_thread_count_does_not_change_a_bit():
    runs = []
    for nthread in (1, 2):
        rb = RigBatch(P, "rig", nsim=5, nthread=nthread)
        for k in range(30):
            rb.command(_commands(k, 5))
            rb.advance(10)
        runs.append(rb.outputs())
    for a, b in zip(runs[0].__dict__.values(), runs[1].__dict__.values(), strict=True):
        np.testing.assert_array_equal(a, b)


def test_read_outs_describe_the_instant_they_are_read_at():
    """IMU and body rates equal a live rig's (same seed, same noise draws), and MuJoCo's own
    sensors after mj_forward at that state: sensors are not one physics step late."""
    live = RigBatch(P, "rig", live=True, seeds=[5])
    rb = RigBatch(P, "rig", nsim=2, seeds=[5, 6], nthread=1)
    m, d = live.model, live.data
    gyro = slice(int(m.sensor("imu_gyro").adr[0]), int(m.sensor("imu_gyro").adr[0]) + 3)
    for k in range(25):
        u = _commands(k, 1)[0]
        live.command(u)
        live.advance(10)
        rb.command(u)
        rb.advance(10)
        mujoco.mj_forward(m, d)
        o, ob = live.outputs(), rb.outputs()
        np.testing.assert_array_equal(ob.imu_gyro[0], o.imu_gyro[0])
        np.testing.assert_array_equal(ob.imu_euler[0], o.imu_euler[0])
        np.testing.assert_array_equal(ob.body_rates[0], o.body_rates[0])
        # the body rates: the gyro site is the rocket's frame; rounding of two routes only
        np.testing.assert_allclose(ob.body_rates[0], d.sensordata[gyro], rtol=0, atol=1e-12)
    # another seed draws other noise
    assert np.all(ob.imu_gyro[1] != ob.imu_gyro[0])


def test_slew_sequence_is_the_rate_limit():
    """From 0 towards a command c the reference moves dmax per step, then holds c."""
    dmax, c = 0.01, np.array([[0.035, -0.02, 0.0, 0.005]])
    seq = slew_sequence(np.zeros((1, 4)), c, dmax, 6)[0]
    expect = np.array([np.minimum(dmax * (k + 1), np.abs(c[0])) * np.sign(c[0])
                       for k in range(6)])
    np.testing.assert_allclose(seq, expect, rtol=0, atol=1e-15)


def test_a_diverging_simulation_is_named():
    rb = RigBatch(P, "ideal", nsim=3, nthread=1)
    rb.set_scales(fin_lift=np.array([1.0, 1e12, 1.0]))
    rb.command(DEG * np.array([20.0, 0.0, -20.0, 0.0]))
    with pytest.raises(SimulationDiverged, match=r"simulation\(s\) 1 diverged"):
        for _ in range(100):
            rb.advance(10)
