"""Byte transports for the rig link: serial port (pyserial), raw fd, UDP, pty pair.

A :class:`Transport` moves opaque bytes; framing is the codec's job
(:mod:`finrocket_sim.rig.protocol`).  All transports share the same small
contract:

* ``write(data)`` sends all bytes (or raises :class:`LinkDown`);
* ``read(timeout_s)`` waits at most ``timeout_s`` seconds and returns whatever
  bytes are available, ``b""`` on timeout - never a partial "frame" notion;
* ``close()`` is idempotent; ``closed`` tells whether it was called;
* a dead link (EOF, I/O error, unplugged USB adapter, closed pty master)
  raises :class:`LinkDown` from ``read``/``write``, and so does any use after
  ``close()``.  ``LinkDown`` is final: open a new transport to reconnect.

Platform notes: :class:`SerialTransport` works wherever pyserial does.
:class:`FdTransport` and :func:`open_pty_pair` are POSIX only (they use
``select`` on a file descriptor and ``os.openpty()``).  :class:`UdpTransport`
is portable.

Linux pty behaviour (measured, kernel 6.x), relevant to the emulator:

* After the master is closed, ``read`` on the slave returns EOF (0 bytes)
  while ``select`` reports it readable - pyserial turns that into
  ``SerialException("device reports readiness to read but returned no
  data")`` - and ``write`` on the slave fails with EIO.  Bytes the slave had
  not read yet are discarded.  :class:`SerialTransport` raises ``LinkDown`` on
  the first ``read`` or ``write`` after the master closed (no ``b""`` first).
* ``read`` on the master while no slave fd is open fails with EIO.
  :func:`open_pty_pair` therefore keeps one slave fd open itself, so the
  emulator side sees plain timeouts while no host is connected and the host
  can disconnect and reconnect.  The price: nobody drains that fd, so the
  emulator's output accumulates (about 19 KB fit) until a host opens the
  slave; pyserial flushes the input buffer on open, so a host never sees stale
  bytes, and :class:`FdTransport` with ``drop_when_full=True`` never blocks.

Only the standard library and pyserial are used.
"""

from __future__ import annotations

import abc
import errno
import math
import os
import select
import socket
import stat
import time

__all__ = [
    "LinkDown",
    "Transport",
    "SerialTransport",
    "FdTransport",
    "UdpTransport",
    "open_pty_pair",
    "close_pty_pair",
]

_READ_CHUNK = 4096
#: a rig-side UDP peer silent this long [s] gives way to another address (a new host
#: session); a running drive sends every cycle (HELLO retries every 0.2 s before that)
PEER_QUIET_S = 0.5


def check_device(device: str) -> None:
    """Raise ValueError (a usage mistake) for a ``--device`` that cannot be a rig link,
    without opening it (opening a USB serial port can reset the board behind it).

    ``udp://HOST:PORT`` needs a port 1..65535. On POSIX a path must be a character
    device; on Linux one that sysfs places in another class than ``tty`` (``/dev/null``
    and the other memory devices) is refused too. A pseudo-terminal has no sysfs entry
    and is accepted.
    """
    if device.startswith("udp://"):
        host, sep, port = device[len("udp://"):].rpartition(":")
        if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
            raise ValueError(f"--device {device}: allowed udp://HOST:PORT with a port from 1 "
                             "to 65535 (e.g. udp://127.0.0.1:9000)")
        return
    if os.name != "posix":
        return  # COM3 and friends: only opening them tells
    what = "a serial port path (/dev/ttyACM0, a pty from `rig emulate`) or udp://HOST:PORT"
    try:
        st = os.stat(device)
    except FileNotFoundError:
        raise ValueError(f"--device {device}: no such device; give {what}") from None
    except OSError as exc:
        raise ValueError(f"--device {device}: {exc.strerror}; give {what}") from None
    if stat.S_ISDIR(st.st_mode):
        raise ValueError(f"--device {device} is a directory, not a serial port; give {what}")
    if not stat.S_ISCHR(st.st_mode):
        raise ValueError(f"--device {device} is a regular file (or another non-device), not "
                         f"a serial port; give {what}")
    sysfs = f"/sys/dev/char/{os.major(st.st_rdev)}:{os.minor(st.st_rdev)}/subsystem"
    if os.path.exists(sysfs):
        subsystem = os.path.basename(os.path.realpath(sysfs))
        if subsystem != "tty":
            raise ValueError(f"--device {device} is a {subsystem} device, not a serial "
                             f"port; give {what}")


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


class SerialTransport(Transport):
    """Serial port through pyserial; also works on a pty slave path.

    Opening flushes the port's input buffer (pyserial does), so bytes the rig
    sent before are discarded.  The port is put in raw 8N1 mode.

    Args:
        path: Device path, e.g. ``/dev/ttyACM0``, ``COM3`` or a pty slave.
        baud: Baud rate, bit/s (ignored by USB-CDC devices and ptys).
        write_timeout_s: Longest a write may block (s) before ``LinkDown``.
        exclusive: Ask pyserial for an exclusive lock (POSIX ``flock``), so a
            second program cannot open the same port by mistake.

    Raises:
        LinkDown: If the port cannot be opened.
    """

    def __init__(
        self,
        path: str,
        baud: int = 921600,
        *,
        write_timeout_s: float = 1.0,
        exclusive: bool = True,
    ) -> None:
        super().__init__()
        import serial  # pyserial; imported here so the module imports without it

        self._serial_mod = serial
        self.path = path
        self.baud = baud
        self._timeout: float | None = 0.0
        try:
            self._ser = serial.Serial(
                path,
                baud,
                timeout=self._timeout,
                write_timeout=write_timeout_s,
                exclusive=exclusive,
            )
        except (serial.SerialException, OSError, ValueError) as exc:
            raise LinkDown(f"cannot open serial port {path!r}: {exc}") from exc

    @property
    def closed(self) -> bool:
        return not self._ser.is_open

    def close(self) -> None:
        if self._ser.is_open:
            try:
                self._ser.close()
            except (self._serial_mod.SerialException, OSError):
                pass

    def write(self, data: bytes) -> None:
        self._check_open()
        try:
            n = self._ser.write(data)
        except self._serial_mod.SerialTimeoutException as exc:
            raise LinkDown(f"{self.path}: write timed out: {exc}") from exc
        except (self._serial_mod.SerialException, OSError) as exc:
            raise LinkDown(f"{self.path}: write failed: {exc}") from exc
        self.bytes_written += len(data) if n is None else n

    def read(self, timeout_s: float) -> bytes:
        self._check_open()
        timeout_s = self._check_timeout(timeout_s)
        ser = self._ser
        try:
            if timeout_s != self._timeout:
                # Reconfigures the port (tcsetattr) - cheap, and only on change.
                ser.timeout = timeout_s
                self._timeout = timeout_s
            n = ser.in_waiting
            data = ser.read(n if n > 0 else 1)  # returns as soon as >= 1 byte
            if data:
                n = ser.in_waiting
                if n > 0:
                    data += ser.read(n)
        except (self._serial_mod.SerialException, OSError) as exc:
            raise LinkDown(f"{self.path}: read failed: {exc}") from exc
        self.bytes_read += len(data)
        return data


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


class UdpTransport(Transport):
    """UDP datagrams; each :meth:`write` is one datagram.

    UDP has no connection: ``LinkDown`` is raised only after :meth:`close` or
    on a socket error, so detect a dead peer by a telemetry timeout.  Send
    each frame in its own datagram; a lost datagram loses whole frames only.

    Args:
        local: (host, port) to bind; port 0 picks a free one (see
            :attr:`local_address`).  Use ``"127.0.0.1"`` for same-machine links.
        remote: (host, port) to send to and accept from (resolved once, here;
            datagrams from any other address are ignored).  If None, the first
            datagram received fixes the peer (rig/emulator side); writes before
            that are dropped and counted in ``datagrams_dropped``.  Such a peer is
            replaced by another address that sends once it has been silent for
            :data:`PEER_QUIET_S` (a new host session: a host process binds a new
            port); while it talks, other addresses are ignored.

    Attributes:
        datagrams_dropped: Writes dropped for lack of a peer.
        datagrams_ignored: Received datagrams from an address other than the peer.
        peers: How many peers the rig side has served (always 0 on the host side).
    """

    def __init__(
        self,
        local: tuple[str, int] = ("127.0.0.1", 0),
        remote: tuple[str, int] | None = None,
    ) -> None:
        super().__init__()
        self.remote: tuple[str, int] | None = None
        if remote is not None:
            try:
                self.remote = (socket.gethostbyname(remote[0]), int(remote[1]))
            except OSError as exc:
                raise LinkDown(f"cannot resolve UDP peer {remote}: {exc}") from exc
        self.datagrams_dropped = 0
        self.datagrams_ignored = 0
        self.peers = 0
        self._learns_peer = remote is None
        self._peer_heard = -math.inf  # monotonic time of the peer's last datagram
        self._closed = False
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self._sock.bind(local)
        except OSError as exc:
            self._sock.close()
            raise LinkDown(f"cannot bind UDP {local}: {exc}") from exc
        self._sock.setblocking(False)

    @property
    def local_address(self) -> tuple[str, int]:
        """The bound (host, port)."""
        return self._sock.getsockname()

    @property
    def closed(self) -> bool:
        return self._closed

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            self._sock.close()

    def write(self, data: bytes) -> None:
        self._check_open()
        if self.remote is None:
            self.datagrams_dropped += 1
            return
        try:
            self._sock.sendto(data, self.remote)
        except (BlockingIOError, ConnectionRefusedError):
            self.datagrams_dropped += 1  # full socket buffer / ICMP from earlier send
            return
        except OSError as exc:
            raise LinkDown(f"UDP send to {self.remote} failed: {exc}") from exc
        self.bytes_written += len(data)

    def read(self, timeout_s: float) -> bytes:
        self._check_open()
        timeout_s = self._check_timeout(timeout_s)
        chunks: list[bytes] = []
        try:
            ready, _, _ = select.select([self._sock], [], [], timeout_s)
            while ready:
                try:
                    data, addr = self._sock.recvfrom(65535)
                except (BlockingIOError, InterruptedError):
                    break
                except ConnectionRefusedError:
                    continue  # ICMP port unreachable from an earlier send; harmless
                now = time.monotonic()
                if (addr[0], addr[1]) != self.remote:
                    if not self._learns_peer or now - self._peer_heard < PEER_QUIET_S:
                        self.datagrams_ignored += 1
                        continue
                    self.remote = (addr[0], addr[1])  # the first peer, or a new session
                    self.peers += 1
                self._peer_heard = now
                chunks.append(data)
        except OSError as exc:
            if exc.errno == errno.EBADF or self._closed:
                raise LinkDown("UDP socket closed") from exc
            raise LinkDown(f"UDP receive failed: {exc}") from exc
        data = b"".join(chunks)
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
