"""The finrocket protocol v1's framing: header and CRC around a payload, and the stream
decoder that finds the frames in received bytes.

:func:`encode_frame` builds a frame (PROTOCOL.md section 3); :class:`FrameDecoder` takes a
byte stream in pieces of any size and returns the complete frames, skipping and counting
what is not one (section 7, the receiver rules).  What a payload holds is
:mod:`finrocket_sim.rig.link.v1_messages`.

Only the standard library is used; nothing here imports the simulator.
"""

from __future__ import annotations

import operator
import struct

from finrocket_sim.rig.link.v1_messages import PAYLOAD_LENGTHS, decode_payload
from finrocket_sim.rig.protocol import (
    CRC_SIZE,
    HEADER_SIZE,
    MAX_PAYLOAD,
    PROTOCOL_VERSION,
    SEQ_MODULUS,
    START_BYTE,
    DecoderStats,
    Frame,
    MsgType,
    Rejected,
    crc16_ccitt_false,
    seq_delta,
)

__all__ = ["FrameDecoder", "encode_frame"]

_HDR = struct.Struct("<BBBBH")  # start, version, type, length, seq -> 6
_CRC = struct.Struct("<H")


def encode_frame(
    msg_type: int, seq: int, payload: bytes, version: int = PROTOCOL_VERSION
) -> bytes:
    """The complete frame of a payload: header, payload, CRC.

    Raises:
        ValueError: A negative ``seq`` (it is taken modulo 65536) or a payload longer
            than ``MAX_PAYLOAD``.
    """
    seq = operator.index(seq)
    if seq < 0:
        raise ValueError(f"seq must be a non-negative integer, got {seq!r}")
    if len(payload) > MAX_PAYLOAD:
        raise ValueError(f"payload of {len(payload)} bytes exceeds {MAX_PAYLOAD}")
    body = _HDR.pack(START_BYTE, version, int(msg_type), len(payload), seq % SEQ_MODULUS)
    body += payload
    return body + _CRC.pack(crc16_ccitt_false(body[1:]))


# The verdicts on a candidate frame (FrameDecoder._try)
_NEED = 0  # candidate at pos is incomplete
_BAD = 1  # not a frame at pos: discard the start byte
_SKIP = 2  # a CRC-valid frame that must be skipped whole (counted)
_OK = 3  # a valid frame


class FrameDecoder:
    """The incremental decoder of a v1 byte stream.

    Rules (also in PROTOCOL.md, section 7 "Receiver rules"):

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

    def __init__(self) -> None:
        self._buf = bytearray()
        self._stats = DecoderStats()
        self._last_seq: int | None = None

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
    def _plausible(buf: bytearray, pos: int) -> bool:
        """True if the 4 header bytes at ``pos`` are v1, a known type and a
        length allowed for it (so a failure there is a damaged frame, not noise)."""
        if len(buf) - pos < 4 or buf[pos + 1] != PROTOCOL_VERSION:
            return False
        lim = PAYLOAD_LENGTHS.get(buf[pos + 2])
        return lim is not None and lim[0] <= buf[pos + 3] <= lim[1]

    def _try(
        self, buf: bytearray, pos: int, count: bool = True
    ) -> tuple[int, int, Frame | str | None]:
        """Examine the candidate frame starting at ``buf[pos] == START_BYTE``.

        ``count=False`` leaves the counters untouched (look-ahead).

        Returns:
            (verdict, end, item): verdict is _NEED, _BAD, _SKIP or _OK; for
            _SKIP/_OK ``end`` is the index just past the frame. ``item`` is the
            frame (_OK), or the name of the counter that counted the candidate
            (_SKIP, and _BAD when it counted a CRC failure), else None.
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
                return _BAD, 0, "crc_failures"
            return _BAD, 0, None
        # From here on the CRC is valid: this is certainly a frame.
        if version != PROTOCOL_VERSION:
            reason = "bad_version"
        elif msg_type not in PAYLOAD_LENGTHS:
            reason = "unknown_type"
        elif not known_ok:
            reason = "bad_length"
        else:
            payload = bytes(buf[pos + HEADER_SIZE : end - CRC_SIZE])
            message = decode_payload(msg_type, payload)
            if message is not None:
                (seq,) = struct.unpack_from("<H", buf, pos + 4)
                return _OK, end, Frame(MsgType(msg_type), seq, message, bytes(buf[pos:end]))
            reason = "bad_payload"
        if count:
            setattr(self._stats, reason, getattr(self._stats, reason) + 1)
        return _SKIP, end, reason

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
        return [item for item in self._feed(data) if isinstance(item, Frame)]

    def feed_with_rejects(self, data: bytes) -> list[Frame | Rejected]:
        """Like :meth:`feed`, with a :class:`Rejected` in the place of each frame it
        refused (each one counted in :attr:`stats`), in the order of the bytes."""
        return self._feed(data)

    def _feed(self, data: bytes) -> list[Frame | Rejected]:
        buf = self._buf
        buf += data
        out: list[Frame | Rejected] = []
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
            verdict, end, item = self._try(buf, pos)
            if verdict == _OK:
                assert isinstance(item, Frame)
                if self._last_seq is not None:
                    gap = seq_delta(self._last_seq, item.seq)
                    if 1 < gap < SEQ_MODULUS // 2:
                        st.missed_seq += gap - 1
                self._last_seq = item.seq
                st.frames += 1
                out.append(item)
                pos = end
            elif verdict == _SKIP:
                out.append(Rejected(str(item), buf[pos + 2], buf[pos + 1]))
                st.garbage_bytes += end - pos
                pos = end
            elif verdict == _BAD:
                if item is not None:
                    out.append(Rejected(str(item), buf[pos + 2], buf[pos + 1]))
                st.garbage_bytes += 1
                pos += 1
            else:  # _NEED
                k = self._complete_frame_after(buf, pos)
                if k < 0:
                    break  # wait for more bytes
                if self._plausible(buf, pos):
                    st.truncated += 1
                    out.append(Rejected("truncated", buf[pos + 2], buf[pos + 1]))
                st.garbage_bytes += k - pos
                pos = k
        del buf[:pos]
        return out
