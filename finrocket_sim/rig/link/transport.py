"""The byte transport of the rig link: the interface every transport keeps.

A :class:`Transport` moves opaque bytes; framing is the codec's job
(:mod:`finrocket_sim.rig.link.codec`).  All transports share the same small
contract:

* ``write(data)`` sends all bytes (or raises :class:`LinkDown`);
* ``read(timeout_s)`` waits at most ``timeout_s`` seconds and returns whatever
  bytes are available, ``b""`` on timeout - never a partial "frame" notion;
* ``close()`` is idempotent; ``closed`` tells whether it was called;
* a dead link (EOF, I/O error, unplugged USB adapter, closed pty master)
  raises :class:`LinkDown` from ``read``/``write``, and so does any use after
  ``close()``.  ``LinkDown`` is final: open a new transport to reconnect.

The transports: :class:`~finrocket_sim.rig.link.serial_port.SerialTransport` (a serial
port through pyserial, wherever pyserial works),
:class:`~finrocket_sim.rig.link.pty_pair.FdTransport` and
:func:`~finrocket_sim.rig.link.pty_pair.open_pty_pair` (a raw file descriptor and a
pseudo-terminal pair for the emulator; POSIX only) and
:class:`~finrocket_sim.rig.link.udp.UdpTransport` (UDP datagrams; portable).

Only the standard library is used.
"""

from __future__ import annotations

import abc

__all__ = ["LinkDown", "Transport"]


class LinkDown(ConnectionError):
    """The link is gone (EOF, I/O error, device removed, or transport closed)."""


class Transport(abc.ABC):
    """Minimal byte-stream transport.

    Attributes:
        bytes_read: Total bytes returned by :meth:`read`.
        bytes_written: Total bytes accepted by :meth:`write`.
    """

    def __init__(self) -> None:
        self.bytes_read = 0
        self.bytes_written = 0

    @abc.abstractmethod
    def write(self, data: bytes) -> None:
        """Send all of ``data``.

        Raises:
            LinkDown: If the link is down, closed, or the write timed out.
        """

    @abc.abstractmethod
    def read(self, timeout_s: float) -> bytes:
        """Wait up to ``timeout_s`` seconds (>= 0; 0 polls) for bytes.

        Returns:
            The bytes available (at least one), or ``b""`` on timeout.

        Raises:
            LinkDown: On EOF, an I/O error, or after :meth:`close`.
        """

    @abc.abstractmethod
    def close(self) -> None:
        """Release the link.  Idempotent."""

    @property
    @abc.abstractmethod
    def closed(self) -> bool:
        """True once :meth:`close` was called."""

    def __enter__(self) -> Transport:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _check_open(self) -> None:
        if self.closed:
            raise LinkDown(f"{type(self).__name__} is closed")

    @staticmethod
    def _check_timeout(timeout_s: float) -> float:
        timeout_s = float(timeout_s)
        if not timeout_s >= 0.0:  # also rejects NaN
            raise ValueError(f"timeout_s must be >= 0, got {timeout_s!r}")
        return timeout_s
