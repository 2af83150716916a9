"""A software rig: the nonlinear simulator behind the rig protocol, on a pty or UDP.

``finrocket-sim rig emulate`` (`finrocket_sim.cli.rig_emulate`) runs
:class:`~finrocket_sim.nonlinear.batch.RigBatch` (one rig, ``rig`` configuration by default)
in real time behind the finrocket protocol v1 (``PROTOCOL.md``), so a user can
dry-run ``rig drive`` without hardware and the tests can exercise the host
adapter over a real serial device.  It behaves like the firmware:

* it answers every HELLO with an ACK and, after the first ACK, streams TELEMETRY
  (with the ``EMULATED`` flag) at its own rate (default 200 Hz), advancing the
  physics with the wall clock;
* it applies each valid COMMAND as soon as it has received it (the physics is
  first brought up to that instant), clips it to the preset's deflection range
  (``SATURATED``) and honours ``NEUTRAL``; over UDP it ignores commands whose
  sequence number is not newer than the last one this host sent;
* it implements the rig-side watchdog of ``PROTOCOL.md`` section 5: without a
  valid COMMAND for ``WATCHDOG_S`` = 0.25 s (and from boot) the fins are
  commanded to 0 deg and every TELEMETRY frame carries ``WATCHDOG``.

Faults can be injected (all off by default; times count from the first valid
COMMAND, i.e. the host's start, so they do not depend on how long the host took
to start up): latency and jitter (one way, both directions, order preserved),
dropped and corrupted outgoing frames, corrupted incoming commands, garbage
instead of frames, a disconnect (the pty master is closed: the host's reads
fail; over UDP the socket is closed: the host sees silence) and an IMU stall
(no more TELEMETRY, commands still applied). The pty link is POSIX only
(``os.openpty``); the UDP link is portable.
"""

from __future__ import annotations

import math
import sys
import time
from collections import deque
from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from finrocket_sim.rig.link.codec import Codec, load_codec
from finrocket_sim.rig.link.pty_pair import FdTransport
from finrocket_sim.rig.link.transport import LinkDown, Transport
from finrocket_sim.rig.link.udp import UdpTransport
from finrocket_sim.rig.protocol import (
    WATCHDOG_S,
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

__all__ = ["EMULATOR_IDENT", "EmulatorOptions", "RigEmulator", "open_emulator_link"]

EMULATOR_IDENT = "finrocket-sim emulator"


@dataclass(frozen=True)
class EmulatorOptions:
    """Settings of the emulator.  Times in seconds, probabilities in [0, 1].

    Attributes:
        config: Simulator configuration, ``rig`` or ``ideal``.
        rate_hz: TELEMETRY rate [Hz].
        latency_s: One-way delay added to every frame, both directions [s].
        jitter_s: Extra one-way delay, uniform in [0, jitter_s], order kept [s].
        drop: Probability that an outgoing frame (rig -> host) is lost.
        corrupt: Probability that an outgoing frame has one byte changed (after
            the header's length field, so the receiver sees a CRC failure).
        corrupt_after_s: Corruption starts this long after the first valid
            COMMAND; None: from boot.
        corrupt_commands: Probability that an incoming COMMAND counts as
            corrupted (discarded, sets ``RX_ERROR``; does not feed the watchdog).
        garbage_after_s: From this time on (after the first COMMAND) send random
            bytes instead of frames; None: never.
        disconnect_after_s: Close the link this long after the first COMMAND and
            exit; None: never.
        stall_imu_after_s: Stop sending TELEMETRY this long after the first
            COMMAND (commands are still applied); None: never.
        duration_s: Stop by itself after this long since boot; None: run until
            a signal.
        stream_from_boot: Stream TELEMETRY before any HELLO (a rig without a
            handshake); by default streaming starts with the first ACK.
        seed: Seed of the IMU noise and of the fault injection.
        ident: Identification sent in the ACK.
    """

    config: str = "rig"
    rate_hz: float = 200.0
    latency_s: float = 0.0
    jitter_s: float = 0.0
    drop: float = 0.0
    corrupt: float = 0.0
    corrupt_after_s: float | None = None
    corrupt_commands: float = 0.0
    garbage_after_s: float | None = None
    disconnect_after_s: float | None = None
    stall_imu_after_s: float | None = None
    duration_s: float | None = None
    stream_from_boot: bool = False
    seed: int = 0
    ident: str = EMULATOR_IDENT

    def validate(self) -> None:
        """Raise ValueError naming the first bad option."""
        if self.config not in ("rig", "ideal"):
            raise ValueError(f"--config must be 'rig' or 'ideal', got {self.config!r}")
        if not (math.isfinite(self.rate_hz) and 1.0 <= self.rate_hz <= 5000.0):
            raise ValueError(f"--rate {self.rate_hz!r} Hz: allowed 1 .. 5000 Hz")
        for name in ("latency_s", "jitter_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and 0.0 <= v <= 10.0):
                raise ValueError(f"{name} {v!r} s: allowed 0 .. 10 s")
        for name in ("drop", "corrupt", "corrupt_commands"):
            v = getattr(self, name)
            if not (math.isfinite(v) and 0.0 <= v <= 1.0):
                raise ValueError(f"--{name.replace('_', '-')} {v!r}: allowed 0 .. 1")
        for name in ("corrupt_after_s", "garbage_after_s", "disconnect_after_s",
                     "stall_imu_after_s", "duration_s"):
            v = getattr(self, name)
            if v is not None and not (math.isfinite(v) and v >= 0.0):
                raise ValueError(f"{name} {v!r} s: allowed a time >= 0 s")


class RigEmulator:
    """The simulated rig behind the protocol, on any :class:`Transport`.

    Args:
        params: The preset (``finrocket_sim.params.schema.Params``).
        transport: The rig end of the link (pty master :class:`FdTransport`
            with ``drop_when_full=True``, or a :class:`UdpTransport` without a
            fixed peer).
        options: :class:`EmulatorOptions`.
        codec: Framing codec (default finrocket v1).
        datagrams: True on UDP: one frame per write, stale commands ignored.
        log: Callable for human messages (default: stderr).
    """

    def __init__(self, params, transport: Transport, options: EmulatorOptions | None = None,
                 *, codec: Codec | None = None, datagrams: bool = False,
                 log: Callable[[str], None] | None = None) -> None:
        from finrocket_sim.nonlinear.batch import RigBatch

        self.options = options or EmulatorOptions()
        self.options.validate()
        self.params = params
        self.transport = transport
        self.codec = codec or load_codec()
        self.datagrams = datagrams
        self._log = log or (lambda s: print(s, file=sys.stderr, flush=True))
        self.sim = RigBatch(params, self.options.config, nthread=1, seeds=[self.options.seed])
        self.rng = np.random.default_rng(self.options.seed + 1)
        self.ts = float(self.sim.model.opt.timestep)
        self.limit_deg = math.degrees(params.servo.deflection_range)
        # state
        self._boot: float | None = None
        self._steps = 0
        self._fins_cmd = np.zeros(4)  # rad, what the servos are told now
        self._tx_seq = 0
        self._streaming = self.options.stream_from_boot
        self._session_start: float | None = None  # first valid COMMAND (monotonic)
        self._last_valid_cmd: float | None = None
        self._watchdog = True
        self._neutral = False
        self._saturated = False
        self._last_cmd_seq: int | None = None
        # newest COMMAND of this host (UDP: older ones are stale), reset by a HELLO from a
        # new peer address only (a late copy of this host's HELLO would let stale ones in)
        self._session_seq, self._session_peer = None, getattr(transport, "peers", 0)
        self._rx_error = False
        self._rx_bad_prev = 0
        self._out: deque[tuple[float, bytes]] = deque()
        self._in: deque[tuple[float, Frame]] = deque()
        self._last_out_release = 0.0
        self._last_in_release = 0.0
        self._reason = "running"
        # record
        self.counts = dict.fromkeys(
            ("hellos", "acks_sent", "commands_applied", "commands_neutral", "commands_stale",
             "commands_corrupted", "heartbeats", "telemetry_sent", "frames_dropped",
             "frames_corrupted", "garbage_bytes_sent", "watchdog_trips", "tick_overruns"), 0)
        self.last_command: dict[str, Any] | None = None
        self._tick_late: list[float] = []

    # --- time and physics ------------------------------------------------------------
    def _advance(self, now: float) -> None:
        """Bring the physics up to wall time ``now``, running the watchdog on the way."""
        assert self._boot is not None
        last = self._last_valid_cmd
        if not self._watchdog and last is not None and now - last > WATCHDOG_S:
            self._step_to(last + WATCHDOG_S)
            self._watchdog = True
            self._fins_cmd = np.zeros(4)
            self.counts["watchdog_trips"] += 1
        self._step_to(now)

    def _step_to(self, now: float) -> None:
        target = int(math.floor((now - self._boot) / self.ts + 1e-9))
        n = target - self._steps
        if n > 0:
            self.sim.command(self._fins_cmd)
            self.sim.advance(n)
            self._steps = target

    def _rig_time(self) -> float:
        return self._steps * self.ts

    def _since_session(self, now: float) -> float | None:
        return None if self._session_start is None else now - self._session_start

    def _active_after(self, after: float | None, now: float) -> bool:
        if after is None:
            return False
        s = self._since_session(now)
        return s is not None and s >= after

    # --- outgoing ----------------------------------------------------------------------
    def _delay(self) -> float:
        o = self.options
        return o.latency_s + (self.rng.uniform(0.0, o.jitter_s) if o.jitter_s > 0 else 0.0)

    def _send(self, frame: bytes, now: float) -> None:
        """Queue one outgoing frame through the fault injection."""
        o = self.options
        if o.drop > 0 and self.rng.random() < o.drop:
            self.counts["frames_dropped"] += 1
            return
        if self._active_after(o.garbage_after_s, now):
            frame = self.rng.integers(0, 256, len(frame), dtype=np.uint8).tobytes()
            self.counts["garbage_bytes_sent"] += len(frame)
        elif o.corrupt > 0:
            active = o.corrupt_after_s is None or self._active_after(o.corrupt_after_s, now)
            if active and self.rng.random() < o.corrupt:
                b = bytearray(frame)
                i = int(self.rng.integers(4, len(b)))
                b[i] ^= int(self.rng.integers(1, 256))
                frame = bytes(b)
                self.counts["frames_corrupted"] += 1
        release = max(now + self._delay(), self._last_out_release)
        self._last_out_release = release
        self._out.append((release, frame))

    def _flush_out(self, now: float) -> None:
        while self._out and self._out[0][0] <= now:
            _, frame = self._out.popleft()
            self.transport.write(frame)

    def _next_seq(self) -> int:
        s = self._tx_seq
        self._tx_seq = (self._tx_seq + 1) % 65536
        return s

    def _telemetry(self, now: float) -> None:
        out = self.sim.outputs()  # a batch of one rig
        status = TelemetryStatus.EMULATED
        if self._watchdog:
            status |= TelemetryStatus.WATCHDOG
        elif self._neutral:
            status |= TelemetryStatus.NEUTRAL
        if self._saturated and not self._watchdog and not self._neutral:
            status |= TelemetryStatus.SATURATED
        bad = self.codec.stats.bad_frames
        if self._rx_error or bad != self._rx_bad_prev:
            status |= TelemetryStatus.RX_ERROR
        self._rx_error = False
        self._rx_bad_prev = bad
        tel = Telemetry(
            t_s=self._rig_time(),
            attitude_deg=tuple(np.degrees(out.imu_euler[0])),
            rates_deg_s=tuple(np.degrees(out.imu_gyro[0])),
            fins_meas_deg=tuple(np.degrees(out.fin_angles[0])),
            status=status,
            cmd_seq=self._last_cmd_seq or 0,
        )
        self._send(self.codec.encode_telemetry(self._next_seq(), tel), now)
        self.counts["telemetry_sent"] += 1

    # --- incoming ----------------------------------------------------------------------
    def _receive(self, data: bytes, now: float) -> None:
        for frame in self.codec.feed(data):
            release = max(now + self._delay(), self._last_in_release)
            self._last_in_release = release
            self._in.append((release, frame))

    def _apply_due(self, now: float) -> None:
        while self._in and self._in[0][0] <= now:
            release, frame = self._in.popleft()
            self._handle(frame, release)

    def _handle(self, frame: Frame, t: float) -> None:
        msg = frame.message
        if frame.msg_type == MsgType.HELLO:
            assert isinstance(msg, Hello)
            self.counts["hellos"] += 1
            ok = msg.protocol_version == 1
            status = AckStatus.OK if ok else AckStatus.UNSUPPORTED_VERSION
            ack = self.codec.encode_ack(self._next_seq(), frame.seq, MsgType.HELLO, status,
                                        self.options.ident)
            self._send(ack, t)
            self.counts["acks_sent"] += 1
            if ok:
                self._streaming = True
                if getattr(self.transport, "peers", 0) != self._session_peer:  # a new host
                    self._session_peer, self._session_seq = self.transport.peers, None
        elif frame.msg_type == MsgType.COMMAND:
            assert isinstance(msg, Command)
            self._command(frame.seq, msg, t)
        elif frame.msg_type == MsgType.HEARTBEAT:
            assert isinstance(msg, Heartbeat)
            self.counts["heartbeats"] += 1
            self._send(self.codec.encode_heartbeat(self._next_seq(), self._rig_time()), t)

    def _command(self, seq: int, cmd: Command, t: float) -> None:
        o = self.options
        if o.corrupt_commands > 0 and self.rng.random() < o.corrupt_commands:
            self.counts["commands_corrupted"] += 1
            self._rx_error = True
            return
        last = self._session_seq
        if self.datagrams and last is not None and not seq_is_newer(last, seq):
            self.counts["commands_stale"] += 1
            return
        self._advance(t)  # the old command holds up to the instant this one arrived
        neutral = bool(cmd.flags & CommandFlags.NEUTRAL)
        fins = np.zeros(4) if neutral else np.asarray(cmd.fins_deg, dtype=float)
        self._saturated = bool(np.any(np.abs(fins) > self.limit_deg))
        fins = np.clip(fins, -self.limit_deg, self.limit_deg)
        self._fins_cmd = np.radians(fins)
        self._neutral = neutral
        self._watchdog = False
        self._last_valid_cmd = t
        self._last_cmd_seq = self._session_seq = seq
        if self._session_start is None:
            self._session_start = t
        self.counts["commands_applied"] += 1
        self.counts["commands_neutral"] += int(neutral)
        self.last_command = {
            "seq": seq,
            "fins_deg": [float(v) for v in cmd.fins_deg],
            "flags": int(cmd.flags),
            "neutral": neutral,
            "rig_time_s": self._rig_time(),
        }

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
        from finrocket_sim.nonlinear.simulator import SimulationDiverged

        o = self.options
        period = 1.0 / o.rate_hz
        self._boot = time.monotonic()
        next_tick = self._boot
        if on_ready is not None:
            on_ready()
        try:
            while True:
                if should_stop():
                    self._reason = "signal"
                    break
                now = time.monotonic()
                if o.duration_s is not None and now - self._boot >= o.duration_s:
                    self._reason = "duration"
                    break
                if self._active_after(o.disconnect_after_s, now):
                    self._reason = "disconnect"
                    self._log(
                        f"emulator: disconnecting (--disconnect-after {o.disconnect_after_s:g} s)"
                    )
                    self.transport.close()
                    break
                wake = next_tick
                if self._out:
                    wake = min(wake, self._out[0][0])
                if self._in:
                    wake = min(wake, self._in[0][0])
                data = self.transport.read(max(0.0, min(wake - now, period)))
                now = time.monotonic()
                if data:
                    self._receive(data, now)
                self._apply_due(now)
                if now >= next_tick:
                    self._tick_late.append(now - next_tick)
                    self._advance(now)
                    stalled = self._active_after(o.stall_imu_after_s, now)
                    if self._streaming and not stalled:
                        self._telemetry(now)
                    next_tick += period
                    if next_tick < now - period:  # fell behind: skip, do not burst
                        self.counts["tick_overruns"] += 1
                        next_tick = now + period
                self._flush_out(time.monotonic())
            if self._reason != "disconnect":
                self._drain()
                self._advance(time.monotonic())  # the record shows the state at exit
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
        while self._in and time.monotonic() < end:
            time.sleep(max(0.0, min(self._in[0][0] - time.monotonic(), 0.01)))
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
            tick = {"p50": float(np.percentile(late, 50)), "p99": float(np.percentile(late, 99)),
                    "max": float(late.max()), "n": int(late.size)}
        return {
            "event": "exit",
            "reason": self._reason,
            "config": self.options.config,
            "rate_hz": self.options.rate_hz,
            "rig_time_s": self._rig_time(),
            "counts": dict(self.counts),
            "last_command": self.last_command,
            "watchdog_active": self._watchdog,
            "fins_cmd_deg": [float(v) for v in np.degrees(self._fins_cmd)],
            "fins_deg": [float(v) for v in np.degrees(self.sim.fin_angles()[0])],
            "rx_stats": asdict(self.codec.stats),
            "tick_late_ms": tick,
            "options": asdict(self.options),
        }


def open_emulator_link(
    link: str = "pty", *, host: str = "127.0.0.1", port: int = 0
) -> tuple[Transport, str, bool]:
    """Open the rig end of a link.

    Args:
        link: ``pty`` (POSIX: a pseudo-terminal; the host opens the slave path
            like a serial port) or ``udp``.
        host: UDP address to bind.
        port: UDP port to bind, 0 for a free one.

    Returns:
        (transport, device, datagrams): the device string the host passes to
        ``rig drive --device`` (a pty slave path or ``udp://HOST:PORT``) and
        whether the link carries datagrams.

    Raises:
        OSError: No ptys on this platform, or the UDP port cannot be bound.
    """
    if link == "pty":
        from finrocket_sim.rig.link.pty_pair import open_pty_pair

        master, path = open_pty_pair(hold_slave=True)
        return FdTransport(master, drop_when_full=True), path, False
    if link == "udp":
        try:
            t = UdpTransport(local=(host, port))
        except LinkDown as exc:
            raise OSError(str(exc)) from exc
        h, p = t.local_address
        return t, f"udp://{h}:{p}", True
    raise ValueError(f"link must be 'pty' or 'udp', got {link!r}")
