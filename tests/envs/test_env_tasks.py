"""Tasks: specs on every step, time limits, seeding, randomisation, rewards, bad input."""

from __future__ import annotations

import math

import dm_env
import mujoco
import numpy as np
import pytest
from dm_control.utils import rewards

from finrocket_sim import envs
from finrocket_sim.control import mixing
from finrocket_sim.core.errors import UserError
from finrocket_sim.envs.config import task_file_path
from finrocket_sim.nonlinear.plugins import aero_state_slice
from finrocket_sim.params import load_preset

PARAMS = load_preset("paper")
LIM = PARAMS.servo.deflection_range


def _episode(env, policy):
    ts = env.reset()
    steps = [ts]
    while not ts.last():
        ts = env.step(policy(ts))
        steps.append(ts)
    return steps


@pytest.mark.parametrize("task", list(envs.TASKS))
@pytest.mark.parametrize("config", ["ideal", "rig"])
def test_every_step_matches_the_specs_and_ends_at_the_time_limit(task, config):
    env = envs.load(task, config, seed=1, time_limit=0.3)
    spec = env.observation_spec()
    steps = _episode(env, envs.make_policy("random", env, 2))
    # 0.3 s of 10 ms control steps: exactly 30 steps, the last one LAST with discount 1
    assert len(steps) == 31
    assert [s.step_type for s in steps[1:-1]] == [dm_env.StepType.MID] * 29
    assert steps[-1].step_type == dm_env.StepType.LAST and steps[-1].discount == 1.0
    assert env.physics.time() == pytest.approx(0.3, abs=1e-9)  # 300 steps of 1 ms
    for ts in steps:
        assert set(ts.observation) == set(spec)
        for name, value in ts.observation.items():
            assert value.shape == spec[name].shape and value.dtype == spec[name].dtype, name
            assert np.all(np.isfinite(value)), name
    for ts in steps[1:]:
        assert 0.0 <= ts.reward <= 1.0
    # the attitude observation is two unit vectors at right angles
    att = steps[-1].observation["attitude"]
    # 1e-9: a rotation matrix's columns from float64 quaternions, far inside round-off of
    # 1e-15 per step accumulated over 300 steps of integration
    assert np.linalg.norm(att[:3]) == pytest.approx(1.0, abs=1e-9)
    assert att[:3] @ att[3:] == pytest.approx(0.0, abs=1e-9)


def _observations(seed, *, config="rig", task="attitude_hold"):
    env = envs.load(task, config, seed=seed, time_limit=0.2)
    policy = envs.make_policy("random", env, 7)
    obs, ret = [], 0.0
    for _ in range(2):  # two episodes: the second depends on the state the first left
        for ts in _episode(env, policy):
            obs.append(np.concatenate(list(ts.observation.values())))
            ret += ts.reward or 0.0
    return np.array(obs), ret, env


def test_same_seed_same_episodes():
    a, ra, _ = _observations(11)
    b, rb, _ = _observations(11)
    assert np.array_equal(a, b) and ra == rb


def test_different_seeds_different_rigs():
    a, _, ea = _observations(11)
    b, _, eb = _observations(12)
    assert not np.array_equal(a[0], b[0])
    va, vb = ea.task.variant.as_dict(), eb.task.variant.as_dict()
    for key in ("fin_lift_scale", "body_lift_scale", "friction_scale", "air_speed_m_s",
                "servo_bandwidth_scale", "gyro_noise_rad_s"):
        assert va[key] != vb[key], key


def test_the_variant_lands_in_the_physics():
    env = envs.load("pitch_track", "rig", seed=4)
    env.reset()
    v, m, d = env.task.variant, env.physics.model.ptr, env.physics.data.ptr
    s = aero_state_slice(m, "aero")
    assert list(d.plugin_state[s][3:6]) == [v.fin_lift_scale, v.body_lift_scale, v.drag_scale]
    roll = m.joint("roll").dofadr[0]
    # rel 1e-15: one product, one rounding
    assert m.dof_frictionloss[roll] == pytest.approx(PARAMS.gimbal.roll.static
                                                     * v.friction_scale, rel=1e-15)
    assert m.dof_damping[roll] == pytest.approx(PARAMS.gimbal.roll.damping * v.damping_scale,
                                                rel=1e-15)
    kp = m.actuator_gainprm[m.actuator("fin1").id, 0]
    assert kp == pytest.approx(PARAMS.servo.kp * v.servo_bandwidth_scale**2, rel=1e-15)
    # the air speed: the axial wind at t = 0 is the drawn mean speed plus turbulence of at
    # most 0.2 m/s rms (pitch_track.yaml); 1 m/s is 5 sigma. A 1-cosine gust is 0 at its start.
    assert -env.physics.air_velocity()[0] == pytest.approx(v.wind.speed, abs=1.0)
    assert v.wind.speed != PARAMS.air.speed
    # the model fields go back to the preset's when randomisation is off
    env2 = envs.load("pitch_track", "rig", seed=4, randomise=False)
    env2.reset()
    m2 = env2.physics.model.ptr
    assert m2.dof_frictionloss[roll] == PARAMS.gimbal.roll.static
    np.testing.assert_array_equal(env2.physics.air_velocity(), [PARAMS.air.speed * -1, 0, 0])


def test_pitch_reward_is_the_plain_tolerance_formula():
    """The one-call reward equals tolerance() with the task file's own bounds and margins."""
    env = envs.load("pitch_track", "rig", seed=2)
    env.reset()
    rw = {k: r.low for k, r in env.task.spec.reward.items()}
    rng = np.random.default_rng(3)
    for _ in range(40):
        a = rng.uniform(-LIM, LIM, 4)
        target = float(env.task._refs[env.task._k])  # the reference shown before the step
        ts = env.step(a)
        err = env.physics.euler()[1] - target
        track = rewards.tolerance(err, bounds=(-rw["tolerance"], rw["tolerance"]),
                                  margin=rw["margin"], value_at_margin=0.1)
        small = np.mean([rewards.tolerance(x / LIM, margin=1.0, value_at_margin=0.1)
                         for x in a])
        w = rw["control_weight"]
        # 1e-12: the same Gaussian, reached through a rescaled argument
        assert ts.reward == pytest.approx(track * ((1 - w) + w * small), abs=1e-12)


def _tol(x, bound, margin):
    return rewards.tolerance(x, bounds=(-bound, bound), margin=margin, value_at_margin=0.1)


def test_roll_rate_and_attitude_rewards_are_the_plain_tolerance_formula():
    """The closed-form Gaussian of the other two tasks equals tolerance() with the file's
    numbers; attitude_hold's angle from the rotation matrices (trace formula), not quaternions."""
    rng = np.random.default_rng(5)
    for task in ("roll_rate_track", "attitude_hold"):
        env = envs.load(task, "rig", seed=1)
        env.reset()
        rw = {k: r.low for k, r in env.task.spec.reward.items()}
        w = rw["control_weight"]
        for _ in range(30):
            a = rng.uniform(-LIM, LIM, 4)
            target = np.array(env.task._refs[env.task._k])
            ts = env.step(a)
            small = np.mean([rewards.tolerance(x / LIM, margin=1.0, value_at_margin=0.1)
                             for x in a])
            rates = env.physics.body_rates()
            if task == "roll_rate_track":
                track = _tol(rates[0] - target, rw["tolerance"], rw["margin"])
            else:
                rot_t = np.zeros(9)
                mujoco.mju_quat2Mat(rot_t, target)
                cos = (np.trace(rot_t.reshape(3, 3).T @ env.physics.body_axes()) - 1) / 2
                angle = math.acos(min(1.0, cos))
                track = (_tol(angle, rw["angle_tolerance"], rw["angle_margin"])
                         * (1 + _tol(np.linalg.norm(rates), rw["rate_tolerance"],
                                     rw["rate_margin"])) / 2)
            # 1e-9: the trace formula's acos loses half the digits near a zero angle (the
            # reward's Gaussian is flat there); elsewhere the two agree to rounding
            assert ts.reward == pytest.approx(float(track) * ((1 - w) + w * small), abs=1e-9)


def test_reward_is_one_on_target_with_fins_neutral():
    env = envs.load("roll_rate_track", "ideal", seed=0, randomise=False)
    env.reset()
    env.task._refs[:] = 0.0  # a zero roll-rate reference from a rig at rest
    env.physics.set_initial_state()  # at rest (the drawn pitch and yaw rates undone)
    ts = env.step(np.zeros(4))
    # exactly on target the Gaussian is 1 to the last bit; 1e-9: the rest step's
    # round-off-sized drift of the rates, on a curve flat at its top
    assert ts.reward == pytest.approx(1.0, abs=1e-9)


def test_out_of_bounds_actions_are_clipped_and_counted():
    env = envs.load("pitch_track", "ideal", seed=0, randomise=False)
    env.reset()
    ts = env.step(np.array([2 * LIM, -3 * LIM, 0.1, 0.0]))
    assert ts.observation["action_clipped"][0] == 2
    np.testing.assert_array_equal(ts.observation["previous_action"], [LIM, -LIM, 0.1, 0.0])
    np.testing.assert_array_equal(ts.observation["fin_angles"], [LIM, -LIM, 0.1, 0.0])
    ts = env.step(np.zeros(4))
    assert ts.observation["action_clipped"][0] == 0 and env.task.episode_clips == 2


def test_channel_mixing_past_the_range_is_clipped_and_counted():
    env = envs.load("pitch_track", "ideal", seed=0, action="channels", randomise=False)
    env.reset()
    ts = env.step(np.array([LIM, 0.0, LIM]))  # fin1 = U_theta + U_phi = 2 LIM
    assert ts.observation["action_clipped"][0] == 1
    np.testing.assert_allclose(ts.observation["fin_angles"], [LIM, LIM, 0.0, LIM], atol=1e-15)


def test_channel_actions_are_mixed_by_the_control_layer(monkeypatch):
    env = envs.load("pitch_track", "ideal", seed=0, action="channels", randomise=False)
    env.reset()
    sent = []
    command = env.physics.command
    monkeypatch.setattr(env.physics, "command",
                        lambda fins: (sent.append(np.array(fins)), command(fins)))
    actions = np.random.default_rng(2).uniform(-LIM / 2, LIM / 2, (20, 3))
    actions[1::3] = [0.0, -0.0, -0.0]  # zeros of either sign: a zero fin command is +0
    for a in actions:
        env.step(a)
    sent = np.array(sent)
    np.testing.assert_array_equal(sent, mixing.mix(actions))  # exact: the patterns are 0, +-1
    assert np.count_nonzero(sent == 0) >= 4 * 7 and not np.any(np.signbit(sent[sent == 0]))


@pytest.mark.parametrize("bad, match", [
    (np.array([np.nan, 0, 0, 0]), "not finite"),
    (np.array([0.0, np.inf, 0, 0]), "not finite"),
    (np.zeros(3), "shape"),
])
def test_bad_actions_raise_a_clear_error(bad, match):
    env = envs.load("pitch_track", "rig", seed=0)
    env.reset()
    with pytest.raises(envs.ActionError, match=match):
        env.step(bad)


def test_out_of_bounds_can_be_refused():
    env = envs.load("pitch_track", "rig", seed=0, out_of_bounds="raise")
    env.reset()
    with pytest.raises(envs.ActionError, match="bounds"):
        env.step(np.array([1.0, 0, 0, 0]))


@pytest.mark.parametrize("options, match", [
    ({"control_timestep": 0.0025}, "control_timestep 0.0025 s is not a whole multiple"),
    ({"time_limit": 0.105}, "time_limit 0.105 s is not a whole multiple"),
    ({"action": "torques"}, "unknown action"),
    ({"out_of_bounds": "wrap"}, "out_of_bounds"),
])
def test_bad_options_are_user_errors(options, match):
    with pytest.raises(UserError, match=match):
        envs.load("pitch_track", "rig", **options)


def test_unknown_task_and_config():
    with pytest.raises(UserError, match="pitch_track"):
        envs.load("pitch_hold")
    with pytest.raises(UserError, match="ideal, rig"):
        envs.load("pitch_track", "real")


def _task_file(tmp_path, edit):
    text = task_file_path("pitch_track").read_text()
    path = tmp_path / "task.yaml"
    path.write_text(edit(text))
    return path


@pytest.mark.parametrize("edit, match", [
    (lambda t: t.replace("fin_lift_scale:", "fin_lift_scal:"),
     "unknown key 'randomise.fin_lift_scal'"),
    (lambda t: t.replace("pitch: {value: [-15, 15], unit: 'deg'",
                         "pitch: {value: [-15, 15], unit: 'm'"), "reference.pitch.unit"),
    (lambda t: t.replace("[0.8, 1.2], unit: '-', note: \"bearings' static",
                         "[0.3, 1.2], unit: '-', note: \"bearings' static"),
     "randomise.friction_scale"),
    (lambda t: t.replace("[1.5, 3.0]", "[3.0, 1.5]"), "low must not exceed high"),
    (lambda t: t.replace("control_weight: {value: 0.2", "control_weight: {value: [0.1, 0.2]"),
     "reward.control_weight"),
])
def test_bad_task_files_name_the_key(tmp_path, edit, match):
    path = _task_file(tmp_path, edit)
    with pytest.raises(envs.TaskFileError, match=match) as err:
        envs.load("pitch_track", "rig", task_file=path)
    assert str(path) in str(err.value)


def test_policies():
    env = envs.load("roll_rate_track", "rig", seed=0, action="channels")
    assert np.array_equal(envs.make_policy("zero", env)(None), np.zeros(3))
    a = np.array([envs.make_policy("random", env, 5)(None) for _ in range(200)])
    assert a.shape == (200, 3) and np.all(np.abs(a) <= LIM)
    assert a.std() > LIM / 4  # uniform on [-LIM, LIM]: std LIM / sqrt(3)
    with pytest.raises(UserError, match="zero, random, lqr, pid"):
        envs.make_policy("no_such_policy", env)


def test_episode_return_sums_the_rewards():
    env = envs.load("attitude_hold", "ideal", seed=0, time_limit=0.2)
    policy = envs.make_policy("zero", env)
    steps = _episode(env, policy)
    env2 = envs.load("attitude_hold", "ideal", seed=0, time_limit=0.2)
    res = envs.run_episode(env2, envs.make_policy("zero", env2))
    assert res.length == 20
    # rel 1e-12: a running sum of 20 terms against fsum
    assert res.total_reward == pytest.approx(math.fsum(s.reward for s in steps[1:]), rel=1e-12)
