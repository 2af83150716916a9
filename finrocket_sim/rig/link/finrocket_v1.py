"""The reference codec: the finrocket protocol v1 (PROTOCOL.md) behind the Codec interface.

:class:`FinrocketCodecV1` puts the payloads of :mod:`finrocket_sim.rig.link.v1_messages`
into the frames of :mod:`finrocket_sim.rig.link.v1_framing`, and decodes a received byte
stream with the latter's :class:`~finrocket_sim.rig.link.v1_framing.FrameDecoder`.

Only the standard library is used; nothing here imports the simulator.
"""

from __future__ import annotations

from collections.abc import Sequence

from finrocket_sim.rig.link.codec import Codec
from finrocket_sim.rig.link.v1_framing import FrameDecoder, encode_frame
from finrocket_sim.rig.link.v1_messages import (
    ack_payload,
    command_payload,
    heartbeat_payload,
    hello_payload,
    telemetry_payload,
)
from finrocket_sim.rig.protocol import (
    PROTOCOL_VERSION,
    AckStatus,
    CommandFlags,
    DecoderStats,
    Frame,
    MsgType,
    Rejected,
    Telemetry,
)

__all__ = ["FinrocketCodecV1"]


class FinrocketCodecV1(Codec):
    """The finrocket protocol v1 (see PROTOCOL.md).

    The decoder follows the receiver rules of PROTOCOL.md section 7
    (:class:`~finrocket_sim.rig.link.v1_framing.FrameDecoder`): garbage is skipped and
    counted, a frame hiding behind a false start byte is never lost, and at most one
    incomplete frame (<= 263 bytes) is kept.
    """

    name = "finrocket-v1"

    def __init__(self) -> None:
        self._decoder = FrameDecoder()

    # -- encoding -----------------------------------------------------------

    def encode_command(
        self, seq: int, fins_deg: Sequence[float], flags: int = CommandFlags.NONE
    ) -> bytes:
        return encode_frame(MsgType.COMMAND, seq, command_payload(fins_deg, flags))

    def encode_telemetry(self, seq: int, telemetry: Telemetry) -> bytes:
        return encode_frame(MsgType.TELEMETRY, seq, telemetry_payload(telemetry))

    def encode_heartbeat(self, seq: int, t_s: float) -> bytes:
        return encode_frame(MsgType.HEARTBEAT, seq, heartbeat_payload(t_s))

    def encode_hello(
        self, seq: int, ident: str = "", protocol_version: int = PROTOCOL_VERSION
    ) -> bytes:
        return encode_frame(MsgType.HELLO, seq, hello_payload(ident, protocol_version))

    def encode_ack(
        self,
        seq: int,
        acked_seq: int,
        acked_type: int = MsgType.HELLO,
        status: int = AckStatus.OK,
        ident: str = "",
        protocol_version: int = PROTOCOL_VERSION,
    ) -> bytes:
        payload = ack_payload(acked_seq, acked_type, status, ident, protocol_version)
        return encode_frame(MsgType.ACK, seq, payload)

    # -- decoding -----------------------------------------------------------

    @property
    def stats(self) -> DecoderStats:
        return self._decoder.stats

    @property
    def pending_bytes(self) -> int:
        """Bytes buffered waiting for the rest of a frame."""
        return self._decoder.pending_bytes

    def reset(self) -> None:
        """Drop the buffered partial frame (counted as garbage) and the seq history."""
        self._decoder.reset()

    def feed(self, data: bytes) -> list[Frame]:
        """Add received bytes; return the frames they complete (never raises)."""
        return self._decoder.feed(data)

    def feed_with_rejects(self, data: bytes) -> list[Frame | Rejected]:
        """Like :meth:`feed`, with a :class:`Rejected` in the place of each refused frame."""
        return self._decoder.feed_with_rejects(data)
