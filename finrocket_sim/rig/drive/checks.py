"""What the host checks in the rig's frames during a run, beyond their CRC (PROTOCOL.md
section 5.1): a line that corrupts frames, and a rig clock that does not move on; and how a
rejected frame is named in a message (`rejected_label`).

- :class:`BadFrameWindow` counts the rejected frames among the last frames the decoder
  delimited, accepted or rejected, in the order of the bytes: the same bytes give the
  same answer however the link split them into reads.
- :class:`RigClock` judges each TELEMETRY by its rig time against the newest one taken:
  newer is fresh; the same time is a repeat (a frozen frame: not fresh, so it does not
  feed the stalled-IMU timer); older is a fault (the clock went back, or a frame received
  before came again: a replay), except over UDP, where a datagram overtaken on the way
  arrives a little late and is only dropped.

The telemetry ranges and the rig's own fault flags are checked by the link
(:class:`~finrocket_sim.rig.drive.host_link.HostLink`), which ends the run on any of these.
"""

from __future__ import annotations

from collections import Counter, deque

import numpy as np

from finrocket_sim.rig.protocol import SEQ_MODULUS, MsgType, Rejected, seq_is_newer

__all__ = ["BAD_WINDOW_FRAMES_PER_LIMIT", "FORWARD_JUMP_S", "LATE_WINDOW_S", "REJECT_REASONS",
           "BadFrameWindow", "RigClock", "fmt_s", "rejected_label"]

#: the bad-frame window holds this many frames per allowed bad frame: with the default
#: --max-bad-frames 10 a run ends when 10 of the last 100 frames were rejected, a 10 %
#: frame error rate (0.5 s of telemetry at 200 Hz). A working serial line loses far fewer
#: (a bit error rate of 1e-6 spoils about 1 in 2000 60-byte frames); a burst of 10 bad
#: frames in a row still ends the run at the 10th.
BAD_WINDOW_FRAMES_PER_LIMIT = 10

#: rig time may run ahead of the host's clock between two consecutive fresh frames by
#: at most this [s]: the difference is the first frame's link delay minus the second's,
#: milliseconds on a working link; a clock that jumps forward by more is broken
FORWARD_JUMP_S = 1.0

#: over UDP a frame older than the newest (sequence number and rig time), never seen
#: before and at most this much older [s] is a datagram the network delivered out of
#: order: dropped, not a fault. Overtaken datagrams are a few ms late on a LAN; 0.1 s is
#: 20 frames at 200 Hz
LATE_WINDOW_S = 0.1

FRESH, REPEAT, LATE, FAULT = "fresh", "repeat", "late", "fault"


def fmt_s(t: float) -> str:
    """A rig time for a message: to the microsecond, without trailing zeros."""
    return f"{t:.6f}".rstrip("0").rstrip(".")


class BadFrameWindow:
    """Rejected frames among the last ``size`` frames (accepted or rejected)."""

    def __init__(self, size: int) -> None:
        # per frame: None (accepted) or the counter its rejection went to
        self._ring: deque[str | None] = deque(maxlen=size)
        self.bad = 0

    @property
    def size(self) -> int:
        return self._ring.maxlen or 0

    def __len__(self) -> int:
        return len(self._ring)

    def push(self, rejected: str | None) -> int:
        """One more frame (None: accepted, else why it was rejected); returns the rejected
        ones in the window now."""
        if len(self._ring) == self._ring.maxlen:
            self.bad -= self._ring[0] is not None
        self._ring.append(rejected)
        self.bad += rejected is not None
        return self.bad

    def reasons(self) -> Counter[str]:
        """Why the frames in the window were rejected: counter name -> frames."""
        return Counter(r for r in self._ring if r is not None)

    def clear(self) -> None:
        self._ring.clear()
        self.bad = 0


class RigClock:
    """The rig times of the TELEMETRY frames taken in a run, and the judge of the next one.

    Args:
        datagrams: The link is UDP (late datagrams are dropped, not a fault).

    Attributes:
        t_first: Rig time of the run's first frame [s] (None before it).
        t_last: Rig time of the newest frame taken [s].
        frames: Frames taken (fresh) in the run.
    """

    def __init__(self, datagrams: bool) -> None:
        self.datagrams = datagrams
        # rig time of the last frame received with each sequence number (NaN: none)
        self._t_of_seq = np.full(SEQ_MODULUS, np.nan)
        self.t_first: float | None = None
        self.t_last: float | None = None
        self._seq_last = 0
        self._rx_last = 0.0
        self.frames = 0

    def saw(self, seq: int, t_s: float) -> None:
        """A frame received before the run (its time is no reference; a copy of it later
        is still a replay)."""
        self._t_of_seq[seq] = t_s

    def start(self) -> None:
        """The run starts: its first frame is the reference, whatever came before."""
        self.t_first = self.t_last = None
        self.frames = 0

    def judge(self, seq: int, t_s: float, now: float) -> tuple[str, str]:
        """The verdict on a frame (sequence number, rig time [s]) that arrived at monotonic
        time ``now``: (FRESH, ""), (REPEAT, ""), (LATE, "") or (FAULT, why). A fresh
        frame becomes the newest."""
        last = self.t_last
        if last is not None and t_s <= last:
            if t_s == last:
                return REPEAT, ""
            if self._t_of_seq[seq] == t_s:
                return FAULT, (
                    f"replayed TELEMETRY: frame seq {seq} of rig time {fmt_s(t_s)} s came "
                    f"again after rig time {fmt_s(last)} s (seq {self._seq_last}): a copy "
                    "of an old frame, or a rig that restarted")
            if (self.datagrams and not seq_is_newer(self._seq_last, seq)
                    and last - t_s <= LATE_WINDOW_S):
                return LATE, ""
            return FAULT, (
                f"rig time went back from {fmt_s(last)} s to {fmt_s(t_s)} s (frame seq "
                f"{seq} after seq {self._seq_last}): the rig's clock must never go back")
        if last is not None:
            ahead = (t_s - last) - (now - self._rx_last)
            if ahead > FORWARD_JUMP_S:
                return FAULT, (
                    f"rig time jumped forward from {fmt_s(last)} s to {fmt_s(t_s)} s in "
                    f"{now - self._rx_last:.3f} s of host time (frame seq {seq})")
        if self.t_first is None:
            self.t_first = t_s
        self.t_last = t_s
        self._seq_last = seq
        self._rx_last = now
        self._t_of_seq[seq] = t_s
        self.frames += 1
        return FRESH, ""

    def rate_hz(self) -> float | None:
        """Frames taken per second of rig time (None: fewer than two, or no time between)."""
        if self.frames < 2 or self.t_first is None or self.t_last is None:
            return None
        span = self.t_last - self.t_first
        return (self.frames - 1) / span if span > 0 else None


#: what a rejected frame's counter means, for the messages that name what was received
REJECT_REASONS = {
    "crc_failures": "CRC failure",
    "bad_version": "other protocol version",
    "bad_length": "wrong length for its type",
    "bad_payload": "invalid payload",
    "unknown_type": "unknown type",
    "truncated": "truncated",
    "unknown": "rejected",
}
#: what an invalid payload is, per message type (PROTOCOL.md section 7, rule 4)
_BAD_PAYLOAD = {
    MsgType.ACK: "an undefined status or a non-ASCII ident",
    MsgType.HELLO: "a non-ASCII ident",
    MsgType.TELEMETRY: "a NaN or an infinity",
    MsgType.COMMAND: "a non-finite angle or one beyond 90 deg",
    MsgType.HEARTBEAT: "a non-finite time",
}


def _type_name(msg_type: int) -> str:
    try:
        return MsgType(msg_type).name
    except ValueError:
        return f"type 0x{msg_type:02x}"


def rejected_label(r: Rejected) -> str:
    """A rejected frame as a message names it: its type and why it was rejected."""
    if r.reason == "unknown":
        return "rejected frame"
    if r.reason == "bad_version":
        return f"version-{r.version} frame"
    what = REJECT_REASONS.get(r.reason, r.reason)
    if r.reason == "bad_payload" and r.msg_type in _BAD_PAYLOAD:
        what += f": {_BAD_PAYLOAD[MsgType(r.msg_type)]}"
    return f"{_type_name(r.msg_type)} ({what})"
