"""The link faults the emulator injects, between its firmware and the transport.

All are off by default (:class:`~finrocket_sim.rig.emulator.options.EmulatorOptions`):

* latency and jitter: every frame, both directions, arrives ``latency_s`` plus a uniform
  draw in [0, ``jitter_s``] late, and never before the frame sent before it (the order
  is kept);
* ``drop``: an outgoing frame (rig -> host) is lost;
* ``corrupt``: one byte of an outgoing frame, after the header's length field, is
  changed, so the host sees a CRC failure (from ``corrupt_after_s`` on, if given);
* ``garbage_after_s``: from then on random bytes go out instead of each frame;
* ``corrupt_commands``: an incoming COMMAND counts as corrupted (the firmware discards
  it).

The times count from the first valid COMMAND, the host's start (:meth:`LinkFaults.start_clock`),
so they do not depend on how long the host took to start up; the emulator's loop asks the
same clock for the disconnect and the IMU stall, and the firmware for the rig's own faults
(:meth:`LinkFaults.active_after`). Every random draw comes from one generator, in the
order the frames pass.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterator
from typing import Any

import numpy as np

from finrocket_sim.rig.emulator.options import EmulatorOptions
from finrocket_sim.rig.link.transport import Transport
from finrocket_sim.rig.protocol import Frame

__all__ = ["LinkFaults"]


class LinkFaults:
    """The faults on the emulator's link, and the delay lines that carry its frames.

    Args:
        options: The emulator's settings (the fault probabilities and times).
        rng: The generator of every fault's random draws.
        counts: The emulator's counters; this adds to ``frames_dropped``,
            ``frames_corrupted``, ``garbage_bytes_sent`` and ``commands_corrupted``.
    """

    def __init__(self, options: EmulatorOptions, rng: np.random.Generator,
                 counts: dict[str, Any]) -> None:
        self.options = options
        self.rng = rng
        self.counts = counts
        #: monotonic time of the first valid COMMAND; the fault times count from it
        self.session_start: float | None = None
        # frames on their way, each with the monotonic time it is released
        self._out: deque[tuple[float, bytes]] = deque()
        self._in: deque[tuple[float, Frame]] = deque()
        self._last_out_release = 0.0
        self._last_in_release = 0.0

    # --- the clock of the fault times --------------------------------------------------
    def start_clock(self, t: float) -> None:
        """A valid COMMAND arrived at monotonic time ``t``: the first one starts the clock."""
        if self.session_start is None:
            self.session_start = t

    def since_session(self, now: float) -> float | None:
        return None if self.session_start is None else now - self.session_start

    def active_after(self, after: float | None, now: float) -> bool:
        """Whether a fault set to start ``after`` seconds into the session is on at ``now``."""
        if after is None:
            return False
        s = self.since_session(now)
        return s is not None and s >= after

    # --- outgoing ----------------------------------------------------------------------
    def _delay(self) -> float:
        o = self.options
        return o.latency_s + (self.rng.uniform(0.0, o.jitter_s) if o.jitter_s > 0 else 0.0)

    def send(self, frame: bytes, now: float) -> None:
        """Queue one outgoing frame through the fault injection."""
        o = self.options
        if o.drop > 0 and self.rng.random() < o.drop:
            self.counts["frames_dropped"] += 1
            return
        if self.active_after(o.garbage_after_s, now):
            frame = self.rng.integers(0, 256, len(frame), dtype=np.uint8).tobytes()
            self.counts["garbage_bytes_sent"] += len(frame)
        elif o.corrupt > 0:
            active = o.corrupt_after_s is None or self.active_after(o.corrupt_after_s, now)
            if active and self.rng.random() < o.corrupt:
                b = bytearray(frame)
                i = int(self.rng.integers(4, len(b)))
                b[i] ^= int(self.rng.integers(1, 256))
                frame = bytes(b)
                self.counts["frames_corrupted"] += 1
        release = max(now + self._delay(), self._last_out_release)
        self._last_out_release = release
        self._out.append((release, frame))

    def flush(self, transport: Transport, now: float) -> None:
        """Write the outgoing frames due by ``now``."""
        while self._out and self._out[0][0] <= now:
            _, frame = self._out.popleft()
            transport.write(frame)

    # --- incoming ----------------------------------------------------------------------
    def receive(self, frames: list[Frame], now: float) -> None:
        """Queue the frames decoded at ``now``, each delayed like an outgoing one."""
        for frame in frames:
            release = max(now + self._delay(), self._last_in_release)
            self._last_in_release = release
            self._in.append((release, frame))

    def due(self, now: float) -> Iterator[tuple[float, Frame]]:
        """The incoming frames due by ``now``, oldest first, each with its release time."""
        while self._in and self._in[0][0] <= now:
            yield self._in.popleft()

    def next_incoming(self) -> float | None:
        """The release time of the next incoming frame (None: none on its way)."""
        return self._in[0][0] if self._in else None

    def corrupts_command(self) -> bool:
        """Whether this incoming COMMAND counts as corrupted (counted if so)."""
        o = self.options
        if o.corrupt_commands > 0 and self.rng.random() < o.corrupt_commands:
            self.counts["commands_corrupted"] += 1
            return True
        return False

    # --- the loop's wake-up ------------------------------------------------------------
    def wake(self, next_tick: float) -> float:
        """The earliest of ``next_tick`` and the next release either way."""
        wake = next_tick
        if self._out:
            wake = min(wake, self._out[0][0])
        if self._in:
            wake = min(wake, self._in[0][0])
        return wake
