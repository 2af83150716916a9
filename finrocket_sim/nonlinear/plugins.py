"""Loading of the finrocket MuJoCo engine plugins and their interface constants.

The plugins are implemented in C (``src/plugins/``: one file per plugin, their shared config
code, the registration) and built by ``pip install`` into ``finrocket_sim/_plugins*.so``. Two
passive-force plugins are registered, and the engine-side controller (``finrocket.controller``,
`finrocket_sim.runs.engine_loop`):

``finrocket.aero`` (:data:`AERO_PLUGIN`)
    Aerodynamics of the four-fin rocket. The instance is attached to the rocket body
    (``<body name="rocket"><plugin instance="aero"/>``); its config attributes are listed by
    :func:`aero_config_attributes`. Per-simulation values live in ``plugin_state`` with the
    layout :data:`AERO_STATE` (written by reset as ``(-wind_speed, 0, 0, 1, 1, 1)``).

``finrocket.stribeck`` (:data:`STRIBECK_PLUGIN`)
    Stribeck drop of the bearing friction of listed joints, on top of their ``frictionloss``
    (the drop starts from the ``frictionloss`` itself; ``static`` must repeat it, to the 6
    digits MuJoCo's XML writer keeps); attributes :func:`stribeck_config_attributes`, no state.
    The instance needs no body: declare it under ``<extension>`` only (a body can hold a single
    plugin instance, and the rocket body holds the aero one).

A bad config attribute (missing, unparsable, out of range) fails the compile with a message
naming the plugin, the attribute and the instance (a ``ValueError`` from ``mujoco``).

Call :func:`load_plugins` before compiling a model that uses them.
"""

from __future__ import annotations

import glob
import os
import threading

import mujoco

__all__ = [
    "AERO_PLUGIN",
    "STRIBECK_PLUGIN",
    "CONTROLLER_PLUGIN",
    "CONTROLLER_IO",
    "AERO_STATE",
    "AERO_NSTATE",
    "AERO_WIND",
    "AERO_WIND_X",
    "AERO_WIND_Y",
    "AERO_WIND_Z",
    "AERO_FIN_LIFT_SCALE",
    "AERO_BODY_LIFT_SCALE",
    "AERO_DRAG_SCALE",
    "aero_state_index",
    "aero_state_slice",
    "aero_config_attributes",
    "stribeck_config_attributes",
    "plugin_library_path",
    "load_plugins",
]

AERO_PLUGIN = "finrocket.aero"
STRIBECK_PLUGIN = "finrocket.stribeck"
#: the engine-side sampled-data loop (src/plugins/controller.c; its layouts in controller.h,
#: mirrored by finrocket_sim.runs.engine_loop); needs CONTROLLER_IO user data entries
CONTROLLER_PLUGIN = "finrocket.controller"
CONTROLLER_IO = 35

#: plugin_state layout of one ``finrocket.aero`` instance (world-frame wind [m/s], then scales)
AERO_STATE: tuple[str, ...] = (
    "wind_x",
    "wind_y",
    "wind_z",
    "fin_lift_scale",
    "body_lift_scale",
    "drag_scale",
)
AERO_NSTATE = len(AERO_STATE)
AERO_WIND_X = 0
AERO_WIND_Y = 1
AERO_WIND_Z = 2
AERO_FIN_LIFT_SCALE = 3
AERO_BODY_LIFT_SCALE = 4
AERO_DRAG_SCALE = 5
#: slice of the wind vector within an instance's state
AERO_WIND = slice(AERO_WIND_X, AERO_WIND_Z + 1)

_AERO_CONFIG = (
    "rho",
    "wind_speed",
    "fin_area",
    "fin_cla",
    "fin_cd0",
    "fin_k",
    "fin_x",
    "fin_r",
    "fin_alpha",
    "fin_cl",
    "deflection",
    "body_x_nose",
    "body_length",
    "body_width",
    "body_nstrips",
    "body_cla",
    "body_cdc",
    "body_cd0",
    "body_axial_area",
    "drag_mode",
)
_AERO_OPTIONAL = frozenset({"fin_alpha", "fin_cl"})

_STRIBECK_CONFIG = ("joints", "static", "coulomb", "stribeck_velocity")


def aero_config_attributes(required_only: bool = False) -> tuple[str, ...]:
    """Config keys of ``finrocket.aero``, in the plugin's order.

    All are required except the optional lift table ``fin_alpha``/``fin_cl`` (omit both, or leave
    them empty, for the linear curve ``C_L = fin_cla * alpha``). With ``required_only`` the
    optional ones are left out. ``deflection`` is ``ctrl`` or ``joint``, ``drag_mode`` is
    ``axial`` or ``flow``; every other value is decimal text.
    """
    if required_only:
        return tuple(k for k in _AERO_CONFIG if k not in _AERO_OPTIONAL)
    return _AERO_CONFIG


def stribeck_config_attributes() -> tuple[str, ...]:
    """Config keys of ``finrocket.stribeck`` (all required; space-separated lists)."""
    return _STRIBECK_CONFIG


def aero_state_index(name: str) -> int:
    """Index of a named entry (one of :data:`AERO_STATE`) within an aero instance's state."""
    try:
        return AERO_STATE.index(name)
    except ValueError:
        raise KeyError(f"unknown aero state entry {name!r}; expected one of {AERO_STATE}") from None


def aero_state_slice(model: mujoco.MjModel, instance: int | str = 0) -> slice:
    """Slice of ``data.plugin_state`` holding the state of an aero plugin instance.

    ``instance`` is the plugin instance id or name (e.g. ``"aero"``).
    """
    if isinstance(instance, str):
        iid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_PLUGIN, instance)
        if iid < 0:
            raise KeyError(f"no plugin instance named {instance!r}")
    else:
        iid = int(instance)
        if not 0 <= iid < model.nplugin:
            raise IndexError(f"plugin instance id {iid} out of range (nplugin={model.nplugin})")
    adr = int(model.plugin_stateadr[iid])
    num = int(model.plugin_statenum[iid])
    if num != AERO_NSTATE:
        raise ValueError(
            f"plugin instance {instance!r} has {num} state entries, not {AERO_NSTATE}: "
            f"is it a {AERO_PLUGIN} instance?"
        )
    return slice(adr, adr + num)


_lock = threading.Lock()
_loaded_path: str | None = None


def plugin_library_path() -> str:
    """Path of the built plugin library; RuntimeError if it has not been built."""
    # the library is built into the package root (setup.py: finrocket_sim._plugins)
    here = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    found = sorted(glob.glob(os.path.join(here, "_plugins*.so")))
    if not found:
        raise RuntimeError(
            "The finrocket MuJoCo plugin library (finrocket_sim/_plugins*.so) was not found in "
            f"{here}. It is compiled from src/plugins/ at install time: run "
            "`pip install -e .` (or `pip install .`) in the finrocket-sim source tree."
        )
    return found[0]


def load_plugins() -> str:
    """Register the finrocket plugins with MuJoCo (idempotent).

    Returns the path of the loaded library. Raises RuntimeError if it is missing.
    """
    global _loaded_path
    with _lock:
        if _loaded_path is None:
            path = plugin_library_path()
            try:
                mujoco.mj_loadPluginLibrary(path)
                # a model that declares both plugins (no instances) compiles only if registered
                mujoco.MjModel.from_xml_string(
                    f'<mujoco><extension><plugin plugin="{AERO_PLUGIN}"/>'
                    f'<plugin plugin="{STRIBECK_PLUGIN}"/><plugin plugin="{CONTROLLER_PLUGIN}"/>'
                    '</extension></mujoco>'
                )
            except Exception as exc:
                raise RuntimeError(
                    f"Could not load the finrocket MuJoCo plugins from {path}: {exc}\n"
                    f"The library must be built against this mujoco ({mujoco.__version__}); "
                    "rebuild it with `pip install -e .` in the finrocket-sim source tree."
                ) from exc
            _loaded_path = path
        return _loaded_path
