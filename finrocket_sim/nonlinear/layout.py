"""Where the rig's named parts sit in a compiled model's arrays: the one binding.

Every module that reads or writes the rig's state by index (the rig and its batch, the
dm_control physics, the linearizer) takes the indices from `RigLayout.of(model)`, so the
names of the model (`finrocket_sim.nonlinear.model`) are turned into addresses in one
place.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from finrocket_sim.core.names import FIN_NAMES, GIMBAL_JOINTS
from finrocket_sim.nonlinear.model import TRANSLATION_JOINTS
from finrocket_sim.nonlinear.plugins import aero_state_slice

__all__ = ["RigLayout"]


@dataclass(frozen=True)
class RigLayout:
    """Indices of the rig's parts in one compiled model (see the module docstring)."""

    hinge_qpos: np.ndarray  # (3,) roll, pitch, yaw in qpos
    hinge_dof: np.ndarray  # (3,) the same in qvel
    actuators: np.ndarray  # (4,) fin1..fin4 in ctrl
    fin_qpos: np.ndarray | None  # (4,) fin joints in qpos (``rig``); None: ctrl is the angle
    fin_dof: np.ndarray | None  # (4,) the same in qvel
    translation_qpos: np.ndarray  # (3,) or (0,): the centre of mass's slide joints
    translation_dof: np.ndarray
    tunnel_quat: np.ndarray  # (4,) the tunnel body's orientation in the world
    tunnel_inv: np.ndarray  # (4,) its inverse (world to tunnel)
    aero_state: slice | None  # the aerodynamics plugin's part of plugin_state

    @classmethod
    def of(cls, model: mujoco.MjModel) -> RigLayout:
        def joints(names) -> tuple[np.ndarray, np.ndarray]:
            ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in names]
            if any(i < 0 for i in ids):
                return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
            return (np.array([model.jnt_qposadr[i] for i in ids]),
                    np.array([model.jnt_dofadr[i] for i in ids]))

        hq, hv = joints(GIMBAL_JOINTS)
        fq, fv = joints(FIN_NAMES)
        tq, tv = joints(TRANSLATION_JOINTS)
        quat = np.array(model.body("tunnel").quat, dtype=float)
        inv = np.zeros(4)
        mujoco.mju_negQuat(inv, quat)
        has_aero = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_PLUGIN, "aero") >= 0
        return cls(hinge_qpos=hq, hinge_dof=hv,
                   actuators=np.array([model.actuator(n).id for n in FIN_NAMES]),
                   fin_qpos=fq if fq.size else None, fin_dof=fv if fv.size else None,
                   translation_qpos=tq, translation_dof=tv, tunnel_quat=quat, tunnel_inv=inv,
                   aero_state=aero_state_slice(model, "aero") if has_aero else None)

    def tunnel_to_world(self) -> np.ndarray:
        """(3, 3) the rotation taking tunnel axes to world axes."""
        rot = np.zeros(9)
        mujoco.mju_quat2Mat(rot, self.tunnel_quat)
        return rot.reshape(3, 3)
