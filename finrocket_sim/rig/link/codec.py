"""Codecs of the host <-> rig link: messages to bytes and a byte stream back to frames.

The codec is a replaceable part: :class:`Codec` is the small interface the rig
adapter uses (encode a COMMAND/TELEMETRY, incrementally decode a byte stream),
and :class:`FinrocketCodecV1` is the reference implementation of the finrocket
protocol v1 (``finrocket_sim/rig/PROTOCOL.md``; its message types and constants
are in :mod:`finrocket_sim.rig.protocol`).  A user whose firmware already speaks
another framing writes a :class:`Codec` subclass for it and passes it by
``module:Class`` name (see :func:`load_codec`).

Only the standard library is used; nothing here imports the simulator.
"""

from __future__ import annotations

import abc
import importlib
import math
import operator
import struct
from collections.abc import Sequence

from finrocket_sim.rig.protocol import (
    CRC_SIZE,
    FIN_ANGLE_LIMIT_DEG,
    HEADER_SIZE,
    MAX_IDENT_LEN,
    MAX_PAYLOAD,
    PROTOCOL_VERSION,
    SEQ_MODULUS,
    START_BYTE,
    Ack,
    AckStatus,
    Command,
    CommandFlags,
    DecoderStats,
    Frame,
    Heartbeat,
    Hello,
    Message,
    MsgType,
    Telemetry,
    TelemetryStatus,
    crc16_ccitt_false,
    seq_delta,
)

__all__ = ["Codec", "FinrocketCodecV1", "load_codec"]


# Payload layouts (little-endian, no padding).
_CMD = struct.Struct("<4fH")  # fins deg x4, flags -> 18 bytes
_TEL = struct.Struct("<d3f3f4fHH")  # t_s, att x3, rates x3, fins x4, status, cmd_seq -> 52
_HB = struct.Struct("<d")  # sender time s -> 8
_HELLO = struct.Struct("<B")  # protocol version (+ ident) -> 1..65
_ACK = struct.Struct("<HBBB")  # acked seq, acked type, status, version (+ ident) -> 5..69
_HDR = struct.Struct("<BBBBH")  # start, version, type, length, seq -> 6
_CRC = struct.Struct("<H")

# Allowed payload lengths per known type: (min, max).
_LENGTHS: dict[int, tuple[int, int]] = {
    MsgType.COMMAND: (_CMD.size, _CMD.size),
    MsgType.TELEMETRY: (_TEL.size, _TEL.size),
    MsgType.HEARTBEAT: (_HB.size, _HB.size),
    MsgType.HELLO: (_HELLO.size, _HELLO.size + MAX_IDENT_LEN),
    MsgType.ACK: (_ACK.size, _ACK.size + MAX_IDENT_LEN),
}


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


# ---------------------------------------------------------------------------
# Codec interface
class Codec(abc.ABC):
    """Replaceable framing codec: message encoders plus an incremental decoder.

    Implementations are stateful (the decoder buffers partial frames); use one
    instance per link direction you decode.  ``encode_*`` methods are pure.

    Required: :meth:`encode_command`, :meth:`encode_telemetry`, :meth:`feed`,
    :attr:`stats`.  HEARTBEAT, HELLO and ACK are optional (the defaults raise
    ``NotImplementedError``); a host should then skip the handshake.
    """

    name: str = "custom"
    """Short name for logs and the CLI."""

    @abc.abstractmethod
    def encode_command(
        self, seq: int, fins_deg: Sequence[float], flags: int = CommandFlags.NONE
    ) -> bytes:
        """Encode a COMMAND.

        Args:
            seq: Sender sequence number; taken modulo 65536.
            fins_deg: Four fin angles, deg.
            flags: :class:`CommandFlags` bits.

        Returns:
            The complete frame.

        Raises:
            ValueError: On a non-finite or out-of-range angle or a bad flag value.
        """

    @abc.abstractmethod
    def encode_telemetry(self, seq: int, telemetry: Telemetry) -> bytes:
        """Encode a TELEMETRY frame (used by emulators and tests).

        Raises:
            ValueError: On a non-finite value or an out-of-range field.
        """

    def encode_heartbeat(self, seq: int, t_s: float) -> bytes:
        """Encode a HEARTBEAT carrying the sender's clock ``t_s`` (s)."""
        raise NotImplementedError(f"codec {self.name!r} has no HEARTBEAT")

    def encode_hello(
        self, seq: int, ident: str = "", protocol_version: int = PROTOCOL_VERSION
    ) -> bytes:
        """Encode a HELLO."""
        raise NotImplementedError(f"codec {self.name!r} has no HELLO")

    def encode_ack(
        self,
        seq: int,
        acked_seq: int,
        acked_type: int = MsgType.HELLO,
        status: int = AckStatus.OK,
        ident: str = "",
        protocol_version: int = PROTOCOL_VERSION,
    ) -> bytes:
        """Encode an ACK."""
        raise NotImplementedError(f"codec {self.name!r} has no ACK")

    def encode(self, seq: int, message: Message) -> bytes:
        """Encode any message object by dispatching on its type."""
        if isinstance(message, Command):
            return self.encode_command(seq, message.fins_deg, message.flags)
        if isinstance(message, Telemetry):
            return self.encode_telemetry(seq, message)
        if isinstance(message, Heartbeat):
            return self.encode_heartbeat(seq, message.t_s)
        if isinstance(message, Hello):
            return self.encode_hello(seq, message.ident, message.protocol_version)
        if isinstance(message, Ack):
            return self.encode_ack(
                seq,
                message.acked_seq,
                message.acked_type,
                message.status,
                message.ident,
                message.protocol_version,
            )
        raise TypeError(f"not a protocol message: {message!r}")

    @abc.abstractmethod
    def feed(self, data: bytes) -> list[Frame]:
        """Add received bytes and return the frames completed by them, in order.

        Must never raise on any input: garbage is skipped and counted in
        :attr:`stats`; partial frames are kept until the rest arrives.
        """

    @property
    @abc.abstractmethod
    def stats(self) -> DecoderStats:
        """Decoder counters."""

    def reset(self) -> None:  # noqa: B027 - optional hook, default is a no-op
        """Drop any buffered partial frame (e.g. after reopening the link)."""


# ---------------------------------------------------------------------------
# Reference implementation
_NEED = 0  # candidate at pos is incomplete
_BAD = 1  # not a frame at pos: discard the start byte
_SKIP = 2  # a CRC-valid frame that must be skipped whole (counted)
_OK = 3  # a valid frame


class FinrocketCodecV1(Codec):
    """The finrocket protocol v1 (see PROTOCOL.md).

    Decoder rules (also in PROTOCOL.md, section "Receiver rules"):

    * Bytes before a start byte are garbage.
    * A candidate frame is accepted only if its CRC is valid; otherwise only the
      start byte is dropped and the search restarts at the next byte, so a
      frame hiding behind a false start byte is never lost.
    * A candidate whose declared length is not yet complete is kept, unless a
      complete CRC-valid frame starts later in the buffer: then the candidate
      was a false start or a truncated frame and is abandoned.  Garbage that
      looks like a long frame header therefore never delays real frames.
    * A CRC-valid frame with the wrong version/length/type/payload is skipped
      whole and counted.

    Memory is bounded: at most one incomplete frame (<= 263 bytes) is kept.
    """

    name = "finrocket-v1"

    def __init__(self) -> None:
        self._buf = bytearray()
        self._stats = DecoderStats()
        self._last_seq: int | None = None

    # -- encoding -----------------------------------------------------------

    @staticmethod
    def _frame(msg_type: int, seq: int, payload: bytes, version: int = PROTOCOL_VERSION) -> bytes:
        seq = operator.index(seq)
        if seq < 0:
            raise ValueError(f"seq must be a non-negative integer, got {seq!r}")
        if len(payload) > MAX_PAYLOAD:
            raise ValueError(f"payload of {len(payload)} bytes exceeds {MAX_PAYLOAD}")
        body = _HDR.pack(START_BYTE, version, int(msg_type), len(payload), seq % SEQ_MODULUS)
        body += payload
        return body + _CRC.pack(crc16_ccitt_false(body[1:]))

    @staticmethod
    def _u8(name: str, value: int) -> int:
        value = int(value)
        if not 0 <= value <= 0xFF:
            raise ValueError(f"{name} must fit in uint8, got {value}")
        return value

    @staticmethod
    def _u16(name: str, value: int) -> int:
        value = int(value)
        if not 0 <= value <= 0xFFFF:
            raise ValueError(f"{name} must fit in uint16, got {value}")
        return value

    def encode_command(
        self, seq: int, fins_deg: Sequence[float], flags: int = CommandFlags.NONE
    ) -> bytes:
        fins = tuple(float(v) for v in fins_deg)
        if len(fins) != 4:
            raise ValueError(f"need 4 fin angles, got {len(fins)}")
        if not _finite(fins) or any(abs(v) > FIN_ANGLE_LIMIT_DEG for v in fins):
            raise ValueError(
                f"fin angles must be finite and within +-{FIN_ANGLE_LIMIT_DEG} deg, got {fins}"
            )
        payload = _CMD.pack(*fins, self._u16("flags", flags))
        return self._frame(MsgType.COMMAND, seq, payload)

    def encode_telemetry(self, seq: int, telemetry: Telemetry) -> bytes:
        t = telemetry
        floats = (float(t.t_s), *map(float, t.attitude_deg), *map(float, t.rates_deg_s))
        floats += tuple(map(float, t.fins_meas_deg))
        if len(floats) != 11:
            raise ValueError("telemetry needs 3 attitude, 3 rate and 4 fin values")
        if not _finite(floats):
            raise ValueError(f"telemetry values must be finite, got {t!r}")
        try:
            payload = _TEL.pack(
                *floats, self._u16("status", t.status), self._u16("cmd_seq", t.cmd_seq)
            )
        except OverflowError as exc:  # beyond float32 range (~3.4e38)
            raise ValueError(f"telemetry value out of float32 range: {t!r}") from exc
        return self._frame(MsgType.TELEMETRY, seq, payload)

    def encode_heartbeat(self, seq: int, t_s: float) -> bytes:
        if not math.isfinite(t_s):
            raise ValueError(f"heartbeat time must be finite, got {t_s!r}")
        return self._frame(MsgType.HEARTBEAT, seq, _HB.pack(float(t_s)))

    def encode_hello(
        self, seq: int, ident: str = "", protocol_version: int = PROTOCOL_VERSION
    ) -> bytes:
        payload = _HELLO.pack(self._u8("protocol_version", protocol_version))
        payload += _check_ident(ident)
        return self._frame(MsgType.HELLO, seq, payload)

    def encode_ack(
        self,
        seq: int,
        acked_seq: int,
        acked_type: int = MsgType.HELLO,
        status: int = AckStatus.OK,
        ident: str = "",
        protocol_version: int = PROTOCOL_VERSION,
    ) -> bytes:
        payload = _ACK.pack(
            self._u16("acked_seq", acked_seq),
            self._u8("acked_type", acked_type),
            int(AckStatus(status)),  # ValueError if undefined
            self._u8("protocol_version", protocol_version),
        )
        return self._frame(MsgType.ACK, seq, payload + _check_ident(ident))

    # -- decoding -----------------------------------------------------------

    @property
    def stats(self) -> DecoderStats:
        return self._stats

    @property
    def pending_bytes(self) -> int:
        """Bytes buffered waiting for the rest of a frame."""
        return len(self._buf)

    def reset(self) -> None:
        """Drop the buffered partial frame (counted as garbage) and the seq history."""
        self._stats.garbage_bytes += len(self._buf)
        self._buf.clear()
        self._last_seq = None

    @staticmethod
    def _decode_payload(msg_type: int, payload: bytes) -> Message | None:
        """Payload -> message, or None if the payload is invalid."""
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

    @staticmethod
    def _plausible(buf: bytearray, pos: int) -> bool:
        """True if the 4 header bytes at ``pos`` are v1, a known type and a
        length allowed for it (so a failure there is a damaged frame, not noise)."""
        if len(buf) - pos < 4 or buf[pos + 1] != PROTOCOL_VERSION:
            return False
        lim = _LENGTHS.get(buf[pos + 2])
        return lim is not None and lim[0] <= buf[pos + 3] <= lim[1]

    def _try(self, buf: bytearray, pos: int, count: bool = True) -> tuple[int, int, Frame | None]:
        """Examine the candidate frame starting at ``buf[pos] == START_BYTE``.

        ``count=False`` leaves the counters untouched (look-ahead).

        Returns:
            (verdict, end, frame): verdict is _NEED, _BAD, _SKIP or _OK; for
            _SKIP/_OK ``end`` is the index just past the frame.
        """
        n = len(buf)
        if n - pos < HEADER_SIZE:
            return _NEED, 0, None
        length = buf[pos + 3]
        end = pos + HEADER_SIZE + length + CRC_SIZE
        version, msg_type = buf[pos + 1], buf[pos + 2]
        known_ok = self._plausible(buf, pos)
        if end > n:
            return _NEED, 0, None
        (crc,) = _CRC.unpack_from(buf, end - CRC_SIZE)
        if crc16_ccitt_false(bytes(buf[pos + 1 : end - CRC_SIZE])) != crc:
            if known_ok and count:
                self._stats.crc_failures += 1
            return _BAD, 0, None
        # From here on the CRC is valid: this is certainly a frame.
        st = self._stats if count else DecoderStats()
        if version != PROTOCOL_VERSION:
            st.bad_version += 1
            return _SKIP, end, None
        if msg_type not in _LENGTHS:
            st.unknown_type += 1
            return _SKIP, end, None
        if not known_ok:
            st.bad_length += 1
            return _SKIP, end, None
        payload = bytes(buf[pos + HEADER_SIZE : end - CRC_SIZE])
        message = self._decode_payload(msg_type, payload)
        if message is None:
            st.bad_payload += 1
            return _SKIP, end, None
        (seq,) = struct.unpack_from("<H", buf, pos + 4)
        return _OK, end, Frame(MsgType(msg_type), seq, message, bytes(buf[pos:end]))

    def _complete_frame_after(self, buf: bytearray, pos: int) -> int:
        """Index of the first start byte after ``pos`` that begins a complete
        CRC-valid frame, or -1.  Does not touch the counters."""
        k = buf.find(START_BYTE, pos + 1)
        while k >= 0:
            verdict, _, _ = self._try(buf, k, count=False)
            if verdict in (_OK, _SKIP):
                return k
            k = buf.find(START_BYTE, k + 1)
        return -1

    def feed(self, data: bytes) -> list[Frame]:
        """Add received bytes; return the frames they complete (never raises)."""
        buf = self._buf
        buf += data
        out: list[Frame] = []
        st = self._stats
        pos = 0
        while True:
            i = buf.find(START_BYTE, pos)
            if i < 0:
                st.garbage_bytes += len(buf) - pos
                pos = len(buf)
                break
            st.garbage_bytes += i - pos
            pos = i
            verdict, end, frame = self._try(buf, pos)
            if verdict == _OK:
                assert frame is not None
                if self._last_seq is not None:
                    gap = seq_delta(self._last_seq, frame.seq)
                    if 1 < gap < SEQ_MODULUS // 2:
                        st.missed_seq += gap - 1
                self._last_seq = frame.seq
                st.frames += 1
                out.append(frame)
                pos = end
            elif verdict == _SKIP:
                st.garbage_bytes += end - pos
                pos = end
            elif verdict == _BAD:
                st.garbage_bytes += 1
                pos += 1
            else:  # _NEED
                k = self._complete_frame_after(buf, pos)
                if k < 0:
                    break  # wait for more bytes
                if self._plausible(buf, pos):
                    st.truncated += 1
                st.garbage_bytes += k - pos
                pos = k
        del buf[:pos]
        return out


def load_codec(spec: str = "finrocket-v1") -> Codec:
    """Instantiate a codec by name.

    Args:
        spec: ``"finrocket-v1"`` for :class:`FinrocketCodecV1`, or
            ``"package.module:ClassName"`` naming a :class:`Codec` subclass
            with a no-argument constructor (a user's own firmware framing).

    Returns:
        A fresh codec instance.

    Raises:
        ValueError: If the spec is malformed or does not name a Codec.
    """
    if spec in ("finrocket-v1", "v1", FinrocketCodecV1.name):
        return FinrocketCodecV1()
    module_name, sep, attr = spec.partition(":")
    if not sep or not module_name or not attr:
        raise ValueError(f"codec spec must be 'finrocket-v1' or 'module:Class', got {spec!r}")
    try:
        cls = getattr(importlib.import_module(module_name), attr)
    except (ImportError, AttributeError) as exc:
        raise ValueError(f"cannot load codec {spec!r}: {exc}") from exc
    if not (isinstance(cls, type) and issubclass(cls, Codec)):
        raise ValueError(f"{spec!r} is not a Codec subclass")
    return cls()
