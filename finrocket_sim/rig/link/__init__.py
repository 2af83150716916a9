"""The link to the rig below the protocol's meaning: bytes over a wire, frames in the bytes.

Only the standard library and pyserial are used; nothing here imports the simulator.

=============  ===========================================================================
``transport``  byte transports: serial port (pyserial), raw fd, UDP, pty pair
``codec``      messages to bytes and a byte stream back to frames: the :class:`Codec`
               interface, the finrocket protocol v1, :func:`load_codec`
=============  ===========================================================================

The names below are imported on first use.
"""

from importlib import import_module

_EXPORTS = {
    "LinkDown": "finrocket_sim.rig.link.transport",
    "Transport": "finrocket_sim.rig.link.transport",
    "SerialTransport": "finrocket_sim.rig.link.transport",
    "FdTransport": "finrocket_sim.rig.link.transport",
    "UdpTransport": "finrocket_sim.rig.link.transport",
    "open_pty_pair": "finrocket_sim.rig.link.transport",
    "close_pty_pair": "finrocket_sim.rig.link.transport",
    "check_device": "finrocket_sim.rig.link.transport",
    "Codec": "finrocket_sim.rig.link.codec",
    "FinrocketCodecV1": "finrocket_sim.rig.link.codec",
    "load_codec": "finrocket_sim.rig.link.codec",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    if name in _EXPORTS:
        obj = getattr(import_module(_EXPORTS[name]), name)
        globals()[name] = obj
        return obj
    raise AttributeError(f"module 'finrocket_sim.rig.link' has no attribute {name!r}")
