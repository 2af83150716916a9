"""The host's end of the rig link during a drive: commands out, telemetry in, link health.

:func:`open_link` opens the transport a device string names; :class:`HostLink` speaks
the protocol over it for :func:`finrocket_sim.rig.drive.drive`: the HELLO handshake,
sending COMMANDs (numbered, timed for the round trip), decoding what the rig sends
(the newest TELEMETRY, the ACK, bad-frame counts) and the host-side watchdog checks
that end a run (stalled IMU, corrupted line, the rig's own watchdog).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from finrocket_sim.rig.drive.options import DriveConfigError, DriveOptions
from finrocket_sim.rig.link.codec import Codec, load_codec
from finrocket_sim.rig.link.serial_port import SerialTransport
from finrocket_sim.rig.link.transport import LinkDown, Transport
from finrocket_sim.rig.link.udp import UdpTransport
from finrocket_sim.rig.protocol import (
    SEQ_MODULUS,
    Ack,
    AckStatus,
    MsgType,
    Telemetry,
    TelemetryStatus,
)

__all__ = ["DriveFault", "HostLink", "LinkSnapshot", "open_link"]


class DriveFault(Exception):
    """A fault detected during a run (link, rig, schedule or model).

    :func:`~finrocket_sim.rig.drive.drive` answers it by commanding neutral, closing
    the log and raising :class:`~finrocket_sim.rig.drive.RigFault`.
    """


def open_link(device: str, *, baud: int = 921600) -> tuple[Transport, bool]:
    """Open the host end of a link.

    Args:
        device: A serial port path (``/dev/ttyACM0``, ``COM3``, a pty slave) or
            ``udp://HOST:PORT`` (the rig's address).
        baud: Serial baud rate.

    Returns:
        (transport, datagrams).

    Raises:
        DriveConfigError: A malformed ``udp://`` address.
        LinkDown: The port cannot be opened.
    """
    if device.startswith("udp://"):
        host, sep, port = device[len("udp://") :].rpartition(":")
        if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
            raise DriveConfigError(f"--device {device!r}: allowed udp://HOST:PORT")
        local = "127.0.0.1" if host in ("127.0.0.1", "localhost") else "0.0.0.0"
        return UdpTransport(local=(local, 0), remote=(host, int(port))), True
    return SerialTransport(device, baud), False


@dataclass(frozen=True)
class LinkSnapshot:
    """What a log row takes from the link, as it was at one cycle (see `HostLink`)."""

    latest: Telemetry | None
    latest_seq: int
    latest_rx: float


class HostLink:
    """One drive session's conversation with the rig.

    Args:
        transport: The open host-side transport (None: nothing can be sent).
        device: The device string, for messages.
        options: The drive's settings (codec, handshake, watchdog limits).

    Attributes kept for the loop, the log and the summary: ``latest`` (newest
    TELEMETRY), ``latest_seq`` (its frame sequence number), ``latest_rx`` (monotonic
    time it arrived), ``ack`` (the rig's ACK to our HELLO), ``alive`` (False once the
    transport reported the link down), counters and round-trip times.
    """

    def __init__(self, transport: Transport | None, device: str, options: DriveOptions) -> None:
        self.transport = transport
        self.device = device
        self.o = options
        self.codec: Codec = load_codec(options.codec)
        self.tx_seq = 0
        self.commands_sent = 0
        self.last_sent: dict[str, Any] | None = None
        self.alive = True
        self.latest: Telemetry | None = None
        self.latest_seq = 0
        self.latest_rx = 0.0
        self.tel_frames = 0
        self.bad_since_valid = 0
        self.bad_prev = 0
        self.ack: Ack | None = None
        self.hellos: set[int] = set()
        self.flags_seen = 0
        self.rig_accepted = False
        self.send_time = np.full(SEQ_MODULUS, np.nan)
        self.rtt: list[float] = []

    def snapshot(self) -> LinkSnapshot:
        """The newest TELEMETRY, its sequence number and arrival time, as of now."""
        return LinkSnapshot(self.latest, self.latest_seq, self.latest_rx)

    @property
    def can_send(self) -> bool:
        """The link is up and the transport open."""
        return self.alive and self.transport is not None and not self.transport.closed

    def next_seq(self) -> int:
        """The next sequence number of a frame we send."""
        s = self.tx_seq
        self.tx_seq = (s + 1) % SEQ_MODULUS
        return s

    def _write(self, frame: bytes) -> None:
        assert self.transport is not None
        try:
            self.transport.write(frame)
        except LinkDown:
            self.alive = False
            raise

    def send_command(self, fins_deg: np.ndarray, flags: int, now: float) -> int:
        """Send a COMMAND (fins [deg], :class:`CommandFlags`) at monotonic time ``now``.

        Returns:
            Its sequence number.

        Raises:
            LinkDown: The link is down (``alive`` becomes False).
        """
        seq = self.next_seq()
        self._write(self.codec.encode_command(seq, fins_deg.tolist(), flags))
        self.send_time[seq] = now
        self.commands_sent += 1
        self.last_sent = {"seq": seq, "fins_deg": [float(v) for v in fins_deg], "flags": int(flags)}
        return seq

    def read(self, timeout: float) -> None:
        """Take in what the rig sent, waiting up to ``timeout`` [s] for the first bytes.

        Raises:
            LinkDown: The link is down (``alive`` becomes False).
        """
        assert self.transport is not None
        try:
            data = self.transport.read(max(0.0, timeout))
        except LinkDown:
            self.alive = False
            raise
        if data:
            self._process(data, time.monotonic())

    def _process(self, data: bytes, now: float) -> None:
        got_tel = False
        for fr in self.codec.feed(data):
            if fr.msg_type == MsgType.TELEMETRY:
                tel = fr.message
                assert isinstance(tel, Telemetry)
                self.latest, self.latest_seq, self.latest_rx = tel, fr.seq, now
                self.tel_frames += 1
                got_tel = True
                self.flags_seen |= int(tel.status)
                if not tel.status & TelemetryStatus.WATCHDOG:
                    if not self.rig_accepted:
                        self.rig_accepted = True
                    ts = self.send_time[tel.cmd_seq]
                    if math.isfinite(ts):
                        self.rtt.append(now - ts)
                        self.send_time[tel.cmd_seq] = np.nan
            elif fr.msg_type == MsgType.ACK:
                ack = fr.message
                assert isinstance(ack, Ack)
                if ack.acked_seq in self.hellos and self.ack is None:
                    self.ack = ack
        bad = self.codec.stats.bad_frames
        if got_tel:
            self.bad_since_valid = 0
        else:
            self.bad_since_valid += bad - self.bad_prev
        self.bad_prev = bad

    def handshake(self) -> None:
        """HELLO until the rig ACKs (unless the handshake is off), then wait for TELEMETRY.

        Raises:
            DriveFault: No ACK, a refused session, or no TELEMETRY in time.
        """
        o = self.o
        if o.handshake:
            for _ in range(o.hello_tries):
                seq = self.next_seq()
                self.hellos.add(seq)
                try:
                    hello = self.codec.encode_hello(seq, "finrocket-sim rig drive")
                except NotImplementedError as exc:
                    raise DriveFault(f"{exc}: use --no-handshake with this codec") from exc
                self._write(hello)
                end = time.monotonic() + o.hello_timeout_s
                while self.ack is None and time.monotonic() < end:
                    self.read(end - time.monotonic())
                if self.ack is not None:
                    break
            if self.ack is None:
                raise DriveFault(
                    f"no ACK from the rig on {self.device} after {o.hello_tries} "
                    f"HELLOs ({o.hello_timeout_s:g} s each): is it powered, the "
                    "device right, the codec right? (--no-handshake for a rig "
                    "without HELLO)"
                )
            if self.ack.status != AckStatus.OK:
                raise DriveFault(
                    f"the rig refused the session: ACK status "
                    f"{AckStatus(self.ack.status).name}, it speaks protocol "
                    f"version {self.ack.protocol_version}"
                )
        end = time.monotonic() + o.first_telemetry_timeout_s
        beat = time.monotonic()
        while self.latest is None and time.monotonic() < end:
            if not o.handshake and time.monotonic() >= beat:
                # No HELLO: a HEARTBEAT (no effect on the fins) tells a UDP rig where we are.
                try:
                    self._write(self.codec.encode_heartbeat(self.next_seq(), time.monotonic()))
                except NotImplementedError:
                    beat = math.inf
                beat += 0.2
            self.read(min(end, beat) - time.monotonic())
        if self.latest is None:
            st = self.codec.stats
            raise DriveFault(
                f"no TELEMETRY from the rig within {o.first_telemetry_timeout_s:g} s "
                f"({st.garbage_bytes} garbage bytes, {st.bad_frames} bad frames)"
            )

    def check_health(self, now: float, t: float) -> None:
        """The host-side watchdog checks at monotonic time ``now``, run time ``t`` [s].

        Raises:
            DriveFault: Telemetry stalled, too many bad frames in a row, or the rig's
                watchdog holds the fins (after it had accepted commands, or still
                ``accept_timeout_s`` into the run).
        """
        o = self.o
        age = now - self.latest_rx
        if age > o.telemetry_timeout_s:
            st = self.codec.stats
            extra = (
                f"; {st.garbage_bytes} garbage bytes and {st.bad_frames} bad frames "
                "received so far: line noise, a wrong baud rate or codec?"
                if st.garbage_bytes or st.bad_frames
                else ""
            )
            raise DriveFault(
                f"IMU stalled: no valid TELEMETRY for {age:.3f} s "
                f"(--telemetry-timeout {o.telemetry_timeout_s:g} s){extra}"
            )
        if self.bad_since_valid >= o.max_bad_frames:
            st = self.codec.stats
            raise DriveFault(
                f"{self.bad_since_valid} bad frames in a row without a valid "
                f"TELEMETRY (--max-bad-frames {o.max_bad_frames}; CRC failures "
                f"{st.crc_failures}, truncated {st.truncated}, bad payload "
                f"{st.bad_payload}): the line is corrupting frames"
            )
        tel = self.latest
        if o.rig_watchdog_fault and tel is not None:
            wd = bool(tel.status & TelemetryStatus.WATCHDOG)
            if wd and self.rig_accepted:
                raise DriveFault(
                    "the rig's watchdog centred the fins (WATCHDOG flag): our "
                    "COMMANDs stopped reaching it"
                )
            if wd and t > o.accept_timeout_s:
                raise DriveFault(
                    f"the rig has not applied any COMMAND after {t:.2f} s (WATCHDOG "
                    "flag still set): check the link's host -> rig direction and "
                    "the codec"
                )
