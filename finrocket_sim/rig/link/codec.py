"""Codecs of the host <-> rig link: messages to bytes and a byte stream back to frames.

The codec is a replaceable part: :class:`Codec` is the small interface the rig
adapter uses (encode a COMMAND/TELEMETRY, incrementally decode a byte stream),
and :class:`~finrocket_sim.rig.link.finrocket_v1.FinrocketCodecV1` is the reference
implementation of the finrocket protocol v1 (``finrocket_sim/rig/PROTOCOL.md``; its
message types and constants are in :mod:`finrocket_sim.rig.protocol`).  A user whose
firmware already speaks another framing writes a :class:`Codec` subclass for it and
passes it by ``module:Class`` name (see :func:`load_codec`).

Only the standard library is used; nothing here imports the simulator.
"""

from __future__ import annotations

import abc
import importlib
from collections.abc import Sequence

from finrocket_sim.rig.protocol import (
    PROTOCOL_VERSION,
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
    Rejected,
    Telemetry,
)

__all__ = ["Codec", "load_codec"]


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

    def feed_with_rejects(self, data: bytes) -> list[Frame | Rejected]:
        """Like :meth:`feed`, with a :class:`Rejected` in the place of each frame the
        decoder refused, in the order of the bytes (a host counts its bad frames in a
        window of frames: the answer must depend on the bytes, not on how they were
        split into reads).

        This default cannot tell where in ``data`` the refused frames lay nor why: it
        puts one ``Rejected("unknown", 0, 0)`` per rise of ``stats.bad_frames`` before
        the frames. A codec that knows overrides it (the reference codec does).
        """
        before = self.stats.bad_frames
        frames = self.feed(data)
        return [Rejected("unknown", 0, 0)] * (self.stats.bad_frames - before) + frames

    @property
    @abc.abstractmethod
    def stats(self) -> DecoderStats:
        """Decoder counters."""

    def reset(self) -> None:  # noqa: B027 - optional hook, default is a no-op
        """Drop any buffered partial frame (e.g. after reopening the link)."""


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
    from finrocket_sim.rig.link.finrocket_v1 import FinrocketCodecV1  # it builds on Codec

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
