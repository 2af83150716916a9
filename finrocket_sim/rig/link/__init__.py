"""The link to the rig below the protocol's meaning: bytes over a wire, frames in the bytes.

Only the standard library and pyserial are used; nothing here imports the simulator.

================  ========================================================================
``transport``     the interface every byte transport keeps (:class:`Transport`) and the
                  error of a dead link (:class:`LinkDown`)
``serial_port``   a serial port through pyserial (:class:`SerialTransport`)
``pty_pair``      a pseudo-terminal pair for the emulator and the transport over its
                  master fd (:func:`open_pty_pair`, :class:`FdTransport`; POSIX only)
``udp``           UDP datagrams (:class:`UdpTransport`)
``device``        what a ``--device`` string may name (:func:`check_device`)
``codec``         the replaceable codec: the :class:`Codec` interface, :func:`load_codec`
``finrocket_v1``  the reference codec, the finrocket protocol v1
                  (:class:`FinrocketCodecV1`), built from the two below
``v1_framing``    v1 frames: header and CRC, the stream decoder and its receiver rules
``v1_messages``   v1 payloads: each message's layout, encoded and decoded
================  ========================================================================

The protocol's constants, message types and CRC are :mod:`finrocket_sim.rig.protocol`.
The names below are imported on first use.
"""

from finrocket_sim.core.lazy import lazy_exports

_EXPORTS = {
    "LinkDown": "finrocket_sim.rig.link.transport",
    "Transport": "finrocket_sim.rig.link.transport",
    "SerialTransport": "finrocket_sim.rig.link.serial_port",
    "FdTransport": "finrocket_sim.rig.link.pty_pair",
    "open_pty_pair": "finrocket_sim.rig.link.pty_pair",
    "close_pty_pair": "finrocket_sim.rig.link.pty_pair",
    "UdpTransport": "finrocket_sim.rig.link.udp",
    "check_device": "finrocket_sim.rig.link.device",
    "Codec": "finrocket_sim.rig.link.codec",
    "load_codec": "finrocket_sim.rig.link.codec",
    "FinrocketCodecV1": "finrocket_sim.rig.link.finrocket_v1",
}

__all__ = sorted(_EXPORTS)


__getattr__ = lazy_exports(__name__, globals(), _EXPORTS)
