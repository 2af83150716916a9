"""The project's controllers as policies: ``lqr`` and ``pid`` (controllers/lqr.yaml, pid.yaml).

The policy is the very `finrocket_sim.control.interface.Controller` that the closed-loop
runs and the rig drive step, built by `finrocket_sim.control.files.load_controller` for the
environment's preset; this module only translates between the environment and it:

- observation -> measurement: the IMU's 3-2-1 angles (`euler_from_attitude` of the
  ``attitude`` observation) and its body rates (``body_rates``), the columns of
  ``MEASUREMENT_NAMES``;
- task reference -> controller references: ``pitch_track`` gives theta; ``roll_rate_track``
  gives the body roll rate p_ref as the roll-rate reference phidot (phidot = p at zero pitch
  and yaw, and the task keeps them small); ``attitude_hold`` gives the target's theta and
  psi, and its roll angle to a controller that tracks phi; one that tracks the roll rate
  (both shipped files) holds phidot = 0. (A roll-angle loop around the rate loop,
  phidot_ref = -k (phi - phi_ref), gained nothing at k = 1..4 /s: the roll bearing's static
  friction holds the rocket against the small roll commands a 10 deg error asks for);
- fin commands -> action: the fins (``action="fins"``) or, for ``action="channels"``, their
  channel commands (`finrocket_sim.control.mixing.unmix`, exact for fins the three
  channels make).

The controller samples once per control step, so its period must be the environment's
control step; `controller_policy` refuses any other with a `ControllerError` naming both.
"""

from __future__ import annotations

from pathlib import Path

import dm_env
import numpy as np

from finrocket_sim.control import mixing
from finrocket_sim.control.files import load_controller
from finrocket_sim.control.interface import Controller, ControllerError
from finrocket_sim.core.shipped import shipped
from finrocket_sim.envs.loader import TASKS
from finrocket_sim.envs.policies import Policy, euler_from_attitude, register_policy

__all__ = ["CONTROLLER_FILES", "controller_policy", "controller_factory"]

#: the shipped controller files (the checkout's controllers/, or their copy in the package)
CONTROLLERS_DIR = shipped("controllers")
#: policy name -> controller file
CONTROLLER_FILES = {"lqr": CONTROLLERS_DIR / "lqr.yaml", "pid": CONTROLLERS_DIR / "pid.yaml"}
_REL = 1e-9  # relative tolerance of the period check (decimal periods in binary)


def _references_of(task_name: str, controller: Controller):
    """A function: observed reference -> the controller's references."""
    tracks = controller.law.reference_names  # ("theta", "psi", "phi" or "phidot")
    if task_name == "pitch_track":
        return lambda ref: {"theta": float(ref[0])}
    if task_name == "roll_rate_track":
        if "phidot" not in tracks:
            raise ControllerError(f"controller '{controller.name}' tracks the roll angle; "
                                  "roll_rate_track needs one with 'roll: rate'")
        return lambda ref: {"phidot": float(ref[0])}
    if task_name == "attitude_hold":
        def attitude(ref):
            target = euler_from_attitude(ref)
            refs = {"theta": float(target[1]), "psi": float(target[2])}
            if "phi" in tracks:
                refs["phi"] = float(target[0])  # a roll-rate controller holds phidot = 0
            return refs
        return attitude
    raise ControllerError(f"no reference translation for task {task_name!r}; the controller "
                          "policies know pitch_track, attitude_hold and roll_rate_track")


def controller_policy(env: dm_env.Environment, controller: Controller) -> Policy:
    """A policy stepping `controller` once per control step of `env` (reset at FIRST)."""
    task = env.task
    step = env.control_timestep()
    if abs(controller.dt - step) > _REL * step:
        raise ControllerError(
            f"controller '{controller.name}' runs at {controller.rate_hz:g} Hz "
            f"({controller.dt * 1e3:g} ms) but the environment's control step is "
            f"{step * 1e3:g} ms ({1 / step:g} Hz); load the environment with "
            f"control_timestep={controller.dt:g} or use a controller file at {1 / step:g} Hz")
    task_name = next((n for n, c in TASKS.items() if isinstance(task, c)), None)
    references = _references_of(task_name, controller)
    channels = task.action == "channels"
    meas = np.empty(6)

    def policy(time_step: dm_env.TimeStep) -> np.ndarray:
        if time_step.first():
            controller.reset()
        obs = time_step.observation
        meas[:3] = euler_from_attitude(obs["attitude"])
        meas[3:] = obs["body_rates"]
        fins = controller.update(meas, references(obs["reference"]))
        return mixing.unmix(fins) if channels else fins

    return policy


def controller_factory(path: str | Path):
    """A policy factory ``factory(env, seed)`` for a controller file, designed for the
    environment's preset (an LQR file is designed at the call)."""
    def factory(env: dm_env.Environment, seed: int = 0) -> Policy:
        del seed  # the controllers are deterministic
        return controller_policy(env, load_controller(path, env.physics.params))
    return factory


for _name, _path in CONTROLLER_FILES.items():
    register_policy(_name, controller_factory(_path))
