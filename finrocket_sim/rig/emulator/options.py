"""The emulator's settings (:class:`EmulatorOptions`) and the ident its ACK carries."""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["EMULATOR_IDENT", "EmulatorOptions"]

EMULATOR_IDENT = "finrocket-sim emulator"


@dataclass(frozen=True)
class EmulatorOptions:
    """Settings of the emulator.  Times in seconds, probabilities in [0, 1].

    Attributes:
        config: Simulator configuration, ``rig`` or ``ideal``.
        rate_hz: TELEMETRY rate [Hz]; at most one frame per physics step goes out (no
            two with the same rig time), so 1 kHz at most with a 1 ms time step.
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
        imu_fault_after_s: Set ``IMU_FAULT`` in every TELEMETRY from this long after
            the first COMMAND on; None: never.
        servo_fault_after_s: Set ``SERVO_FAULT`` likewise; None: never.
        clock_back_after_s: The rig's clock jumps back by
            :data:`~finrocket_sim.rig.emulator.firmware.CLOCK_BACK_S` (never below 0)
            this long after the first COMMAND and runs on from there; None: never.
        freeze_telemetry_after_s: From this long after the first COMMAND on, send the
            same TELEMETRY frame again and again (a frozen stream); None: never.
        replay_after_s: From this long after the first COMMAND on, send the TELEMETRY
            frames of the second before again, in a loop, instead of new ones; None:
            never.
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
    imu_fault_after_s: float | None = None
    servo_fault_after_s: float | None = None
    clock_back_after_s: float | None = None
    freeze_telemetry_after_s: float | None = None
    replay_after_s: float | None = None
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
        times = ("corrupt_after_s", "garbage_after_s", "disconnect_after_s",
                 "stall_imu_after_s", "imu_fault_after_s", "servo_fault_after_s",
                 "clock_back_after_s", "freeze_telemetry_after_s", "replay_after_s",
                 "duration_s")
        for name in times:
            v = getattr(self, name)
            if v is not None and not (math.isfinite(v) and v >= 0.0):
                raise ValueError(f"{name} {v!r} s: allowed a time >= 0 s")
