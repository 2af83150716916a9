"""The host's end of the rig link during a drive: commands out, telemetry in, link health.

:func:`open_link` opens the transport a device string names; :class:`HostLink` speaks
the protocol over it for :func:`finrocket_sim.rig.drive.drive`: the HELLO handshake (and
what arrived instead of an ACK), the start of the run (what the link buffered before is
discarded; t = 0 is the first TELEMETRY after it), sending COMMANDs (numbered, timed for
the round trip), decoding what the rig sends (the newest TELEMETRY, the ACK, bad frames)
and the checks that end a run (PROTOCOL.md section 5.1): every TELEMETRY within its
ranges, with a rig time that moves on (:mod:`~finrocket_sim.rig.drive.checks`: not back,
not a replay, not frozen), without the rig's own IMU_FAULT or SERVO_FAULT; no stalled
IMU, no corrupted line, no rig watchdog.
"""

from __future__ import annotations

import math
import time
from collections import Counter
from dataclasses import dataclass
from typing import Any

import numpy as np

from finrocket_sim.rig.drive.checks import (
    BAD_WINDOW_FRAMES_PER_LIMIT,
    FAULT,
    FRESH,
    LATE,
    REJECT_REASONS,
    REPEAT,
    BadFrameWindow,
    RigClock,
    fmt_s,
    rejected_label,
)
from finrocket_sim.rig.drive.options import DriveConfigError, DriveOptions
from finrocket_sim.rig.link.codec import Codec, load_codec
from finrocket_sim.rig.link.serial_port import SerialTransport
from finrocket_sim.rig.link.transport import LinkDown, Transport
from finrocket_sim.rig.link.udp import UdpTransport
from finrocket_sim.rig.protocol import (
    SEQ_MODULUS,
    Ack,
    AckStatus,
    Frame,
    MsgType,
    Rejected,
    Telemetry,
    TelemetryStatus,
    telemetry_range_error,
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
    transport reported the link down), ``running`` (the run has started: its checks are
    on), ``fault`` (the first check that failed, raised by :meth:`check_health`),
    counters and round-trip times.
    """

    def __init__(self, transport: Transport | None, device: str, options: DriveOptions) -> None:
        self.transport = transport
        self.device = device
        self.o = options
        self.codec: Codec = load_codec(options.codec)
        self.datagrams = isinstance(transport, UdpTransport) or device.startswith("udp://")
        self.tx_seq = 0
        self.commands_sent = 0
        self.last_sent: dict[str, Any] | None = None
        self.alive = True
        self.running = False
        self.fault: str | None = None
        self.latest: Telemetry | None = None
        self.latest_seq = 0
        self.latest_rx = 0.0
        self.tel_frames = 0  # fresh TELEMETRY in the run
        self.before_start = 0  # TELEMETRY received before t = 0 (dropped)
        self.repeated = 0  # TELEMETRY that repeated the newest rig time (dropped)
        self.late = 0  # UDP datagrams overtaken on the way (dropped)
        self._repeats_since_fresh = 0
        self.clock = RigClock(self.datagrams)
        self.window = BadFrameWindow(BAD_WINDOW_FRAMES_PER_LIMIT * options.max_bad_frames)
        self.ack: Ack | None = None
        self.hellos: set[int] = set()
        self.heard: Counter[str] = Counter()  # what arrived before the run, by kind
        self._rejected_before = 0  # of it: rejected frames
        self._rejected_acks = 0  # of them: ACKs
        self._unmatched_acks = 0  # valid ACKs of no HELLO of ours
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

    def read(self, timeout: float) -> bool:
        """Take in what the rig sent, waiting up to ``timeout`` [s] for the first bytes.

        Returns:
            Whether any bytes arrived.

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
        return bool(data)

    def _fail(self, message: str) -> None:
        """Record a fault of the run (the first one counts); :meth:`check_health` raises it."""
        if self.fault is None:
            self.fault = message

    def _process(self, data: bytes, now: float) -> None:
        for item in self.codec.feed_with_rejects(data):
            rejected = isinstance(item, Rejected)
            if self.running:
                bad = self.window.push(item.reason if isinstance(item, Rejected) else None)
                if bad >= self.o.max_bad_frames and self.fault is None:
                    self._fail(self._bad_frames_message())
            elif rejected:
                self.heard[rejected_label(item)] += 1
                self._rejected_before += 1
                self._rejected_acks += item.msg_type == MsgType.ACK
            if rejected:
                continue
            assert isinstance(item, Frame)
            if item.msg_type == MsgType.TELEMETRY:
                self._telemetry(item, now)
            elif item.msg_type == MsgType.ACK:
                ack = item.message
                assert isinstance(ack, Ack)
                if ack.acked_seq in self.hellos:
                    if self.ack is None:
                        self.ack = ack
                elif not self.running:
                    self.heard[f"ACK of no HELLO of ours (acked_seq {ack.acked_seq})"] += 1
                    self._unmatched_acks += 1
            elif not self.running:
                self.heard[item.msg_type.name] += 1

    def _telemetry(self, fr: Frame, now: float) -> None:
        tel = fr.message
        assert isinstance(tel, Telemetry)
        if not self.running:
            # the rig streams; the frame itself is from before the run and is not used
            self.latest, self.latest_seq, self.latest_rx = tel, fr.seq, now
            self.before_start += 1
            self.heard["TELEMETRY"] += 1
            self.clock.saw(fr.seq, tel.t_s)
            return
        problem = telemetry_range_error(tel)
        if problem is not None:
            self._fail(f"the rig sent TELEMETRY out of range (frame seq {fr.seq}): {problem}")
            return
        verdict, why = self.clock.judge(fr.seq, tel.t_s, now)
        if verdict == REPEAT:
            self.repeated += 1
            self._repeats_since_fresh += 1
            return
        if verdict == LATE:
            self.late += 1
            return
        if verdict == FAULT:
            self._fail(why)
            return
        assert verdict == FRESH
        self._repeats_since_fresh = 0
        self.latest, self.latest_seq, self.latest_rx = tel, fr.seq, now
        self.tel_frames += 1
        self.flags_seen |= int(tel.status)
        if not tel.status & TelemetryStatus.WATCHDOG:
            self.rig_accepted = True
            ts = self.send_time[tel.cmd_seq]
            if math.isfinite(ts):
                self.rtt.append(now - ts)
                self.send_time[tel.cmd_seq] = np.nan
        if tel.status & TelemetryStatus.IMU_FAULT:
            self._fail(
                f"the rig reports IMU_FAULT at rig time {fmt_s(tel.t_s)} s (frame seq "
                f"{fr.seq}): its attitude and rates are stale or invalid"
            )
        elif tel.status & TelemetryStatus.SERVO_FAULT:
            self._fail(
                f"the rig reports SERVO_FAULT at rig time {fmt_s(tel.t_s)} s (frame seq "
                f"{fr.seq}): a servo is faulty, its measured fin angles may be wrong"
            )

    def _bad_frames_message(self) -> str:
        w = self.window
        why = ", ".join(f"{REJECT_REASONS.get(r, r)} {n}" for r, n in w.reasons().most_common())
        return (
            f"{w.bad} bad frames among the last {len(w)} frames received "
            f"(--max-bad-frames {self.o.max_bad_frames} in any {w.size}; {why}): the line "
            "is corrupting frames"
        )

    def _heard_text(self) -> str:
        """What arrived before the run, for a message: "3 TELEMETRY, 2 garbage bytes"."""
        parts = [f"{n} {what}" for what, n in self.heard.most_common()]
        g = self.codec.stats.garbage_bytes
        if g:
            parts.append(f"{g} garbage bytes")
        return ", ".join(parts)

    def _no_ack_message(self) -> str:
        o = self.o
        tries = f"after {o.hello_tries} HELLOs ({o.hello_timeout_s:g} s each)"
        heard = self._heard_text()
        if not heard:
            return (
                f"no ACK from the rig on {self.device} {tries} and nothing received: is "
                "it powered, the device right, the codec right? (--no-handshake for a "
                "rig without HELLO)"
            )
        if self._rejected_acks:
            hint = "the rig answers with an ACK that is not valid (PROTOCOL.md section 4.5)"
        elif self._rejected_before:
            hint = "frames arrive damaged or in another framing: the baud rate, the codec?"
        elif self._unmatched_acks:
            hint = ("its ACKs must carry the sequence number of the HELLO they answer "
                    "(PROTOCOL.md section 4.5)")
        elif self.heard.get("TELEMETRY"):
            hint = "the rig streams but does not answer HELLO (--no-handshake for such a rig)"
        elif not self.heard:
            hint = "only noise: the baud rate, the codec?"
        else:
            hint = "the rig does not answer our HELLO"
        return f"no ACK from the rig on {self.device} {tries}; received {heard}: {hint}"

    def handshake(self) -> None:
        """HELLO until the rig ACKs (unless the handshake is off), then wait for TELEMETRY.

        Raises:
            DriveFault: No ACK (the message says what arrived instead), a refused
                session, or no TELEMETRY in time.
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
                raise DriveFault(self._no_ack_message())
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
            heard = self._heard_text()
            raise DriveFault(
                f"no TELEMETRY from the rig within {o.first_telemetry_timeout_s:g} s "
                f"(received {heard or 'nothing'}; {self.codec.stats.bad_frames} bad frames)"
            )

    def start_run(self) -> float:
        """Start the run: discard what the link holds, then wait for the next TELEMETRY.

        Everything received so far, and all the link buffered, was sent before the host
        was ready (a rig that streams from boot fills the buffers while the host builds
        its models): it is read and dropped. t = 0 is the arrival of the first TELEMETRY
        after that; the run's checks start with it.

        Returns:
            The monotonic time of t = 0 (that frame's arrival; now, if it failed a check:
            :meth:`check_health` then raises the fault).

        Raises:
            DriveFault: No TELEMETRY within ``first_telemetry_timeout_s``.
            LinkDown: The link is down.
        """
        o = self.o
        end = time.monotonic() + o.first_telemetry_timeout_s
        self.running = False
        while self.read(0.0) and time.monotonic() < end:
            pass  # a fresh frame arriving meanwhile is dropped too: the next one is t = 0
        self.running = True
        self.clock.start()
        self.window.clear()
        end = time.monotonic() + o.first_telemetry_timeout_s
        while self.tel_frames == 0 and self.fault is None:
            left = end - time.monotonic()
            if left <= 0:
                raise DriveFault(
                    f"no TELEMETRY within {o.first_telemetry_timeout_s:g} s of the start of "
                    f"the run ({self.before_start} frames before it): the rig stopped "
                    "streaming"
                )
            self.read(left)
        return self.latest_rx if self.tel_frames else time.monotonic()

    def telemetry_rate_hz(self) -> float | None:
        """Fresh TELEMETRY frames per second of rig time in the run (None: too few)."""
        return self.clock.rate_hz()

    def check_health(self, now: float, t: float) -> None:
        """The host-side checks at monotonic time ``now``, run time ``t`` [s].

        Raises:
            DriveFault: A frame failed its checks (out of range, rig time not moving on,
                IMU_FAULT, SERVO_FAULT, too many bad frames: :attr:`fault`), telemetry
                stalled or frozen, or the rig's watchdog holds the fins (after it had
                accepted commands, or still ``accept_timeout_s`` into the run).
        """
        o = self.o
        if self.fault is not None:
            raise DriveFault(self.fault)
        age = now - self.latest_rx
        if age > o.telemetry_timeout_s:
            if self._repeats_since_fresh:
                assert self.latest is not None
                raise DriveFault(
                    f"frozen telemetry: {self._repeats_since_fresh} frames repeated rig "
                    f"time {fmt_s(self.latest.t_s)} s and none was newer for {age:.3f} s "
                    f"(--telemetry-timeout {o.telemetry_timeout_s:g} s): the rig's data "
                    "stopped while its frames went on"
                )
            st = self.codec.stats
            extra = (
                f"; {st.garbage_bytes} garbage bytes and {st.bad_frames} bad frames "
                "received so far: line noise, a wrong baud rate or codec?"
                if st.garbage_bytes or st.bad_frames
                else ""
            )
            if self.late:
                extra += f"; {self.late} UDP datagrams arrived out of order and were dropped"
            raise DriveFault(
                f"IMU stalled: no valid TELEMETRY for {age:.3f} s "
                f"(--telemetry-timeout {o.telemetry_timeout_s:g} s){extra}"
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
                udp = (
                    "; over UDP without the handshake, a rig that starts a new host's "
                    "session only with a HELLO discards our COMMANDs as older than the "
                    "last host's (PROTOCOL.md section 3.1)"
                    if self.datagrams and not o.handshake
                    else ""
                )
                raise DriveFault(
                    f"the rig has not applied any COMMAND after {t:.2f} s (WATCHDOG "
                    "flag still set): check the link's host -> rig direction and "
                    f"the codec{udp}"
                )
