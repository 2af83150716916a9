"""Drive the rig in real time: fin commands out, IMU back, the models alongside.

``finrocket-sim rig drive SCENARIO --device PATH`` runs :func:`drive`: it checks what can
be checked before the rig is touched (options, device, log, codec), opens the link,
builds the models beside the rig (:class:`~finrocket_sim.rig.model_bank.ModelBank`, or
in closed loop the scenario's :class:`~finrocket_sim.rig.drive.closed_loop.ClosedLoopBank`)
and warms them up, shakes hands with the rig, opens the log and runs the cycles
(:class:`~finrocket_sim.rig.drive.cycles.DriveCycles`) under the loop's clock; then it
writes the summary and says how the run ended.

Safety.  A fault ends the run: the rig's own ``IMU_FAULT`` or ``SERVO_FAULT`` in a
TELEMETRY, a TELEMETRY value out of its range, a rig time that goes back, jumps ahead or
stops (a replayed or a frozen frame), no valid TELEMETRY for ``telemetry_timeout_s``
(default 0.2 s), the link going down (:class:`LinkDown`), ``max_bad_frames`` (default 10)
bad frames (CRC failures and other rejected frames) among the last 10 x
``max_bad_frames`` frames received, the rig's watchdog flag appearing after the rig had
accepted our commands (or never clearing), a non-finite command, or a diverged model
(the rules: PROTOCOL.md section 5.1).  Then the fins are commanded to neutral (COMMAND
with ``NEUTRAL`` and zero angles, sent ``neutral_repeats`` times, where the link still
carries it), the queued rows and the cycle's row (with the neutral command) are written,
the log and its summary are closed and :class:`RigFault` is raised (exit code 1 in the
CLI).  Ctrl-C (``KeyboardInterrupt``) does the same and re-raises it (exit code
130).  A normal end also sends NEUTRAL: the last row of every log is the stop
cycle, with the neutral command.  A dead link cannot carry a command: the rig's
own watchdog (``WATCHDOG_S`` = 0.25 s, PROTOCOL.md section 6) centres the fins.

Timing statistics go into the summary, ``LOG.summary.json``, and on screen
(:mod:`finrocket_sim.rig.drive.summary`).  The schedule is
:mod:`finrocket_sim.rig.schedule`, the settings :mod:`finrocket_sim.rig.drive.options`,
the conversation with the rig :mod:`finrocket_sim.rig.drive.host_link`.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from finrocket_sim.params import load_preset
from finrocket_sim.rig.drive.clock import quiet_gc, realtime, single_threaded_blas
from finrocket_sim.rig.drive.cycles import DriveCycles
from finrocket_sim.rig.drive.host_link import DriveFault, open_link
from finrocket_sim.rig.drive.options import DriveOptions, check_before_start
from finrocket_sim.rig.drive.summary import (
    build_summary,
    format_summary,
    summary_path,
    write_summary,
)
from finrocket_sim.rig.limiter import CommandLimiter
from finrocket_sim.rig.link.transport import LinkDown, Transport
from finrocket_sim.rig.model_bank import ModelBank
from finrocket_sim.rig.schedule import CommandSchedule

__all__ = ["RigFault", "DriveResult", "drive"]


class RigFault(RuntimeError):
    """The run ended because of a fault; the fins were commanded to neutral.

    Attributes:
        result: The :class:`DriveResult` (log and summary written), or None if
            the fault happened before the log was opened.
    """

    def __init__(self, message: str, result: DriveResult | None = None) -> None:
        super().__init__(message)
        self.result = result


@dataclass
class DriveResult:
    """What :func:`drive` did.

    Attributes:
        outcome: ``completed``, ``fault`` or ``interrupted``.
        message: The fault (or interruption) message; "" when completed.
        log_path: The rig log.
        summary_path: Its JSON summary (``LOG.summary.json``).
        rows: Rows written (= cycles run).
        summary: The summary (also in the JSON file).
    """

    outcome: str
    message: str
    log_path: Path | None
    summary_path: Path | None
    rows: int
    summary: dict[str, Any] = field(default_factory=dict)


def drive(
    schedule: CommandSchedule,
    device: str,
    log_path: str | os.PathLike,
    *,
    params=None,
    options: DriveOptions | None = None,
    transport: Transport | None = None,
    out: Callable[[str], None] | None = None,
) -> DriveResult:
    """Run the real-time loop against a rig (see the module docstring).

    Args:
        schedule: The fin commands and duration.
        device: Serial port path or ``udp://HOST:PORT`` (used to open the link
            unless ``transport`` is given, and recorded in the log).
        log_path: The rig log to create (``LOG.summary.json`` is written beside it).
        params: Preset for the limits and the models (default: the schedule's,
            else ``paper``).
        options: :class:`DriveOptions`.
        transport: An already open host-side transport (closed at the end).
        out: Receives the screen lines (default: print).

    Returns:
        The :class:`DriveResult` of a completed run.

    Raises:
        RigFault: A fault ended the run (fins commanded to neutral where the
            link allowed; log and summary written up to the fault), or the rig
            could not be reached.
        KeyboardInterrupt: Ctrl-C, after the same neutral-and-close procedure.
        DriveConfigError: Bad options, an unopenable log (exists, no folder), no
            such device.
    """
    o = options or DriveOptions()
    o.validate()
    if out is None:

        def out(s: str) -> None:
            print(s, flush=True)

    if params is None:
        params = schedule.params
    if params is None:
        params = load_preset("paper")
    log_path = Path(log_path)
    check_before_start(device, log_path, o, opens_link=transport is None)
    period = 1.0 / o.rate_hz
    limiter = CommandLimiter.for_drive(params, o)

    if transport is None:
        try:
            transport, _ = open_link(device, baud=o.baud)  # DriveConfigError: bad udp://
        except LinkDown as exc:
            raise RigFault(f"cannot open the rig link: {exc}") from exc
    d = DriveCycles(schedule, device, log_path, params, o, transport, out, limiter)
    models: ModelBank | None = None
    outcome, message, note = "completed", "", ""
    interrupted: BaseException | None = None
    error: Exception | None = None
    try:
        try:
            # closed loop: the models fly their own copies of the controller
            bank = ModelBank if schedule.loop is None else schedule.loop.model_bank
            models = bank(
                params,
                linear=o.linear,
                nonlinear_config=o.nonlinear_config,
                seed=o.seed,
                air_speed_m_s=d.air_speed(),
            )
            models.warm_up(period)
            d.link.handshake()
            d.open_log(models)
            out(
                f"rig drive: {schedule.name} for {d.duration:g} s at {o.rate_hz:g} Hz on "
                f"{device} ({d.link.codec.name}); log {log_path}"
            )
            with quiet_gc(), single_threaded_blas(), realtime(o.realtime) as granted:
                d.realtime = granted
                note = d.loop(models)
        except (KeyboardInterrupt, Exception) as exc:
            if isinstance(exc, KeyboardInterrupt):
                interrupted = exc
                outcome, message = "interrupted", "interrupted (Ctrl-C or SIGTERM)"
            elif isinstance(exc, DriveFault):
                outcome, message = "fault", str(exc)
            elif isinstance(exc, LinkDown):
                outcome, message = "fault", f"link lost: {exc}"
            else:
                error = exc
                outcome, message = "fault", f"unexpected error: {type(exc).__name__}: {exc}"
            if d.link.transport is not None:
                models_open = models if d.writer else None  # no log yet: no final row
                note = d.finish_neutral(models_open, d.cycle_t(), time.monotonic())
    finally:
        if d.writer is not None:
            d.writer.close()
        if d.link.transport is not None:
            d.link.transport.close()
    if d.writer is None:
        # never got as far as the log: nothing to summarise
        if interrupted is not None:
            raise interrupted
        raise RigFault(f"{message} ({note})" if note else message) from error
    summary = build_summary(
        outcome,
        message,
        note,
        run={
            "log": log_path,
            "scenario": schedule.name,
            "device": device,
            "rate_hz": o.rate_hz,
            "duration_s": d.duration,
            "started_wall": d.started_wall,
        },
        rows=d.writer.rows_written,
        t_last_s=d.last_t,
        times=d.times,
        link=d.link,
        limiter=limiter,
        neutral_sent=d.neutral_sent,
        values_clipped_rows=d.values_clipped,
        realtime=d.realtime,
        backlog_max=d.backlog_max,
    )
    spath = summary_path(log_path)
    write_summary(spath, summary)
    for line in format_summary(summary):
        out(line)
    result = DriveResult(
        outcome=outcome,
        message=message,
        log_path=log_path,
        summary_path=spath,
        rows=d.writer.rows_written,
        summary=summary,
    )
    if interrupted is not None:
        raise interrupted
    if outcome == "fault":
        raise RigFault(message, result) from error
    return result
