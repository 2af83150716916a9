"""``rig emulate``: a software rig, the nonlinear simulator behind the rig protocol.

``run`` holds the emulator (:class:`RigEmulator`, :class:`EmulatorOptions`,
:func:`open_emulator_link`); the names below are imported on first use.
"""

from importlib import import_module

_EXPORTS = {
    "EMULATOR_IDENT": "finrocket_sim.rig.emulator.run",
    "EmulatorOptions": "finrocket_sim.rig.emulator.run",
    "RigEmulator": "finrocket_sim.rig.emulator.run",
    "open_emulator_link": "finrocket_sim.rig.emulator.run",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    if name in _EXPORTS:
        obj = getattr(import_module(_EXPORTS[name]), name)
        globals()[name] = obj
        return obj
    raise AttributeError(f"module 'finrocket_sim.rig.emulator' has no attribute {name!r}")
