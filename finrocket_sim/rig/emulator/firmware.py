"""The rig's side of the protocol, as firmware runs it: what each arriving frame does.

* A HELLO is answered with an ACK (``OK`` for protocol version 1, else
  ``UNSUPPORTED_VERSION``); the first OK ACK starts the TELEMETRY stream.
* A valid COMMAND is applied at the instant it arrived (the physics is first brought up
  to it), clipped to the preset's deflection range (``SATURATED``); ``NEUTRAL`` centres
  the fins.  Over UDP a COMMAND whose sequence number is not newer than the last one
  this host sent is stale and ignored; only the first frame from a new peer address
  (a HELLO, or a HEARTBEAT or COMMAND of a host without the handshake) starts a new
  host's count.
* A HEARTBEAT is answered with a HEARTBEAT carrying the rig's clock.
* Each TELEMETRY frame carries the rig time, the IMU, the measured fins and the status
  flags: ``EMULATED`` always, ``WATCHDOG``, ``NEUTRAL`` or ``SATURATED`` as the fins are
  held, and ``RX_ERROR`` when a frame was rejected since the previous one.  At most one
  goes out per physics step, so no two carry the same rig time.

The rig's own faults are injected here (all off by default; times from the first valid
COMMAND, as the link faults'): ``IMU_FAULT`` or ``SERVO_FAULT`` raised from a given time
on, a clock that jumps back by :data:`CLOCK_BACK_S`, a frozen stream (the same TELEMETRY
frame sent again and again) and a replay (the frames of the last :data:`REPLAY_S` sent
again, in a loop, instead of new ones).  The frames go out through the link faults
(:mod:`finrocket_sim.rig.emulator.faults`).
"""

from __future__ import annotations

from collections import deque
from typing import Any

import numpy as np

from finrocket_sim.rig.emulator.faults import LinkFaults
from finrocket_sim.rig.emulator.options import EmulatorOptions
from finrocket_sim.rig.emulator.physics import EmulatedRig
from finrocket_sim.rig.link.codec import Codec
from finrocket_sim.rig.link.transport import Transport
from finrocket_sim.rig.protocol import (
    AckStatus,
    Command,
    CommandFlags,
    Frame,
    Heartbeat,
    Hello,
    MsgType,
    Telemetry,
    TelemetryStatus,
    seq_is_newer,
)

__all__ = ["CLOCK_BACK_S", "REPLAY_S", "Firmware"]

#: how far the rig's clock jumps back at ``clock_back_after_s`` [s] (never below 0)
CLOCK_BACK_S = 0.5
#: a replay sends again the TELEMETRY frames of the last this long [s], in a loop
REPLAY_S = 1.0


class Firmware:
    """The protocol state machine of the emulated rig.

    Args:
        physics: The rig it commands and reports on.
        faults: The link faults its frames go out through.
        codec: Framing codec.
        transport: The rig end of the link (a UDP one tells how many peers it served).
        options: The emulator's settings (``stream_from_boot``, ``ident``).
        datagrams: True on UDP: stale commands are ignored.
        counts: The emulator's counters.

    Attributes:
        streaming: TELEMETRY is sent (after the first OK ACK, or from boot).
        last_command: The last valid COMMAND applied (seq, fins_deg, flags, neutral,
            rig_time_s), None before the first.
    """

    def __init__(self, physics: EmulatedRig, faults: LinkFaults, codec: Codec,
                 transport: Transport, options: EmulatorOptions, *, datagrams: bool,
                 counts: dict[str, Any]) -> None:
        self.physics = physics
        self.faults = faults
        self.codec = codec
        self.transport = transport
        self.options = options
        self.datagrams = datagrams
        self.counts = counts
        self._tx_seq = 0
        self.streaming = options.stream_from_boot
        self._neutral = False
        self._saturated = False
        self._last_cmd_seq: int | None = None
        # The newest COMMAND of this host (over UDP older ones are stale). Only the first
        # frame from a new peer address resets it: a late copy of this host's own HELLO
        # would let stale commands in.
        self._session_seq: int | None = None
        self._session_peer = getattr(transport, "peers", 0)
        self._rx_error = False
        self._rx_bad_prev = 0
        self.last_command: dict[str, Any] | None = None
        self._last_step_time: float | None = None  # physics time of the last TELEMETRY
        self._clock_jumped = False
        self._clock_offset = 0.0  # subtracted from the physics time once the clock jumped
        self._frozen: bytes | None = None  # the frame a frozen stream repeats
        # the frames of the last REPLAY_S (kept only where a replay is to come), and
        # once it has begun, the next one to send again
        self._recent: deque[bytes] = deque(maxlen=max(1, round(options.rate_hz * REPLAY_S)))
        self._replay: list[bytes] | None = None
        self._replay_next = 0

    def _next_seq(self) -> int:
        s = self._tx_seq
        self._tx_seq = (self._tx_seq + 1) % 65536
        return s

    # --- outgoing ----------------------------------------------------------------------
    def rig_time(self, now: float) -> float:
        """The rig's clock at ``now`` [s]: the physics time, less the jump back once
        ``clock_back_after_s`` has come."""
        if not self._clock_jumped and self.faults.active_after(
                self.options.clock_back_after_s, now):
            self._clock_jumped = True
            self._clock_offset = min(CLOCK_BACK_S, self.physics.rig_time())
            self.counts["clock_jumps_back"] += 1
        return self.physics.rig_time() - self._clock_offset

    def telemetry(self, now: float) -> None:
        """Send one TELEMETRY frame of the rig as it is at ``now`` (none if the physics has
        not stepped since the previous one: it would repeat its rig time)."""
        o, faults = self.options, self.faults
        if self._frozen is not None:
            self._send_telemetry(self._frozen, now, "telemetry_frozen")
            return
        if self._replay is not None:
            frame = self._replay[self._replay_next]
            self._replay_next = (self._replay_next + 1) % len(self._replay)
            self._send_telemetry(frame, now, "telemetry_replayed")
            return
        step_time = self.physics.rig_time()
        if self._last_step_time is not None and step_time <= self._last_step_time:
            return
        self._last_step_time = step_time
        out = self.physics.sim.outputs()  # a batch of one rig
        status = TelemetryStatus.EMULATED
        if self.physics.watchdog:
            status |= TelemetryStatus.WATCHDOG
        elif self._neutral:
            status |= TelemetryStatus.NEUTRAL
        if self._saturated and not self.physics.watchdog and not self._neutral:
            status |= TelemetryStatus.SATURATED
        if faults.active_after(o.imu_fault_after_s, now):
            status |= TelemetryStatus.IMU_FAULT
        if faults.active_after(o.servo_fault_after_s, now):
            status |= TelemetryStatus.SERVO_FAULT
        bad = self.codec.stats.bad_frames
        if self._rx_error or bad != self._rx_bad_prev:
            status |= TelemetryStatus.RX_ERROR
        self._rx_error = False
        self._rx_bad_prev = bad
        tel = Telemetry(
            t_s=self.rig_time(now),
            attitude_deg=tuple(np.degrees(out.imu_euler[0])),
            rates_deg_s=tuple(np.degrees(out.imu_gyro[0])),
            fins_meas_deg=tuple(np.degrees(out.fin_angles[0])),
            status=status,
            cmd_seq=self._last_cmd_seq or 0,
        )
        frame = self.codec.encode_telemetry(self._next_seq(), tel)
        if faults.active_after(o.freeze_telemetry_after_s, now):
            self._frozen = frame  # from now on, this frame only
        elif o.replay_after_s is not None:
            if faults.active_after(o.replay_after_s, now) and self._recent:
                self._replay = list(self._recent)
                self.telemetry(now)  # the first frame sent again, instead of this one
                return
            self._recent.append(frame)
        self._send_telemetry(frame, now)

    def _send_telemetry(self, frame: bytes, now: float, fake: str | None = None) -> None:
        self.faults.send(frame, now)
        self.counts["telemetry_sent"] += 1
        if fake is not None:
            self.counts[fake] += 1

    # --- incoming ----------------------------------------------------------------------
    def handle(self, frame: Frame, t: float) -> None:
        """Act on one frame that arrived at monotonic time ``t``."""
        msg = frame.message
        peers = getattr(self.transport, "peers", 0)
        if peers != self._session_peer:
            # the first frame of a new host (UDP): its own count, whatever the old one's
            self._session_peer, self._session_seq = peers, None
        if frame.msg_type == MsgType.HELLO:
            assert isinstance(msg, Hello)
            self.counts["hellos"] += 1
            ok = msg.protocol_version == 1
            status = AckStatus.OK if ok else AckStatus.UNSUPPORTED_VERSION
            ack = self.codec.encode_ack(self._next_seq(), frame.seq, MsgType.HELLO, status,
                                        self.options.ident)
            self.faults.send(ack, t)
            self.counts["acks_sent"] += 1
            if ok:
                self.streaming = True
        elif frame.msg_type == MsgType.COMMAND:
            assert isinstance(msg, Command)
            self._command(frame.seq, msg, t)
        elif frame.msg_type == MsgType.HEARTBEAT:
            assert isinstance(msg, Heartbeat)
            self.counts["heartbeats"] += 1
            heartbeat = self.codec.encode_heartbeat(self._next_seq(), self.rig_time(t))
            self.faults.send(heartbeat, t)

    def _command(self, seq: int, cmd: Command, t: float) -> None:
        if self.faults.corrupts_command():
            self._rx_error = True
            return
        last = self._session_seq
        if self.datagrams and last is not None and not seq_is_newer(last, seq):
            self.counts["commands_stale"] += 1
            return
        rig = self.physics
        rig.advance(t)  # the old command holds up to the instant this one arrived
        neutral = bool(cmd.flags & CommandFlags.NEUTRAL)
        fins = np.zeros(4) if neutral else np.asarray(cmd.fins_deg, dtype=float)
        self._saturated = bool(np.any(np.abs(fins) > rig.limit_deg))
        fins = np.clip(fins, -rig.limit_deg, rig.limit_deg)
        rig.command(np.radians(fins), t)
        self._neutral = neutral
        self._last_cmd_seq = self._session_seq = seq
        self.faults.start_clock(t)
        self.counts["commands_applied"] += 1
        self.counts["commands_neutral"] += int(neutral)
        self.last_command = {
            "seq": seq,
            "fins_deg": [float(v) for v in cmd.fins_deg],
            "flags": int(cmd.flags),
            "neutral": neutral,
            "rig_time_s": rig.rig_time(),
        }
