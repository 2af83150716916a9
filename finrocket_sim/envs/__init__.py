"""The rig as dm_control environments (layer above runs, below report).

    from finrocket_sim import envs
    env = envs.load("pitch_track", config="rig", seed=0)

`TASKS` names the tasks (pitch_track, attitude_hold, roll_rate_track), `load` builds one
on a `RigPhysics` (the live rig's own model and data), `POLICIES` holds the policies
(zero, random, and the project's controllers lqr and pid).
Importing this package selects ``MUJOCO_GL=egl`` when there is no display and the user
set none (before dm_control loads). docs/env.md describes observations, actions, rewards
and the randomisation.
"""

from finrocket_sim.envs import _headless  # noqa: F401  (first: MUJOCO_GL before dm_control)
from finrocket_sim.envs.config import TaskFileError
from finrocket_sim.envs.controllers import CONTROLLER_FILES  # importing registers lqr, pid
from finrocket_sim.envs.loader import TASKS, load
from finrocket_sim.envs.physics import RigPhysics
from finrocket_sim.envs.policies import POLICIES, make_policy, register_policy, run_episode
from finrocket_sim.envs.tasks import ActionError

__all__ = ["CONTROLLER_FILES", "POLICIES", "TASKS", "ActionError", "RigPhysics",
           "TaskFileError", "load", "make_policy", "register_policy", "run_episode"]
