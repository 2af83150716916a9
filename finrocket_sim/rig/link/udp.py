"""UDP datagrams as the rig link's transport (portable).

UDP has no connection: the rig side learns its peer from the first datagram and gives
way to a new host session once the old one has fallen silent (:data:`PEER_QUIET_S`).
"""

from __future__ import annotations

import errno
import math
import select
import socket
import time

from finrocket_sim.rig.link.transport import LinkDown, Transport

__all__ = ["PEER_QUIET_S", "UdpTransport"]

#: a rig-side UDP peer silent this long [s] gives way to another address (a new host
#: session); a running drive sends every cycle (HELLO retries every 0.2 s before that)
PEER_QUIET_S = 0.5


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
