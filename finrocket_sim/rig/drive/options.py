"""The settings of a rig drive (:class:`DriveOptions`), their checks and the error a bad
one raises (:class:`DriveConfigError`)."""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

from finrocket_sim.core.errors import UserError
from finrocket_sim.rig.link.codec import load_codec

__all__ = ["DriveConfigError", "DriveOptions", "check_before_start"]


class DriveConfigError(UserError, ValueError):
    """A bad drive setting (schedule, option, device string): the user's mistake."""


@dataclass(frozen=True)
class DriveOptions:
    """Settings of :func:`drive`.

    Attributes:
        rate_hz: Control loop rate [Hz] (>= 50 recommended by the protocol).
        duration_s: Run length [s]; None: the schedule's.
        telemetry_timeout_s: Fault when no valid TELEMETRY for this long [s].
        max_bad_frames: Fault when this many of the last 10 x ``max_bad_frames``
            frames received were bad (rejected by the decoder), counted in the order
            of the bytes.
        rig_watchdog_fault: Fault when the rig reports its watchdog after it had
            accepted commands, or still reports it ``accept_timeout_s`` in.
        accept_timeout_s: See ``rig_watchdog_fault`` [s].
        handshake: Send HELLO and wait for ACK first.
        hello_tries: HELLO attempts.
        hello_timeout_s: Wait per HELLO [s].
        first_telemetry_timeout_s: Wait for the first TELEMETRY [s].
        neutral_repeats: NEUTRAL commands sent at the end (one per period).
        max_deflection_rad: Deflection limit [rad]; None: ``servo.deflection_range``.
        max_rate_rad_s: Slew limit [rad/s]; None: ``servo.rate_limit``.
        linear: Run the linear model alongside.
        nonlinear_config: ``ideal``/``rig`` nonlinear model, None: none.
        seed: IMU noise seed of the nonlinear model.
        air_speed_m_s: Tunnel air speed for the models and the log [m/s]; None:
            the schedule's, else the preset's.
        codec: Codec spec (:func:`~finrocket_sim.rig.link.codec.load_codec`).
        baud: Serial baud rate.
        rig_id: Log ``rig_id``; None: the rig's ACK ident, else "rig".
        synthetic: Force the log's ``synthetic`` flag; None: from the
            ``EMULATED`` flag of the first TELEMETRY.
        overwrite: Replace an existing log.
        progress_s: Print a status line this often [s]; 0: never.
        realtime: Ask the OS for real-time scheduling (SCHED_FIFO) during the loop;
            refused without the privilege (the summary says so), never an error.
    """

    rate_hz: float = 200.0
    duration_s: float | None = None
    telemetry_timeout_s: float = 0.2
    max_bad_frames: int = 10
    rig_watchdog_fault: bool = True
    accept_timeout_s: float = 1.0
    handshake: bool = True
    hello_tries: int = 10
    hello_timeout_s: float = 0.2
    first_telemetry_timeout_s: float = 2.0
    neutral_repeats: int = 5
    max_deflection_rad: float | None = None
    max_rate_rad_s: float | None = None
    linear: bool = True
    nonlinear_config: str | None = "ideal"
    seed: int = 0
    air_speed_m_s: float | None = None
    codec: str = "finrocket-v1"
    baud: int = 921600
    rig_id: str | None = None
    synthetic: bool | None = None
    overwrite: bool = False
    progress_s: float = 1.0
    realtime: bool = True

    def validate(self) -> None:
        """Raise DriveConfigError naming the first bad setting."""
        if not (math.isfinite(self.rate_hz) and 4.0 / 0.25 <= self.rate_hz <= 2000.0):
            raise DriveConfigError(
                f"--rate {self.rate_hz!r} Hz: allowed 16 .. 2000 Hz "
                "(well above 1/WATCHDOG_S = 4 Hz; 50 Hz or more advised)"
            )
        if self.duration_s is not None and not (
            math.isfinite(self.duration_s) and self.duration_s > 0
        ):
            raise DriveConfigError(f"--duration {self.duration_s!r} s: allowed > 0")
        if not (math.isfinite(self.telemetry_timeout_s) and self.telemetry_timeout_s > 0):
            raise DriveConfigError(
                f"--telemetry-timeout {self.telemetry_timeout_s!r} s: allowed > 0"
            )
        if self.max_bad_frames < 1:
            raise DriveConfigError(f"--max-bad-frames {self.max_bad_frames}: allowed >= 1")
        if self.nonlinear_config not in (None, "ideal", "rig"):
            raise DriveConfigError(f"--config {self.nonlinear_config!r}: allowed ideal, rig")


def check_before_start(
    device: str, log_path: Path, options: DriveOptions, *, opens_link: bool
) -> None:
    """Check what can be checked before the rig is touched: device, log file, codec.

    Args:
        device: The device string (checked only when the drive opens the link itself).
        log_path: The log to create.
        options: The settings.
        opens_link: The drive opens ``device`` (no transport was handed in).

    Raises:
        DriveConfigError: No such serial device, the log exists (without
            ``overwrite``) or its folder does not, or a bad codec spec.
    """
    if opens_link and os.name == "posix" and not device.startswith("udp://"):
        if not os.path.exists(device):
            raise DriveConfigError(
                f"--device {device}: no such device (a serial port path, or udp://HOST:PORT)"
            )
    if log_path.exists() and not options.overwrite:
        raise DriveConfigError(f"log {log_path} exists; choose another --log or --overwrite")
    if not log_path.parent.is_dir():
        raise DriveConfigError(f"log folder {log_path.parent} does not exist")
    try:
        load_codec(options.codec)
    except ValueError as exc:
        raise DriveConfigError(str(exc)) from exc
