"""The project's controllers as policies (lqr, pid): the translation and what they earn.

The translation is checked against the rig's true state (``ideal``: a perfect IMU, so the
measurement must be the true 3-2-1 angles and body rates) fed to a second controller built
from the same file; the returns against doing nothing and against random fins, on the
randomised rig, episode for episode (the same seed gives every policy the same episodes:
initial states, references, rig variants, wind and IMU noise).
"""

from __future__ import annotations

import numpy as np
import pytest

from finrocket_sim import envs
from finrocket_sim.control.files import load_controller
from finrocket_sim.control.interface import ControllerError
from finrocket_sim.control.mixing import unmix

TASKS = list(envs.TASKS)


@pytest.mark.parametrize("name", ["lqr", "pid"])
@pytest.mark.parametrize("task, action", [("pitch_track", "fins"),
                                          ("attitude_hold", "channels"),
                                          ("roll_rate_track", "fins")])
def test_policy_is_the_controller_fed_the_true_state(name, task, action):
    env = envs.load(task, "ideal", seed=2, time_limit=0.3, action=action, scene=False)
    policy = envs.make_policy(name, env)
    twin = load_controller(envs.CONTROLLER_FILES[name], env.physics.params)
    ph = env.physics
    for _ in range(2):  # two episodes: the policy must reset its controller at FIRST
        ts = env.reset()
        twin.reset()
        while not ts.last():
            meas = np.r_[ph.euler(), ph.body_rates()]  # the gimbal angles are 3-2-1 angles
            meas[0] = (meas[0] + np.pi) % (2 * np.pi) - np.pi  # the IMU wraps roll
            ref = ts.observation["reference"]
            refs = {"pitch_track": {"theta": ref[0]}, "roll_rate_track": {"phidot": ref[0]},
                    "attitude_hold": {"theta": 0.0, "psi": 0.0}}[task]  # the target: trim
            want = twin.update(meas, refs)
            got = policy(ts)
            # the observed attitude goes through a rotation matrix and back: the angles
            # agree to rounding (1e-15 rad), times gains of order 1 to 10
            if action == "channels":  # the channels whose mix is nearest the fins
                want = unmix(want)
            np.testing.assert_allclose(got, want, rtol=0, atol=1e-9)
            ts = env.step(got)


def test_a_controller_at_another_rate_is_refused():
    env = envs.load("pitch_track", "rig", seed=0, control_timestep=0.02, scene=False)
    with pytest.raises(ControllerError, match="100 Hz .*control step is 20 ms"):
        envs.make_policy("lqr", env)


#: episodes per task and policy: 2 keep the three cases near 12 s on the development
#: machine (each policy's episodes are the same ones, so the comparison is paired)
EPISODES = 2
#: the least gain of return, as a share of the most an episode can earn (one per step):
#: a controller that tracks must earn 5 % more than leaving the fins alone or moving them
#: at random. Measured over 20 episodes (docs/env.md) the lqr's gain over zero is 12 %
#: (attitude_hold: the roll angle stays where the bearing's friction holds it) to 39 %
#: (pitch_track), and every single episode gains; a wrong sign, reference or unit loses.
MARGIN = 0.05


@pytest.mark.parametrize("task", TASKS)
def test_lqr_beats_zero_and_random_on_the_randomised_rig(task):
    returns = {}
    for name in ("lqr", "zero", "random"):
        env = envs.load(task, "rig", seed=0, scene=False)
        policy = envs.make_policy(name, env, 0)
        returns[name] = np.array([envs.run_episode(env, policy).total_reward
                                  for _ in range(EPISODES)])
    margin = MARGIN * env.task.episode_steps
    for other in ("zero", "random"):
        assert returns["lqr"].mean() > returns[other].mean() + margin, returns
