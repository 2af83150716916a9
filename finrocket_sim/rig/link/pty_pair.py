"""A pseudo-terminal pair for a software rig, and a transport over a raw file descriptor.

POSIX only (``select`` on a file descriptor and ``os.openpty()``).  The emulator
serves the master fd through :class:`FdTransport`; the host opens the slave path with
:class:`~finrocket_sim.rig.link.serial_port.SerialTransport` exactly like a real serial
port.

Linux pty behaviour (measured, kernel 6.x), relevant to the emulator:

* After the master is closed, ``read`` on the slave returns EOF (0 bytes)
  while ``select`` reports it readable - pyserial turns that into
  ``SerialException("device reports readiness to read but returned no
  data")`` - and ``write`` on the slave fails with EIO.  Bytes the slave had
  not read yet are discarded.  ``SerialTransport`` raises ``LinkDown`` on
  the first ``read`` or ``write`` after the master closed (no ``b""`` first).
* ``read`` on the master while no slave fd is open fails with EIO.
  :func:`open_pty_pair` therefore keeps one slave fd open itself, so the
  emulator side sees plain timeouts while no host is connected and the host
  can disconnect and reconnect.  The price: nobody drains that fd, so the
  emulator's output accumulates (about 19 KB fit) until a host opens the
  slave; pyserial flushes the input buffer on open, so a host never sees stale
  bytes, and :class:`FdTransport` with ``drop_when_full=True`` never blocks.
"""

from __future__ import annotations

import os
import select
import time

from finrocket_sim.rig.link.transport import LinkDown, Transport

__all__ = ["FdTransport", "open_pty_pair", "close_pty_pair"]

_READ_CHUNK = 4096


class FdTransport(Transport):
    """Transport over a raw POSIX file descriptor, e.g. the master side of a pty.

    POSIX only.  The fd is switched to non-blocking mode and owned by the
    transport (closed by :meth:`close`; a pty pair made by
    :func:`open_pty_pair` is closed completely).

    Args:
        fd: Open file descriptor, readable and writable.
        write_timeout_s: Longest a write waits for buffer space (s) before
            ``LinkDown`` (when ``drop_when_full`` is False).
        drop_when_full: If True, bytes that do not fit in the OS buffer are
            dropped at once (counted in ``bytes_dropped``) instead of waiting -
            like a UART that transmits whether or not anyone listens.  Use it
            on the emulator side so it can never block on an absent host.

    Attributes:
        bytes_dropped: Bytes discarded because the buffer was full.
    """

    def __init__(
        self, fd: int, *, write_timeout_s: float = 1.0, drop_when_full: bool = False
    ) -> None:
        super().__init__()
        self.fd = fd
        self.write_timeout_s = write_timeout_s
        self.drop_when_full = drop_when_full
        self.bytes_dropped = 0
        self._closed = False
        os.set_blocking(fd, False)

    @property
    def closed(self) -> bool:
        return self._closed

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            close_pty_pair(self.fd)

    def write(self, data: bytes) -> None:
        self._check_open()
        view = memoryview(bytes(data))
        deadline = time.monotonic() + self.write_timeout_s
        while view:
            try:
                n = os.write(self.fd, view)
            except BlockingIOError:
                n = 0
            except OSError as exc:
                raise LinkDown(f"fd {self.fd}: write failed: {exc}") from exc
            self.bytes_written += n
            view = view[n:]
            if not view:
                break
            if self.drop_when_full:
                self.bytes_dropped += len(view)
                return
            left = deadline - time.monotonic()
            if left <= 0:
                raise LinkDown(f"fd {self.fd}: write timed out ({len(view)} bytes unsent)")
            select.select([], [self.fd], [], left)

    def read(self, timeout_s: float) -> bytes:
        self._check_open()
        timeout_s = self._check_timeout(timeout_s)
        try:
            ready, _, _ = select.select([self.fd], [], [], timeout_s)
            if not ready:
                return b""
            data = os.read(self.fd, _READ_CHUNK)
        except BlockingIOError:
            return b""
        except OSError as exc:
            raise LinkDown(f"fd {self.fd}: read failed: {exc}") from exc
        if not data:
            raise LinkDown(f"fd {self.fd}: end of file (peer closed)")
        self.bytes_read += len(data)
        return data


# Slave fds held open by open_pty_pair, keyed by master fd.
_HELD_SLAVES: dict[int, int] = {}


def open_pty_pair(*, hold_slave: bool = True) -> tuple[int, str]:
    """Create a pseudo-terminal pair for a software rig emulator.  POSIX only.

    The emulator uses the master fd (wrap it in :class:`FdTransport`); the
    host opens ``slave_path`` with :class:`SerialTransport` exactly like a real
    serial port.  The slave is set to raw mode (no echo, no CR/LF mapping)
    before anything can be written.

    Args:
        hold_slave: Keep one slave fd open inside this process so that the
            master never sees EIO while no host is connected (see the module
            docstring).  Release it with :func:`close_pty_pair` or by closing
            the ``FdTransport`` that owns the master.

    Returns:
        (master_fd, slave_path), e.g. ``(5, "/dev/pts/3")``.

    Raises:
        OSError: If the platform has no ptys (``os.openpty`` missing or failing).
    """
    import tty  # POSIX only

    master_fd, slave_fd = os.openpty()
    try:
        tty.setraw(slave_fd)
        slave_path = os.ttyname(slave_fd)
    except BaseException:
        os.close(master_fd)
        os.close(slave_fd)
        raise
    if hold_slave:
        _HELD_SLAVES[master_fd] = slave_fd
    else:
        os.close(slave_fd)
    return master_fd, slave_path


def close_pty_pair(master_fd: int) -> None:
    """Close ``master_fd`` and the slave fd :func:`open_pty_pair` held for it.

    Call it once per pair (closing an fd number twice could close an unrelated
    file that reused it); :meth:`FdTransport.close` calls it for you.  Works on
    any fd: one that :func:`open_pty_pair` did not make is simply closed.
    """
    slave_fd = _HELD_SLAVES.pop(master_fd, None)
    for fd in (master_fd, slave_fd):
        if fd is None:
            continue
        try:
            os.close(fd)
        except OSError:
            pass
