"""The finrocket protocol v1's payloads: each message's byte layout, encoded and decoded.

An encoder checks every field (finite values, angles within the protocol's limit,
integers that fit their field) and raises ValueError on a bad one; :func:`decode_payload`
returns None for a payload that breaks the same rules, so the frame decoder can skip it
(:mod:`finrocket_sim.rig.link.v1_framing`).  The header and CRC around a payload are the
framing's job; the layouts are those of PROTOCOL.md section 4.

Only the standard library is used; nothing here imports the simulator.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Sequence

from finrocket_sim.rig.protocol import (
    FIN_ANGLE_LIMIT_DEG,
    MAX_IDENT_LEN,
    Ack,
    AckStatus,
    Command,
    CommandFlags,
    Heartbeat,
    Hello,
    Message,
    MsgType,
    Telemetry,
    TelemetryStatus,
)

__all__ = [
    "PAYLOAD_LENGTHS",
    "ack_payload",
    "command_payload",
    "decode_payload",
    "heartbeat_payload",
    "hello_payload",
    "telemetry_payload",
]

# Payload layouts (little-endian, no padding).
_CMD = struct.Struct("<4fH")  # fins deg x4, flags -> 18 bytes
_TEL = struct.Struct("<d3f3f4fHH")  # t_s, att x3, rates x3, fins x4, status, cmd_seq -> 52
_HB = struct.Struct("<d")  # sender time s -> 8
_HELLO = struct.Struct("<B")  # protocol version (+ ident) -> 1..65
_ACK = struct.Struct("<HBBB")  # acked seq, acked type, status, version (+ ident) -> 5..69

PAYLOAD_LENGTHS: dict[int, tuple[int, int]] = {
    MsgType.COMMAND: (_CMD.size, _CMD.size),
    MsgType.TELEMETRY: (_TEL.size, _TEL.size),
    MsgType.HEARTBEAT: (_HB.size, _HB.size),
    MsgType.HELLO: (_HELLO.size, _HELLO.size + MAX_IDENT_LEN),
    MsgType.ACK: (_ACK.size, _ACK.size + MAX_IDENT_LEN),
}
"""The payload lengths allowed per known message type: (min, max) bytes."""


def _finite(values: Sequence[float]) -> bool:
    return all(math.isfinite(v) for v in values)


def _check_ident(ident: str) -> bytes:
    raw = ident.encode("utf-8")
    if len(raw) > MAX_IDENT_LEN or not all(0x20 <= b <= 0x7E for b in raw):
        raise ValueError(
            f"ident must be printable ASCII (0x20..0x7E) of at most {MAX_IDENT_LEN} bytes, "
            f"got {ident!r}"
        )
    return raw


def _decode_ident(raw: bytes) -> str | None:
    if not all(0x20 <= b <= 0x7E for b in raw):
        return None
    return raw.decode("ascii")


def _u8(name: str, value: int) -> int:
    value = int(value)
    if not 0 <= value <= 0xFF:
        raise ValueError(f"{name} must fit in uint8, got {value}")
    return value


def _u16(name: str, value: int) -> int:
    value = int(value)
    if not 0 <= value <= 0xFFFF:
        raise ValueError(f"{name} must fit in uint16, got {value}")
    return value


# ---------------------------------------------------------------------------
# Encoding
def command_payload(fins_deg: Sequence[float], flags: int = CommandFlags.NONE) -> bytes:
    """A COMMAND's payload: four fin angles [deg] and the :class:`CommandFlags` bits."""
    fins = tuple(float(v) for v in fins_deg)
    if len(fins) != 4:
        raise ValueError(f"need 4 fin angles, got {len(fins)}")
    if not _finite(fins) or any(abs(v) > FIN_ANGLE_LIMIT_DEG for v in fins):
        raise ValueError(
            f"fin angles must be finite and within +-{FIN_ANGLE_LIMIT_DEG} deg, got {fins}"
        )
    return _CMD.pack(*fins, _u16("flags", flags))


def telemetry_payload(telemetry: Telemetry) -> bytes:
    """A TELEMETRY's payload."""
    t = telemetry
    floats = (float(t.t_s), *map(float, t.attitude_deg), *map(float, t.rates_deg_s))
    floats += tuple(map(float, t.fins_meas_deg))
    if len(floats) != 11:
        raise ValueError("telemetry needs 3 attitude, 3 rate and 4 fin values")
    if not _finite(floats):
        raise ValueError(f"telemetry values must be finite, got {t!r}")
    try:
        return _TEL.pack(*floats, _u16("status", t.status), _u16("cmd_seq", t.cmd_seq))
    except OverflowError as exc:  # beyond float32 range (~3.4e38)
        raise ValueError(f"telemetry value out of float32 range: {t!r}") from exc


def heartbeat_payload(t_s: float) -> bytes:
    """A HEARTBEAT's payload: the sender's clock [s]."""
    if not math.isfinite(t_s):
        raise ValueError(f"heartbeat time must be finite, got {t_s!r}")
    return _HB.pack(float(t_s))


def hello_payload(ident: str, protocol_version: int) -> bytes:
    """A HELLO's payload: the protocol version and the sender's ident."""
    payload = _HELLO.pack(_u8("protocol_version", protocol_version))
    return payload + _check_ident(ident)


def ack_payload(
    acked_seq: int, acked_type: int, status: int, ident: str, protocol_version: int
) -> bytes:
    """An ACK's payload: what it acknowledges, its :class:`AckStatus`, version and ident."""
    payload = _ACK.pack(
        _u16("acked_seq", acked_seq),
        _u8("acked_type", acked_type),
        int(AckStatus(status)),  # ValueError if undefined
        _u8("protocol_version", protocol_version),
    )
    return payload + _check_ident(ident)


# ---------------------------------------------------------------------------
# Decoding
def decode_payload(msg_type: int, payload: bytes) -> Message | None:
    """Payload -> message, or None if the payload is invalid.

    ``payload`` has a length :data:`PAYLOAD_LENGTHS` allows for ``msg_type`` (the
    framing checks that first).
    """
    if msg_type == MsgType.COMMAND:
        *fins, flags = _CMD.unpack(payload)
        if not _finite(fins) or any(abs(v) > FIN_ANGLE_LIMIT_DEG for v in fins):
            return None
        return Command(tuple(fins), CommandFlags(flags))
    if msg_type == MsgType.TELEMETRY:
        v = _TEL.unpack(payload)
        if not _finite(v[:11]):
            return None
        return Telemetry(
            t_s=v[0],
            attitude_deg=tuple(v[1:4]),
            rates_deg_s=tuple(v[4:7]),
            fins_meas_deg=tuple(v[7:11]),
            status=TelemetryStatus(v[11]),
            cmd_seq=v[12],
        )
    if msg_type == MsgType.HEARTBEAT:
        (t_s,) = _HB.unpack(payload)
        return Heartbeat(t_s) if math.isfinite(t_s) else None
    if msg_type == MsgType.HELLO:
        (version,) = _HELLO.unpack_from(payload)
        ident = _decode_ident(payload[_HELLO.size :])
        return None if ident is None else Hello(version, ident)
    if msg_type == MsgType.ACK:
        acked_seq, acked_type, status, version = _ACK.unpack_from(payload)
        ident = _decode_ident(payload[_ACK.size :])
        if ident is None:
            return None
        try:
            status = AckStatus(status)
        except ValueError:
            return None
        return Ack(acked_seq, acked_type, status, version, ident)
    return None  # pragma: no cover - callers check the type first
