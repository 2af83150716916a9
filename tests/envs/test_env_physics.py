"""The environment is the rig: same model, same data path, same numbers.

The reference here is a separately built live rig (`RigBatch(..., live=True)`, one
simulation on an MjData of its own, without the tunnel scene) driven
by hand with the same commands, wind and per-episode model changes: its state must equal
the environment's bit for bit, since both run the same C code on the same numbers in the
same order (the scene adds only static geoms, lights and cameras, and the extra
``mj_step1`` after a control step recomputes derived quantities without touching the
state).
"""

from __future__ import annotations

import numpy as np
import pytest

from finrocket_sim import envs
from finrocket_sim.core.errors import NoDisplay
from finrocket_sim.envs import video
from finrocket_sim.envs.physics import RigPhysics
from finrocket_sim.envs.policies import euler_from_attitude
from finrocket_sim.nonlinear.batch import RigBatch
from finrocket_sim.nonlinear.plugins import aero_state_slice
from finrocket_sim.params import load_preset

PARAMS = load_preset("paper")


def _rot321(phi, theta, psi):
    """R = Rz(psi) Ry(theta) Rx(phi), written out (independent of MuJoCo's quaternions)."""
    c, s = np.cos, np.sin
    rz = np.array([[c(psi), -s(psi), 0], [s(psi), c(psi), 0], [0, 0, 1]])
    ry = np.array([[c(theta), 0, s(theta)], [0, 1, 0], [-s(theta), 0, c(theta)]])
    rx = np.array([[1, 0, 0], [0, c(phi), -s(phi)], [0, s(phi), c(phi)]])
    return rz @ ry @ rx


def _reference_for(env, config):
    """A bare live rig in the environment's episode state, with its variant copied in."""
    ph = env.physics
    sim = RigBatch(PARAMS, config, live=True)
    sim.reset(euler=ph.euler(), euler_rates=ph.euler_rates())
    m_env, m = ph.model.ptr, sim.model
    # the per-episode model fields, copied by name (not through RigPhysics' setters)
    for j in ("roll", "pitch", "yaw"):
        d = m.joint(j).dofadr[0]
        m.dof_frictionloss[d] = m_env.dof_frictionloss[d]
        m.dof_damping[d] = m_env.dof_damping[d]
    m.actuator_gainprm[:] = m_env.actuator_gainprm
    m.actuator_biasprm[:] = m_env.actuator_biasprm
    s = aero_state_slice(m, "aero")
    sim.data.plugin_state[s] = ph.data.ptr.plugin_state[s]
    return sim


@pytest.mark.parametrize("config", ["ideal", "rig"])
@pytest.mark.parametrize("randomise", [False, True])
def test_stepping_equals_the_rig_bit_for_bit(config, randomise):
    env = envs.load("attitude_hold", config, seed=3, randomise=randomise, time_limit=0.5)
    env.reset()
    sim = _reference_for(env, config)
    aero = aero_state_slice(sim.model, "aero")
    n_sub = round(env.control_timestep() / env.physics.timestep())
    rng = np.random.default_rng(0)
    winds = []
    for k in range(50):
        a = rng.uniform(-0.5, 0.5, 4)
        env.step(a)
        # the wind the task held over this step (gusts, turbulence) goes into the reference
        winds.append(env.physics.data.ptr.plugin_state[aero][:3].copy())
        sim.data.plugin_state[aero][:3] = winds[-1]
        sim.command(a)
        sim.advance(n_sub)
        assert np.array_equal(env.physics.data.qpos, sim.data.qpos), k
        assert np.array_equal(env.physics.data.qvel, sim.data.qvel), k
        assert env.physics.data.time == sim.data.time
    # randomised attitude_hold has turbulence: the comparison ran through a changing wind
    assert (np.ptp(np.array(winds), axis=0).max() > 0) == randomise


def test_physics_wraps_the_rigs_own_arrays():
    ph = RigPhysics.build(PARAMS, "rig")
    assert ph.data.ptr is ph.rig.data
    assert ph.model.ptr is ph.rig.model
    ph.named.data.qpos["pitch"] = 0.1  # dm_control's named view writes the rig's data
    assert ph.rig.data.qpos[ph.rig.model.joint("pitch").qposadr[0]] == 0.1
    assert ph.rig.gimbal()[0][0, 1] == 0.1  # and the rig reads it as its own state
    rig = RigBatch(PARAMS, "ideal", live=True)
    assert RigPhysics.from_rig(rig).data.ptr is rig.data  # wrapped, not copied
    with pytest.raises(ValueError, match="live=True"):
        RigPhysics.from_rig(RigBatch(PARAMS, "ideal", nthread=1))  # no MjData to wrap


def test_readouts_against_closed_form_kinematics():
    """Attitude axes = columns of Rz Ry Rx of the gimbal angles; gyro = body rates."""
    env = envs.load("attitude_hold", "ideal", seed=5, randomise=False)  # perfect IMU
    ts = env.reset()
    for _ in range(20):
        ts = env.step(np.array([0.2, -0.1, 0.05, 0.1]))
    ph = env.physics
    phi, theta, psi = ph.euler()
    rot = _rot321(phi, theta, psi)
    # 1e-12: the quaternion route and the matrix product differ by round-off only
    np.testing.assert_allclose(ts.observation["attitude"],
                               np.concatenate([rot[:, 0], rot[:, 2]]), atol=1e-12)
    # body rates from the Euler rates by the 3-2-1 kinematics (p = phidot - psidot s_theta...)
    dphi, dtheta, dpsi = ph.euler_rates()
    pqr = np.array([dphi - dpsi * np.sin(theta),
                    dtheta * np.cos(phi) + dpsi * np.sin(phi) * np.cos(theta),
                    -dtheta * np.sin(phi) + dpsi * np.cos(phi) * np.cos(theta)])
    np.testing.assert_allclose(ts.observation["body_rates"], pqr, atol=1e-12)
    wrapped = (np.array([phi, theta, psi]) + np.pi) % (2 * np.pi) - np.pi
    np.testing.assert_allclose(euler_from_attitude(ts.observation["attitude"]), wrapped,
                               atol=1e-12)


def test_channel_actions_mix_by_the_paper_patterns():
    env = envs.load("pitch_track", "ideal", seed=0, action="channels", randomise=False)
    assert env.action_spec().shape == (3,)
    env.reset()
    u = np.array([0.1, -0.05, 0.02])  # U_theta, U_psi, U_phi
    ts = env.step(u)
    # ideal: the fin angle is the command; fin1 = U_theta + U_phi, fin2 = U_psi + U_phi,
    # fin3 = -U_theta + U_phi, fin4 = -U_psi + U_phi (Eq. 45's patterns); 1e-15: round-off
    np.testing.assert_allclose(ts.observation["fin_angles"], [0.12, -0.03, -0.08, 0.07],
                               atol=1e-15)


def test_render_from_the_scene_cameras():
    env = envs.load("pitch_track", "rig", seed=0)
    env.reset()
    assert set(video.camera_names(env)) == {"side", "front", "oblique"}
    try:
        img = video.render_frame(env, camera="side", width=64, height=48)
    except NoDisplay as exc:  # pragma: no cover - depends on the machine's GL
        pytest.skip(f"no offscreen GL here: {exc}")
    assert img.shape == (48, 64, 3) and img.dtype == np.uint8
    assert img.std() > 0  # not a blank frame


def test_copy_is_refused_with_a_reason():
    ph = RigPhysics.build(PARAMS, "ideal", scene=False)
    with pytest.raises(NotImplementedError, match="get_state"):
        ph.copy()


def test_attitude_hold_target_is_the_3_2_1_rotation(tmp_path):
    """A target of (phi, theta, psi) is observed as the columns of Rz(psi) Ry(theta) Rx(phi)."""
    from finrocket_sim.envs.config import task_file_path

    text = task_file_path("attitude_hold").read_text()
    for key, deg in (("roll", 20.0), ("pitch", -10.0), ("yaw", 5.0)):
        old = f"  {key}: {{value: 0.0, unit: 'deg'"
        assert old in text
        text = text.replace(old, f"  {key}: {{value: {deg}, unit: 'deg'")
    path = tmp_path / "hold.yaml"
    path.write_text(text)
    env = envs.load("attitude_hold", "ideal", seed=0, task_file=path)
    ref = env.reset().observation["reference"]
    rot = _rot321(*np.radians([20.0, -10.0, 5.0]))
    # 1e-12: the quaternion route and the matrix product differ by round-off only
    np.testing.assert_allclose(ref, np.concatenate([rot[:, 0], rot[:, 2]]), atol=1e-12)
