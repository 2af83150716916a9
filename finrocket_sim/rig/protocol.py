"""The finrocket protocol v1 (host <-> rig link): its constants, message types and counters.

The wire format is specified in ``finrocket_sim/rig/PROTOCOL.md`` (the normative
document).  Summary of a frame::

    offset  size  field
    0       1     start byte 0xA5
    1       1     protocol version (1)
    2       1     message type
    3       1     payload length N (bytes, 0..255)
    4       2     sequence number, uint16 little-endian
    6       N     payload (little-endian fields, see the message classes)
    6+N     2     CRC-16/CCITT-FALSE over bytes 1 .. 5+N (version..payload), LE

This module holds what every party to the link shares: the constants, the message
type, flag and status enums, the CRC, sequence-number arithmetic, the decoded
message dataclasses and the decoder's counters.  Turning messages into bytes and
back is the job of a codec (:mod:`finrocket_sim.rig.link.codec`).

Only the standard library is used; nothing here imports the simulator.
"""

from __future__ import annotations

import binascii
import enum
from dataclasses import dataclass, field

__all__ = [
    "START_BYTE",
    "PROTOCOL_VERSION",
    "WATCHDOG_S",
    "HEADER_SIZE",
    "CRC_SIZE",
    "MAX_PAYLOAD",
    "MAX_IDENT_LEN",
    "FIN_ANGLE_LIMIT_DEG",
    "SEQ_MODULUS",
    "MsgType",
    "CommandFlags",
    "TelemetryStatus",
    "AckStatus",
    "Command",
    "Telemetry",
    "Heartbeat",
    "Hello",
    "Ack",
    "Message",
    "Frame",
    "Rejected",
    "DecoderStats",
    "TELEMETRY_TIME_MAX_S",
    "ATTITUDE_RANGE_DEG",
    "ATTITUDE_MARGIN_DEG",
    "RATE_LIMIT_DEG_S",
    "telemetry_range_error",
    "crc16_ccitt_false",
    "seq_delta",
    "seq_is_newer",
]

START_BYTE = 0xA5
"""First byte of every frame."""

PROTOCOL_VERSION = 1
"""Protocol version implemented here (byte 1 of every frame)."""

WATCHDOG_S = 0.25
"""Rig-side command watchdog, seconds.

The firmware centres all four fins (0 deg, "neutral") when no *valid* COMMAND
frame has arrived for ``WATCHDOG_S`` seconds, and sets
:attr:`TelemetryStatus.WATCHDOG` in every TELEMETRY frame while it holds them
there.  HEARTBEAT frames do not feed the watchdog.  Hosts must therefore send
COMMAND at well above ``1 / WATCHDOG_S`` = 4 Hz (at least 50 Hz recommended).
"""

HEADER_SIZE = 6
"""Bytes before the payload: start, version, type, length, seq (2)."""

CRC_SIZE = 2
"""Bytes of CRC after the payload."""

MAX_PAYLOAD = 255
"""Largest payload a length byte can describe, bytes."""

MAX_IDENT_LEN = 64
"""Longest identification string in HELLO/ACK, bytes of printable ASCII."""

FIN_ANGLE_LIMIT_DEG = 90.0
"""|fin angle| above this (deg) makes a COMMAND invalid on the wire.

This is a sanity bound of the protocol, not the rig's mechanical limit; the
firmware clips valid commands to its own (smaller) limit and reports
:attr:`TelemetryStatus.SATURATED`.
"""

SEQ_MODULUS = 1 << 16
"""Sequence numbers are uint16: their arithmetic is modulo this."""

# The ranges a host accepts in a TELEMETRY frame (PROTOCOL.md section 4.2, "Ranges"); a
# frame with a value outside them is a rig fault, not data.
TELEMETRY_TIME_MAX_S = 1e9
"""Largest rig time [s]: about 32 years since boot, longer than any rig stays up; a
larger value is a corrupt clock, not a time."""

ATTITUDE_RANGE_DEG = ((-180.0, 180.0), (-90.0, 90.0), (-180.0, 180.0))
"""(low, high) of phi, theta, psi [deg]: the ranges of the Z-Y-X Euler angles
(PROTOCOL.md section 2.5)."""

ATTITUDE_MARGIN_DEG = 1.0
"""Allowance beyond each end of :data:`ATTITUDE_RANGE_DEG` [deg]: noise added after the
angle was computed (the emulator's ``rig`` configuration adds 0.05 deg rms to theta and
psi without wrapping them) may carry an angle a little past its end; 1 deg is 20 times
that, and a corrupt field lies far beyond it."""

RATE_LIMIT_DEG_S = 5000.0
"""Largest |body rate| [deg/s]: the rig log's range (``finrocket_sim.io.riglog``), 2.5
times the +-2000 deg/s at which the paper's IMU saturates (PROTOCOL.md section 2.5); an
unsaturated emulated rig (``ideal``) spins up to about 2200 deg/s in the paper's roll
step."""


class MsgType(enum.IntEnum):
    """Message type byte (offset 2)."""

    HELLO = 0x01
    """host -> rig: start of session, carries the host's protocol version."""
    ACK = 0x02
    """rig -> host: answer to HELLO (acknowledged seq, status, rig version)."""
    COMMAND = 0x10
    """host -> rig: four fin angles (deg) and command flags."""
    TELEMETRY = 0x20
    """rig -> host: rig time, IMU attitude and rates, measured fins, status."""
    HEARTBEAT = 0x30
    """either direction: link keep-alive with the sender's clock; no effect on fins."""


class CommandFlags(enum.IntFlag):
    """COMMAND flags (uint16).  Undefined bits must be sent as 0 and are ignored."""

    NONE = 0
    NEUTRAL = 0x0001
    """Centre all fins (0 deg) now; the four angles in the frame are ignored.
    A NEUTRAL command is still a valid command: it feeds the watchdog."""


class TelemetryStatus(enum.IntFlag):
    """TELEMETRY status flags (uint16).  Undefined bits are sent as 0."""

    NONE = 0
    WATCHDOG = 0x0001
    """Fins held neutral because no valid COMMAND for WATCHDOG_S (also from boot)."""
    NEUTRAL = 0x0002
    """Fins held neutral because the last COMMAND had CommandFlags.NEUTRAL."""
    SATURATED = 0x0004
    """At least one commanded angle was clipped to the rig's mechanical limit."""
    IMU_FAULT = 0x0008
    """IMU values in this frame are stale or invalid."""
    SERVO_FAULT = 0x0010
    """A servo reports a fault; measured fin angles may be wrong."""
    RX_ERROR = 0x0020
    """The rig discarded at least one bad incoming frame since the last TELEMETRY."""
    EMULATED = 0x0080
    """Sent by a software emulator, not a physical rig (logs become synthetic)."""


class AckStatus(enum.IntEnum):
    """ACK status byte."""

    OK = 0
    UNSUPPORTED_VERSION = 1
    REJECTED = 2


def crc16_ccitt_false(data: bytes, init: int = 0xFFFF) -> int:
    """CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF, no reflection, xorout 0).

    Args:
        data: Bytes to checksum.
        init: Initial register value (0xFFFF for CCITT-FALSE).

    Returns:
        The 16-bit CRC.  ``crc16_ccitt_false(b"123456789") == 0x29B1``.
    """
    return binascii.crc_hqx(data, init)


def seq_delta(prev: int, new: int) -> int:
    """Wrap-aware forward distance from sequence number ``prev`` to ``new``.

    Returns:
        ``(new - prev) mod 65536``: 1 for consecutive frames, ``k + 1`` when
        ``k`` frames were lost, 0 for a duplicate.  Values >= 32768 mean
        ``new`` is older than ``prev`` (reordered) or the sender restarted.
    """
    return (new - prev) % SEQ_MODULUS


def seq_is_newer(prev: int, new: int) -> bool:
    """True if ``new`` is after ``prev`` in uint16 serial-number arithmetic."""
    return 0 < seq_delta(prev, new) < SEQ_MODULUS // 2


# ---------------------------------------------------------------------------
# Messages


@dataclass(frozen=True)
class Command:
    """COMMAND payload (host -> rig).

    Attributes:
        fins_deg: Commanded angles of fins 1..4, deg (float32 on the wire),
            numbering and sign as the simulator's ``delta1..delta4``.
        flags: :class:`CommandFlags`.
    """

    fins_deg: tuple[float, float, float, float]
    flags: CommandFlags = CommandFlags.NONE


@dataclass(frozen=True)
class Telemetry:
    """TELEMETRY payload (rig -> host).

    Attributes:
        t_s: Rig time, s since rig boot (float64, monotonic).
        attitude_deg: IMU Euler angles (phi, theta, psi) = (roll, pitch, yaw), deg.
        rates_deg_s: IMU body rates (p, q, r), deg/s.
        fins_meas_deg: Measured angles of fins 1..4, deg (the commanded angle
            if the rig has no position feedback).
        status: :class:`TelemetryStatus` flags.
        cmd_seq: Sequence number of the last COMMAND the rig applied (uint16;
            0 before the first one); lets the host measure round-trip latency.
    """

    t_s: float
    attitude_deg: tuple[float, float, float]
    rates_deg_s: tuple[float, float, float]
    fins_meas_deg: tuple[float, float, float, float]
    status: TelemetryStatus = TelemetryStatus.NONE
    cmd_seq: int = 0


@dataclass(frozen=True)
class Heartbeat:
    """HEARTBEAT payload (either direction).

    Attributes:
        t_s: Sender's clock, s (float64).
    """

    t_s: float


@dataclass(frozen=True)
class Hello:
    """HELLO payload (host -> rig).

    Attributes:
        protocol_version: Highest protocol version the host speaks.
        ident: Host identification, printable ASCII, <= MAX_IDENT_LEN bytes.
    """

    protocol_version: int = PROTOCOL_VERSION
    ident: str = ""


@dataclass(frozen=True)
class Ack:
    """ACK payload (rig -> host).

    Attributes:
        acked_seq: Sequence number of the frame acknowledged (the HELLO).
        acked_type: Message type acknowledged (:attr:`MsgType.HELLO`).
        status: :class:`AckStatus`.
        protocol_version: Protocol version the rig will speak.
        ident: Rig/firmware identification, printable ASCII.
    """

    acked_seq: int
    acked_type: int = MsgType.HELLO
    status: AckStatus = AckStatus.OK
    protocol_version: int = PROTOCOL_VERSION
    ident: str = ""


Message = Command | Telemetry | Heartbeat | Hello | Ack


@dataclass(frozen=True)
class Frame:
    """One decoded, CRC-checked frame.

    Attributes:
        msg_type: :class:`MsgType` of the frame.
        seq: Sender's sequence number (uint16).
        message: The decoded payload.
        raw: The complete frame bytes as received (start byte .. CRC).
    """

    msg_type: MsgType
    seq: int
    message: Message
    raw: bytes = field(repr=False, default=b"")


@dataclass(frozen=True)
class Rejected:
    """A frame the decoder found and refused, in the place of the frame in the stream.

    Attributes:
        reason: The :class:`DecoderStats` counter it was counted in (``crc_failures``,
            ``bad_version``, ``bad_length``, ``bad_payload``, ``unknown_type`` or
            ``truncated``).
        msg_type: The message type byte of its header.
        version: The version byte of its header.
    """

    reason: str
    msg_type: int
    version: int


@dataclass
class DecoderStats:
    """Counters kept by a decoder.  All are cumulative since creation/reset.

    Attributes:
        frames: Valid frames delivered.
        crc_failures: v1 frames of a known type and correct length whose CRC
            did not match (the usual symptom of line noise).
        bad_version: CRC-valid frames with a protocol version other than ours.
        bad_length: CRC-valid v1 frames whose length is wrong for their type.
        bad_payload: CRC-valid v1 frames whose payload is invalid (non-finite
            float, |fin angle| > FIN_ANGLE_LIMIT_DEG, bad ident string).
        unknown_type: CRC-valid v1 frames of an undefined message type (skipped).
        truncated: Incomplete frames (v1 header of a known type and length)
            abandoned because a complete frame began inside them, i.e. the
            rest of the frame never came.  Other abandoned false starts are
            just garbage.
        garbage_bytes: Bytes discarded while searching for a start byte,
            including every byte of the bad/truncated frames above.
        missed_seq: Frames presumed lost: the sum of (gap - 1) over sequence
            number gaps between consecutive delivered frames.
    """

    frames: int = 0
    crc_failures: int = 0
    bad_version: int = 0
    bad_length: int = 0
    bad_payload: int = 0
    unknown_type: int = 0
    truncated: int = 0
    garbage_bytes: int = 0
    missed_seq: int = 0

    @property
    def bad_frames(self) -> int:
        """Frames that were recognised as frames but rejected (all bad_* + truncated)."""
        return (
            self.crc_failures
            + self.bad_version
            + self.bad_length
            + self.bad_payload
            + self.unknown_type
            + self.truncated
        )


def telemetry_range_error(tel: Telemetry) -> str | None:
    """What in a TELEMETRY is out of the ranges a host accepts (None: nothing).

    The ranges (PROTOCOL.md section 4.2): rig time 0 .. :data:`TELEMETRY_TIME_MAX_S`;
    attitude within :data:`ATTITUDE_RANGE_DEG` plus :data:`ATTITUDE_MARGIN_DEG`; body
    rates within +-:data:`RATE_LIMIT_DEG_S`; measured fins within
    +-:data:`FIN_ANGLE_LIMIT_DEG`. ``status`` and ``cmd_seq`` have no value out of range
    (reserved status bits are ignored).
    """
    if not 0.0 <= tel.t_s <= TELEMETRY_TIME_MAX_S:
        return f"rig time {tel.t_s:.6g} s (allowed 0 to {TELEMETRY_TIME_MAX_S:g} s)"
    for name, v, (lo, hi) in zip(("phi", "theta", "psi"), tel.attitude_deg,
                                 ATTITUDE_RANGE_DEG, strict=True):
        if not lo - ATTITUDE_MARGIN_DEG <= v <= hi + ATTITUDE_MARGIN_DEG:
            return f"{name} {v:.6g} deg (allowed {lo:g} to {hi:g} deg)"
    for name, v in zip(("p", "q", "r"), tel.rates_deg_s, strict=True):
        if not abs(v) <= RATE_LIMIT_DEG_S:
            return f"{name} {v:.6g} deg/s (allowed +-{RATE_LIMIT_DEG_S:g} deg/s)"
    for i, v in enumerate(tel.fins_meas_deg, start=1):
        if not abs(v) <= FIN_ANGLE_LIMIT_DEG:
            return f"measured fin {i} {v:.6g} deg (allowed +-{FIN_ANGLE_LIMIT_DEG:g} deg)"
    return None
