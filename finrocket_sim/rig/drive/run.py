"""Drive the rig in real time: fin commands out, IMU back, the models alongside.

``finrocket-sim rig drive SCENARIO --device PATH`` runs :func:`drive`: a loop at
a fixed rate (default 200 Hz, up to 1 kHz and beyond) that, every cycle,

1. reads what the rig sent since the previous cycle (TELEMETRY frames) and runs
   the host-side watchdog checks (below);
2. evaluates the schedule's fin command U(t) at the cycle's time, applies the
   safety limits (:class:`~finrocket_sim.rig.limiter.CommandLimiter`: clip to
   +-``servo.deflection_range``, slew at most ``servo.rate_limit`` x period per
   cycle) and sends it as a COMMAND at once;
3. queues the cycle's log row. Between cycles, while the next deadline leaves time,
   queued rows are written: the linear and the nonlinear model
   (:class:`~finrocket_sim.rig.model_bank.ModelBank`) advance to the row's time with
   the previous row's command held (zero-order hold), so all three systems see the
   same U(t), and one log row (:mod:`finrocket_sim.rig.drive.log`) goes out: t,
   commanded fins (as sent), measured fins, IMU attitude and rates, seq, flags (the
   newest TELEMETRY at the cycle), the models' outputs, a few link columns. Rows wait
   at most 0.1 s of cycles; beyond that each cycle writes one itself.

The cycle's clock (:mod:`finrocket_sim.rig.drive.clock`): deadlines on the monotonic
clock, a short spin before each, ``SCHED_FIFO`` where the OS allows it, BLAS on one
thread, the garbage collector frozen after start-up and run only between cycles.

Safety.  A fault ends the run: no valid TELEMETRY for ``telemetry_timeout_s``
(default 0.2 s), the link going down (:class:`LinkDown`), ``max_bad_frames``
(default 10) bad frames (CRC failures and other rejected frames) without a
valid TELEMETRY in between, the rig's watchdog flag appearing after the rig had
accepted our commands (or never clearing), a non-finite command, or a diverged
model.  Then the fins are commanded to neutral (COMMAND with ``NEUTRAL`` and
zero angles, sent ``neutral_repeats`` times, where the link still carries it),
the queued rows and the cycle's row (with the neutral command) are written, the
log and its summary are closed and :class:`RigFault` is raised (exit code 1 in the
CLI).  Ctrl-C (``KeyboardInterrupt``) does the same and re-raises it (exit code
130).  A normal end also sends NEUTRAL: the last row of every log is the stop
cycle, with the neutral command.  A dead link cannot carry a command: the rig's
own watchdog (``WATCHDOG_S`` = 0.25 s, PROTOCOL.md section 5) centres the fins.

Time base.  t = 0 is the first cycle, started right after the first TELEMETRY
frame arrived.  ``t_s`` of a row is the measured time the cycle started; cycles
are scheduled at k / rate, and a cycle that starts more than one period late
skips the missed slots (counted as missed deadlines).  The models advance in
whole physics steps of the preset (``simulation.timestep``) to
``round(t_s / timestep)`` steps, so they stay on the log's time base and
:func:`~finrocket_sim.rig.model_bank.replay_models` reproduces their columns.

Timing statistics go into the summary, ``LOG.summary.json``, and on screen
(:mod:`finrocket_sim.rig.drive.summary`).  The schedule is
:mod:`finrocket_sim.rig.schedule`, the settings :mod:`finrocket_sim.rig.drive.options`,
the conversation with the rig :mod:`finrocket_sim.rig.drive.host_link`; this module is
the loop and the safe end of a run.
"""

from __future__ import annotations

import math
import os
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from finrocket_sim.io.riglog import RigLogError, RigLogWriter
from finrocket_sim.params import load_preset
from finrocket_sim.rig.drive.clock import (
    WorkCost,
    collect_young,
    quiet_gc,
    realtime,
    single_threaded_blas,
    wait_until,
)
from finrocket_sim.rig.drive.host_link import DriveFault, HostLink, open_link
from finrocket_sim.rig.drive.log import NOT_SENT, drive_columns, drive_log_meta, log_row
from finrocket_sim.rig.drive.options import DriveOptions, check_before_start
from finrocket_sim.rig.drive.summary import (
    CycleTimes,
    build_summary,
    format_summary,
    progress_line,
    summary_path,
    write_summary,
)
from finrocket_sim.rig.limiter import CommandLimiter
from finrocket_sim.rig.link.transport import LinkDown, Transport
from finrocket_sim.rig.model_bank import ModelBank
from finrocket_sim.rig.protocol import WATCHDOG_S, CommandFlags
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


class _Drive:
    """State of one drive run (see :func:`drive`)."""

    def __init__(self, schedule: CommandSchedule, device: str, log_path: Path, params,
                 options: DriveOptions, transport: Transport | None,
                 out: Callable[[str], None], limiter: CommandLimiter) -> None:
        self.schedule = schedule
        self._limiter = limiter
        self.device = device
        self.log_path = log_path
        self.params = params
        self.o = options
        self.out = out
        self.link = HostLink(transport, device, options)
        self.period = 1.0 / options.rate_hz
        self.duration = options.duration_s or schedule.duration_s
        self.writer: RigLogWriter | None = None
        self._cycle_t = -1.0
        self.t0 = 0.0
        self.times = CycleTimes()
        self.rows = 0
        self.last_t = -1.0
        self.values_clipped = 0
        self.neutral_sent = 0
        self.started_wall = time.time()
        # cycles sent whose rows wait for the models: (t, cmd_deg, seq, flags, now, link)
        self._pending: deque[tuple] = deque()
        self.backlog_max = 0
        self.row_cost = WorkCost(first_guess_s=0.25 * self.period)
        #: rows that may wait (0.1 s of them); beyond, each cycle writes one itself, so a
        #: cost estimate spoilt by one slow row (a first call) cannot hold the log back
        self.max_backlog = max(1, int(0.1 * options.rate_hz))
        self.realtime = "not requested"

    # --- log ----------------------------------------------------------------------
    def open_log(self, models: ModelBank) -> None:
        meta = drive_log_meta(
            log_path=self.log_path, device=self.device, schedule=self.schedule,
            params=self.params, options=self.o, link=self.link, limiter=self._limiter,
            model_timestep_s=models.ts, air_speed_m_s=self.air_speed())
        columns = drive_columns(models.columns())
        self.writer = RigLogWriter(self.log_path, meta, columns, overwrite=self.o.overwrite)

    def air_speed(self) -> float:
        """The models' and the log's air speed: the options', the schedule's, the preset's."""
        if self.o.air_speed_m_s is not None:
            return float(self.o.air_speed_m_s)
        if self.schedule.air_speed_m_s is not None:
            return float(self.schedule.air_speed_m_s)
        return float(self.params.air.speed)

    def _row(self, t: float, cmd_deg: np.ndarray, seq: int, flags: int, now: float,
             model_out: list, link: Any) -> None:
        assert self.writer is not None
        row, clipped = log_row(t, cmd_deg, seq, flags, link, now, model_out)
        if clipped:
            self.values_clipped += 1
        self.last_t = t  # first: a row interrupted after the write must not be rewritten
        self.writer.write_row(row)
        self.rows = self.writer.rows_written

    # --- loop ---------------------------------------------------------------------
    def loop(self, models: ModelBank) -> str:
        """Run the cycles; the last one commands neutral.  Returns the end note.

        A cycle does only what the rig waits for: take in telemetry, check health,
        compute and send the command. Its log row (which needs the models) is queued
        and written between cycles, while the next deadline leaves time for one more
        (see :func:`~finrocket_sim.rig.drive.clock.wait_until`); rows left at the end
        are written before the stop cycle's.
        """
        o, link, times = self.o, self.link, self.times
        limiter = self._limiter
        self.t0 = time.monotonic()
        k = 0
        prev_start: float | None = None
        next_progress = o.progress_s if o.progress_s > 0 else math.inf
        next_gc = 1.0
        self._cycle_t = 0.0
        while True:
            deadline = self.t0 + k * self.period
            wait_until(deadline, link.read, lambda: self._write_pending(models), self.row_cost)
            link.read(0.0)
            start = time.monotonic()
            t = start - self.t0
            if t <= self._cycle_t:
                t = self._cycle_t + 1e-6
            self._cycle_t = t
            cpu0 = time.thread_time()
            late = start - deadline
            times.late.append(late)
            if prev_start is not None:
                times.periods.append(start - prev_start)
            prev_start = start
            if late >= self.period:
                skip = int(late // self.period)
                times.missed += skip
                k += skip
            link.check_health(start, t)
            if t >= self.duration:
                return self.finish_neutral(models, t, start)
            try:
                req = self.schedule.command(t, link.latest)  # closed loop: on the telemetry
                u = limiter(req)
            except ValueError as exc:
                raise DriveFault(
                    f"the schedule gave an invalid command at t = {t:.4f} s: {exc}"
                ) from exc
            cmd_deg = np.asarray(np.degrees(u), dtype=np.float32).astype(float)
            seq = link.send_command(cmd_deg, CommandFlags.NONE, start)
            self._pending.append((t, cmd_deg, seq, int(CommandFlags.NONE), start, link.snapshot()))
            times.work.append(time.monotonic() - start)
            times.cpu.append(time.thread_time() - cpu0)
            self.backlog_max = max(self.backlog_max, len(self._pending))
            if len(self._pending) > self.max_backlog:  # the models fall behind: catch up
                self._write_pending(models)
            if t >= next_gc:  # once a second, between the send and the next deadline
                next_gc += 1.0
                collect_young()
            if t >= next_progress:
                next_progress += o.progress_s
                self.out(progress_line(t, self.rows, link, times, o.rate_hz))
            k += 1

    def _write_pending(self, models: ModelBank) -> bool:
        """Write the oldest queued row; False when none is left."""
        if not self._pending:
            return False
        t, cmd_deg, seq, flags, now, snap = self._pending.popleft()
        wall0, cpu0 = time.monotonic(), time.thread_time()
        self._models_row(models, t, cmd_deg, seq, flags, now, snap)
        self.times.model_cpu.append(time.thread_time() - cpu0)
        self.row_cost.add(time.monotonic() - wall0)
        return bool(self._pending)

    def _flush_pending(self, models: ModelBank) -> None:
        while self._write_pending(models):
            pass

    def _models_row(
        self, models: ModelBank, t: float, cmd_deg: np.ndarray, seq: int, flags: int,
        now: float, link: Any = None,
    ) -> None:
        link = link or self.link.snapshot()
        try:
            models.advance_to(t)
            out = models.outputs()
        except models.diverged as exc:
            raise DriveFault(f"the nonlinear model diverged: {exc}") from exc
        self._row(t, cmd_deg, seq, int(flags), now, out, link)
        models.set_input(np.radians(cmd_deg))
        self.times.telemetry_age.append(now - link.latest_rx)

    def cycle_t(self) -> float | None:
        """Time of the current cycle if its row is not queued or written yet, else None."""
        queued = self._pending[-1][0] if self._pending else self.last_t
        return self._cycle_t if self._cycle_t > max(self.last_t, queued) else None

    def finish_neutral(self, models: ModelBank | None, t: float | None, now: float) -> str:
        """Command neutral (repeatedly, while the link lives) and write the final row.

        Args:
            models: The models (None: the log is not open, no row).
            t: The row's time (None: now).
            now: Monotonic time of the row.

        Returns:
            A note on what could be sent.
        """
        self._limiter.neutral()
        zero = np.zeros(4)
        seq = -1

        def send() -> bool:
            nonlocal seq
            if not self.link.can_send:
                return False
            try:
                s = self.link.send_command(zero, CommandFlags.NEUTRAL, time.monotonic())
            except LinkDown:
                return False
            self.neutral_sent += 1
            seq = s if seq < 0 else seq
            return True

        alive = send()  # safety first: the fins go to neutral before anything else
        note = ""
        if models is not None and self.writer is not None and not self.writer.closed:
            try:
                self._flush_pending(models)  # the cycles already sent, in order
            except (DriveFault, RigLogError) as exc:
                note = f"; {len(self._pending) + 1} queued row(s) not written ({exc})"
                self._pending.clear()
            if t is None:
                t = time.monotonic() - self.t0
            if t <= self.last_t:
                t = self.last_t + 1e-6
            flags = int(CommandFlags.NEUTRAL)
            row_seq = seq
            if row_seq < 0:
                flags |= NOT_SENT
                last = self.link.last_sent
                row_seq = last["seq"] if last else 0
            try:
                self._models_row(models, t, zero, row_seq, flags, now)
            except (DriveFault, RigLogError) as exc:
                note += f"; final row not written ({exc})"
        for _ in range(self.o.neutral_repeats - 1):
            if not alive:
                break
            try:
                self.link.read(self.period)
            except LinkDown:
                break
            alive = send()
        if self.neutral_sent:
            note = f"NEUTRAL sent {self.neutral_sent} time(s)" + note
        else:
            note = (
                "the link is down: NEUTRAL could not be sent; the rig's watchdog centres "
                f"the fins within {WATCHDOG_S:g} s of the last command"
            ) + note
        return note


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
    d = _Drive(schedule, device, log_path, params, o, transport, out, limiter)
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
                note = d.finish_neutral(models if d.writer else None, d.cycle_t(), time.monotonic())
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
