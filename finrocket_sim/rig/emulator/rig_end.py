"""The rig end of the emulator's link: a pseudo-terminal (POSIX) or a UDP socket."""

from __future__ import annotations

from finrocket_sim.rig.link.pty_pair import FdTransport, open_pty_pair
from finrocket_sim.rig.link.transport import LinkDown, Transport
from finrocket_sim.rig.link.udp import UdpTransport

__all__ = ["open_emulator_link"]


def open_emulator_link(
    link: str = "pty", *, host: str = "127.0.0.1", port: int = 0
) -> tuple[Transport, str, bool]:
    """Open the rig end of a link.

    Args:
        link: ``pty`` (POSIX: a pseudo-terminal; the host opens the slave path
            like a serial port) or ``udp``.
        host: UDP address to bind.
        port: UDP port to bind, 0 for a free one.

    Returns:
        (transport, device, datagrams): the device string the host passes to
        ``rig drive --device`` (a pty slave path or ``udp://HOST:PORT``) and
        whether the link carries datagrams.

    Raises:
        OSError: No ptys on this platform, or the UDP port cannot be bound.
    """
    if link == "pty":
        master, path = open_pty_pair(hold_slave=True)
        return FdTransport(master, drop_when_full=True), path, False
    if link == "udp":
        try:
            t = UdpTransport(local=(host, port))
        except LinkDown as exc:
            raise OSError(str(exc)) from exc
        h, p = t.local_address
        return t, f"udp://{h}:{p}", True
    raise ValueError(f"link must be 'pty' or 'udp', got {link!r}")
