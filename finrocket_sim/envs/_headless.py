"""Choose MuJoCo's OpenGL platform before dm_control is imported (imported for its effect).

dm_control reads ``MUJOCO_GL`` once, when its rendering module loads; without a display it
would otherwise try GLFW and warn. With no ``MUJOCO_GL`` set and no X or Wayland display,
this selects ``egl`` (a GPU's EGL, or Mesa's software EGL). A user's own ``MUJOCO_GL``
always wins.
"""

from __future__ import annotations

import os


def _headless() -> bool:
    return not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


if "MUJOCO_GL" not in os.environ and _headless():
    os.environ["MUJOCO_GL"] = "egl"
