"""The rig's side of the protocol, as firmware runs it: what each arriving frame does.

* A HELLO is answered with an ACK (``OK`` for protocol version 1, else
  ``UNSUPPORTED_VERSION``); the first OK ACK starts the TELEMETRY stream.
* A valid COMMAND is applied at the instant it arrived (the physics is first brought up
  to it), clipped to the preset's deflection range (``SATURATED``); ``NEUTRAL`` centres
  the fins.  Over UDP a COMMAND whose sequence number is not newer than the last one
  this host sent is stale and ignored; only a HELLO from a new peer address starts a
  new host's count.
* A HEARTBEAT is answered with a HEARTBEAT carrying the rig's clock.
* Each TELEMETRY frame carries the IMU, the measured fins and the status flags:
  ``EMULATED`` always, ``WATCHDOG``, ``NEUTRAL`` or ``SATURATED`` as the fins are held,
  and ``RX_ERROR`` when a frame was rejected since the previous one.

The frames go out through the link faults (:mod:`finrocket_sim.rig.emulator.faults`).
"""

from __future__ import annotations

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

__all__ = ["Firmware"]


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
        # The newest COMMAND of this host (over UDP older ones are stale). Only a HELLO
        # from a new peer address resets it: a late copy of this host's own HELLO would
        # let stale commands in.
        self._session_seq: int | None = None
        self._session_peer = getattr(transport, "peers", 0)
        self._rx_error = False
        self._rx_bad_prev = 0
        self.last_command: dict[str, Any] | None = None

    def _next_seq(self) -> int:
        s = self._tx_seq
        self._tx_seq = (self._tx_seq + 1) % 65536
        return s

    # --- outgoing ----------------------------------------------------------------------
    def telemetry(self, now: float) -> None:
        """Send one TELEMETRY frame of the rig as it is at ``now``."""
        out = self.physics.sim.outputs()  # a batch of one rig
        status = TelemetryStatus.EMULATED
        if self.physics.watchdog:
            status |= TelemetryStatus.WATCHDOG
        elif self._neutral:
            status |= TelemetryStatus.NEUTRAL
        if self._saturated and not self.physics.watchdog and not self._neutral:
            status |= TelemetryStatus.SATURATED
        bad = self.codec.stats.bad_frames
        if self._rx_error or bad != self._rx_bad_prev:
            status |= TelemetryStatus.RX_ERROR
        self._rx_error = False
        self._rx_bad_prev = bad
        tel = Telemetry(
            t_s=self.physics.rig_time(),
            attitude_deg=tuple(np.degrees(out.imu_euler[0])),
            rates_deg_s=tuple(np.degrees(out.imu_gyro[0])),
            fins_meas_deg=tuple(np.degrees(out.fin_angles[0])),
            status=status,
            cmd_seq=self._last_cmd_seq or 0,
        )
        self.faults.send(self.codec.encode_telemetry(self._next_seq(), tel), now)
        self.counts["telemetry_sent"] += 1

    # --- incoming ----------------------------------------------------------------------
    def handle(self, frame: Frame, t: float) -> None:
        """Act on one frame that arrived at monotonic time ``t``."""
        msg = frame.message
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
                if getattr(self.transport, "peers", 0) != self._session_peer:  # a new host
                    self._session_peer, self._session_seq = self.transport.peers, None
        elif frame.msg_type == MsgType.COMMAND:
            assert isinstance(msg, Command)
            self._command(frame.seq, msg, t)
        elif frame.msg_type == MsgType.HEARTBEAT:
            assert isinstance(msg, Heartbeat)
            self.counts["heartbeats"] += 1
            heartbeat = self.codec.encode_heartbeat(self._next_seq(), self.physics.rig_time())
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
