"""The emulator as one piece (:class:`RigEmulator`): its parts wired together, served in
real time, and the exit record of what it saw and did.

Every telemetry period the loop reads what the host sent, hands each frame to the
firmware once the link faults release it, advances the physics to the wall clock and,
while streaming, sends a TELEMETRY frame; between ticks it sleeps in the transport's
read until the next tick or the next delayed frame.  A tick more than a period late
skips the missed ticks (``tick_overruns``) instead of sending a burst.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from dataclasses import asdict
from typing import Any

import numpy as np

from finrocket_sim.rig.emulator.faults import LinkFaults
from finrocket_sim.rig.emulator.firmware import Firmware
from finrocket_sim.rig.emulator.options import EmulatorOptions
from finrocket_sim.rig.emulator.physics import EmulatedRig
from finrocket_sim.rig.link.codec import Codec, load_codec
from finrocket_sim.rig.link.transport import LinkDown, Transport

__all__ = ["RigEmulator"]

#: the exit record's counters, in the order it lists them
COUNTS = ("hellos", "acks_sent", "commands_applied", "commands_neutral", "commands_stale",
          "commands_corrupted", "heartbeats", "telemetry_sent", "frames_dropped",
          "frames_corrupted", "garbage_bytes_sent", "watchdog_trips", "tick_overruns",
          "telemetry_frozen", "telemetry_replayed", "clock_jumps_back")


class RigEmulator:
    """The simulated rig behind the protocol, on any :class:`Transport`.

    Args:
        params: The preset (``finrocket_sim.params.schema.Params``).
        transport: The rig end of the link (pty master
            :class:`~finrocket_sim.rig.link.pty_pair.FdTransport` with
            ``drop_when_full=True``, or a :class:`~finrocket_sim.rig.link.udp.UdpTransport`
            without a fixed peer).
        options: :class:`EmulatorOptions`.
        codec: Framing codec (default finrocket v1).
        datagrams: True on UDP: one frame per write, stale commands ignored.
        log: Callable for human messages (default: stderr).

    Attributes:
        physics: The rig in wall-clock time and its watchdog (:class:`EmulatedRig`).
        faults: The injected link faults (:class:`LinkFaults`).
        firmware: The protocol state machine (:class:`Firmware`).
        counts: What happened, by kind (the exit record's ``counts``).
    """

    def __init__(self, params, transport: Transport, options: EmulatorOptions | None = None,
                 *, codec: Codec | None = None, datagrams: bool = False,
                 log: Callable[[str], None] | None = None) -> None:
        self.options = options or EmulatorOptions()
        self.options.validate()
        self.params = params
        self.transport = transport
        self.codec = codec or load_codec()
        self.datagrams = datagrams
        self._log = log or (lambda s: print(s, file=sys.stderr, flush=True))
        self.counts = dict.fromkeys(COUNTS, 0)
        o = self.options
        self.physics = EmulatedRig(params, o.config, o.seed, self.counts)
        self.faults = LinkFaults(o, np.random.default_rng(o.seed + 1), self.counts)
        self.firmware = Firmware(self.physics, self.faults, self.codec, transport, o,
                                 datagrams=datagrams, counts=self.counts)
        self._reason = "running"
        self._tick_late: list[float] = []

    @property
    def _boot(self) -> float | None:
        """Monotonic time of rig time 0: :meth:`run` sets it; a caller that hands frames
        in itself (:meth:`_receive`, :meth:`_apply_due`) sets it first."""
        return self.physics.boot

    @_boot.setter
    def _boot(self, t: float) -> None:
        self.physics.boot = t

    @property
    def last_command(self) -> dict[str, Any] | None:
        """The last valid COMMAND applied (seq, fins_deg, flags, neutral, rig_time_s)."""
        return self.firmware.last_command

    # --- frames in ---------------------------------------------------------------------
    def _receive(self, data: bytes, now: float) -> None:
        """Decode bytes received at ``now``; their frames go on the delay line."""
        self.faults.receive(self.codec.feed(data), now)

    def _apply_due(self, now: float) -> None:
        """Hand the firmware every frame released by ``now``, at its release time."""
        for release, frame in self.faults.due(now):
            self.firmware.handle(frame, release)

    # --- main loop ---------------------------------------------------------------------
    def run(self, should_stop: Callable[[], bool] = lambda: False,
            on_ready: Callable[[], None] | None = None) -> dict[str, Any]:
        """Run until ``should_stop()``, the duration, or a (simulated) disconnect.

        Args:
            should_stop: Polled at least once per telemetry period.
            on_ready: Called once the emulator is about to serve the link.

        Returns:
            The exit record (:meth:`record`).
        """
        from finrocket_sim.nonlinear.readouts import SimulationDiverged

        o = self.options
        physics, faults, firmware = self.physics, self.faults, self.firmware
        period = 1.0 / o.rate_hz
        physics.boot = time.monotonic()
        next_tick = physics.boot
        if on_ready is not None:
            on_ready()
        try:
            while True:
                if should_stop():
                    self._reason = "signal"
                    break
                now = time.monotonic()
                if o.duration_s is not None and now - physics.boot >= o.duration_s:
                    self._reason = "duration"
                    break
                if faults.active_after(o.disconnect_after_s, now):
                    self._reason = "disconnect"
                    self._log(
                        f"emulator: disconnecting (--disconnect-after {o.disconnect_after_s:g} s)"
                    )
                    self.transport.close()
                    break
                wake = faults.wake(next_tick)
                data = self.transport.read(max(0.0, min(wake - now, period)))
                now = time.monotonic()
                if data:
                    self._receive(data, now)
                self._apply_due(now)
                if now >= next_tick:
                    self._tick_late.append(now - next_tick)
                    physics.advance(now)
                    stalled = faults.active_after(o.stall_imu_after_s, now)
                    if firmware.streaming and not stalled:
                        firmware.telemetry(now)
                    next_tick += period
                    if next_tick < now - period:  # fell behind: skip, do not burst
                        self.counts["tick_overruns"] += 1
                        next_tick = now + period
                faults.flush(self.transport, time.monotonic())
            if self._reason != "disconnect":
                self._drain()
                physics.advance(time.monotonic())  # the record shows the state at exit
        except LinkDown as exc:
            self._reason = "link-down"
            self._log(f"emulator: link down: {exc}")
        except SimulationDiverged as exc:
            self._reason = "diverged"
            self._log(f"emulator: physics diverged: {exc}")
        finally:
            self.transport.close()
        return self.record()

    def _drain(self) -> None:
        """On a clean stop: apply the frames already in flight (at most latency + jitter)."""
        data = self.transport.read(0.0)
        if data:
            self._receive(data, time.monotonic())
        end = time.monotonic() + self.options.latency_s + self.options.jitter_s + 0.01
        while (release := self.faults.next_incoming()) is not None and time.monotonic() < end:
            time.sleep(max(0.0, min(release - time.monotonic(), 0.01)))
            self._apply_due(time.monotonic())

    @property
    def reason(self) -> str:
        """Why the emulator stopped: running, duration, signal, disconnect, link-down, diverged."""
        return self._reason

    def record(self) -> dict[str, Any]:
        """The exit record: a JSON-ready summary of what the emulator saw and did.

        Keys: ``event`` ("exit"), ``reason``, ``config``, ``rate_hz``,
        ``rig_time_s``, ``counts`` (hellos, commands_applied, commands_neutral,
        telemetry_sent, frames_dropped, frames_corrupted, garbage_bytes_sent,
        watchdog_trips, ...), ``last_command`` (seq, fins_deg, flags, neutral,
        rig_time_s of the last valid COMMAND applied; null if none),
        ``watchdog_active`` (fins held by the watchdog at exit),
        ``fins_cmd_deg`` (the servo command at exit), ``fins_deg`` (the fins at
        exit), ``rx_stats`` (decoder counters), ``tick_late_ms`` (p50/p99/max
        lateness of the telemetry ticks) and ``options``.
        """
        late = np.asarray(self._tick_late) * 1e3
        tick = None
        if late.size:
            tick = {
                "p50": float(np.percentile(late, 50)),
                "p99": float(np.percentile(late, 99)),
                "max": float(late.max()),
                "n": int(late.size),
            }
        physics = self.physics
        return {
            "event": "exit",
            "reason": self._reason,
            "config": self.options.config,
            "rate_hz": self.options.rate_hz,
            "rig_time_s": physics.rig_time(),
            "counts": dict(self.counts),
            "last_command": self.last_command,
            "watchdog_active": physics.watchdog,
            "fins_cmd_deg": [float(v) for v in np.degrees(physics.fins_cmd)],
            "fins_deg": [float(v) for v in np.degrees(physics.sim.fin_angles()[0])],
            "rx_stats": asdict(self.codec.stats),
            "tick_late_ms": tick,
            "options": asdict(self.options),
        }
