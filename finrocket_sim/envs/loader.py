"""`load(task, config, seed, **options)`: the rig's environments, as ``suite.load`` gives
dm_control's.

    env = load("pitch_track", config="rig", seed=0)
    ts = env.reset()
    while not ts.last():
        ts = env.step(np.zeros(env.action_spec().shape))
"""

from __future__ import annotations

import math
from pathlib import Path

from dm_control.rl import control

from finrocket_sim.core.key_reader import KeyReader
from finrocket_sim.core.names import CONFIGS
from finrocket_sim.envs.config import TaskFileError, load_task_file, task_file_path
from finrocket_sim.envs.physics import RigPhysics
from finrocket_sim.envs.randomise import check_ranges
from finrocket_sim.envs.tasks import (
    ACTIONS,
    OUT_OF_BOUNDS,
    AttitudeHold,
    PitchTrack,
    RigTask,
    RollRateTrack,
)
from finrocket_sim.params import Params, load_preset

__all__ = ["TASKS", "load"]

#: task name -> task class; each reads finrocket_sim/envs/<name>.yaml
TASKS: dict[str, type[RigTask]] = {
    "pitch_track": PitchTrack,
    "attitude_hold": AttitudeHold,
    "roll_rate_track": RollRateTrack,
}

def load(task: str, config: str = "rig", seed: int | None = 0, *, preset: str | Params = "paper",
         time_limit: float | None = None, control_timestep: float | None = None,
         action: str = "fins", out_of_bounds: str = "clip", randomise: bool = True,
         task_file: str | Path | None = None, scene: bool = True,
         legacy_step: bool = True) -> control.Environment:
    """A dm_control environment of the rig.

    task: one of `TASKS`; config: ``ideal`` or ``rig``; seed: of the task's random state
    (None: a random seed). Options: preset (name, path or `Params`); time_limit and
    control_timestep [s] replace the task file's (the control step must be a whole number
    of physics steps, the time limit a whole number of control steps); action ``fins`` or
    ``channels``; out_of_bounds ``clip`` (counted in the ``action_clipped`` observation)
    or ``raise``; randomise: False runs the preset's rig in still air every episode;
    task_file: a YAML file of the same form as the shipped ones; scene: with the tunnel's
    lights and cameras (for ``physics.render``; no effect on the physics).
    """
    if task not in TASKS:
        raise TaskFileError(f"unknown task {task!r}; choose one of {', '.join(TASKS)}")
    if config not in CONFIGS:
        raise TaskFileError(f"unknown config {config!r}; choose one of {', '.join(CONFIGS)}")
    if action not in ACTIONS:
        raise TaskFileError(f"unknown action {action!r}; choose one of {', '.join(ACTIONS)}")
    if out_of_bounds not in OUT_OF_BOUNDS:
        raise TaskFileError(f"out_of_bounds {out_of_bounds!r}; choose one of "
                            f"{', '.join(OUT_OF_BOUNDS)}")
    cls = TASKS[task]
    spec = load_task_file(task_file or task_file_path(task), reference_keys=cls.REFERENCE_KEYS,
                          reward_keys=cls.REWARD_KEYS)
    for key, r in spec.reward.items():
        if r.low != r.high:
            raise TaskFileError(f"{spec.source}: 'reward.{key}' is a fixed number, not a "
                                "range; give one value")
    params = preset if isinstance(preset, Params) else load_preset(preset)
    check_ranges(spec.randomise, params, config, spec.source)
    physics = RigPhysics.build(params, config, scene=scene)
    dt = physics.timestep()
    ctrl = spec.control_timestep if control_timestep is None else float(control_timestep)
    limit = spec.time_limit if time_limit is None else float(time_limit)
    for name, v in (("control_timestep", ctrl), ("time_limit", limit)):
        if not (math.isfinite(v) and v > 0):
            raise TaskFileError(f"{name} must be a positive number of seconds, got {v!r}")
    # a value passed to load() is an option; one from the task file is a key of that file
    file_keys, options = KeyReader(spec.source, TaskFileError), KeyReader(None, TaskFileError)
    n_sub = (file_keys if control_timestep is None else options).whole_steps(
        ctrl, dt, key="control_timestep")
    n_steps = (file_keys if time_limit is None else options).whole_steps(
        limit, n_sub * dt, key="time_limit", step_name="control step")
    task_ = cls(spec, episode_steps=n_steps, control_timestep=n_sub * dt, action=action,
                out_of_bounds=out_of_bounds, randomise=randomise, random=seed)
    # the Environment ends an episode at step_count >= time_limit / control step; half a
    # step short of n_steps makes that exactly n_steps, whatever the rounding of the ratio
    return control.Environment(physics, task_, time_limit=(n_steps - 0.5) * n_sub * dt,
                               n_sub_steps=n_sub, legacy_step=legacy_step)
