"""The user's ``MUJOCO_GL`` before anything imports MuJoCo.

``import mujoco`` itself raises for a ``MUJOCO_GL`` it does not know (``bogus``), even in a
command that never draws, so the setting is looked at once, here, at the start of every
command: a command that renders (``--video``) with a value MuJoCo cannot use stops with
exit code 3 and one line; any other command drops the setting for its own process, since
it opens no OpenGL context (the user's environment is not changed).
"""

from __future__ import annotations

import os
import platform

from finrocket_sim.core.errors import NoDisplay

#: what MuJoCo's Python package accepts (mujoco/rendering/classic/gl_context.py, 4.0.1)
_ANY_SYSTEM = ("", "glfw", "enable", "enabled", "on", "true", "1",
               "disable", "disabled", "off", "false", "0")
_PER_SYSTEM = {"Linux": ("glx", "egl", "osmesa"), "Windows": ("wgl",), "Darwin": ("cgl",)}


def accepted_values(system: str | None = None) -> tuple[str, ...]:
    """The ``MUJOCO_GL`` values ``import mujoco`` takes on this system."""
    return _ANY_SYSTEM + _PER_SYSTEM.get(system or platform.system(), ())


def settle_gl_setting(renders: bool) -> None:
    """Stop a rendering command whose ``MUJOCO_GL`` MuJoCo refuses (NoDisplay, exit 3);
    let any other command run by removing that value from its own environment."""
    value = os.environ.get("MUJOCO_GL")
    if value is None or value.strip().lower() in accepted_values():
        return
    if renders:
        usable = ", ".join(v for v in accepted_values() if v in ("egl", "osmesa", "glfw",
                                                                  "glx", "wgl", "cgl"))
        raise NoDisplay(f"MUJOCO_GL={value!r} is not a value MuJoCo accepts; set it to one "
                        f"of {usable} (egl or osmesa without a display), or unset it")
    del os.environ["MUJOCO_GL"]
