"""The cycles of a rig drive: the real-time loop, its log rows and the stop cycle.

A loop at a fixed rate (default 200 Hz, up to 1 kHz and beyond) that, every cycle,

1. reads what the rig sent since the previous cycle (TELEMETRY frames) and runs
   the host-side watchdog checks (:meth:`~finrocket_sim.rig.drive.host_link.HostLink.check_health`);
2. evaluates the schedule's fin command U(t) at the cycle's time, applies the
   safety limits (:class:`~finrocket_sim.rig.limiter.CommandLimiter`: clip to
   +-``servo.deflection_range``, slew at most ``servo.rate_limit`` x period per
   cycle) and sends it as a COMMAND at once;
3. queues the cycle's log row.

Between cycles, while the next deadline leaves time, queued rows are written: the linear
and the nonlinear model (:class:`~finrocket_sim.rig.model_bank.ModelBank`) advance to the
row's time with the previous row's command held (zero-order hold), so all three systems
see the same U(t), and one log row (:mod:`finrocket_sim.rig.drive.log`) goes out: t,
commanded fins (as sent), measured fins, IMU attitude and rates, seq, flags (the newest
TELEMETRY at the cycle), the models' outputs, a few link columns.  Rows wait at most
0.1 s of cycles; beyond that each cycle writes one itself.

The cycle's clock (:mod:`finrocket_sim.rig.drive.clock`): deadlines on the monotonic
clock, a short spin before each, ``SCHED_FIFO`` where the OS allows it, BLAS on one
thread, the garbage collector frozen after start-up and run only between cycles.

Time base.  t = 0 is the arrival of the first TELEMETRY frame after the loop started
(:meth:`~finrocket_sim.rig.drive.host_link.HostLink.start_run`: what the link held before
is dropped, so a rig that streamed while the host was getting ready cannot hand it old
frames), and the first cycle starts at once.  ``t_s`` of a row is the measured time
the cycle started; cycles are scheduled at k / rate, and a cycle that starts more than
one period late skips the missed slots (counted as missed deadlines).  The models
advance in whole physics steps of the preset (``simulation.timestep``) to
``round(t_s / timestep)`` steps, so they stay on the log's time base and
:func:`~finrocket_sim.rig.model_bank.replay_models` reproduces their columns.

The stop cycle.  The last cycle, at the end of the schedule or after a fault, commands
neutral (COMMAND with ``NEUTRAL`` and zero angles, sent ``neutral_repeats`` times, where
the link still carries it) before anything else, then writes the queued rows and its own
row with the neutral command: the last row of every log is the stop cycle.
"""

from __future__ import annotations

import math
import time
from collections import deque
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from finrocket_sim.io.riglog import RigLogError, RigLogWriter
from finrocket_sim.rig.drive.clock import WorkCost, collect_young, wait_until
from finrocket_sim.rig.drive.host_link import DriveFault, HostLink
from finrocket_sim.rig.drive.log import NOT_SENT, drive_columns, drive_log_meta, log_row
from finrocket_sim.rig.drive.options import DriveOptions
from finrocket_sim.rig.drive.summary import CycleTimes, progress_line
from finrocket_sim.rig.limiter import CommandLimiter
from finrocket_sim.rig.link.transport import LinkDown, Transport
from finrocket_sim.rig.model_bank import ModelBank
from finrocket_sim.rig.protocol import WATCHDOG_S, CommandFlags
from finrocket_sim.rig.schedule import CommandSchedule

__all__ = ["DriveCycles"]


class DriveCycles:
    """One drive run's cycles: the link, the loop, the queued log rows and the stop cycle.

    :func:`~finrocket_sim.rig.drive.run.drive` makes one, opens the log (:meth:`open_log`)
    once the models are up and the rig answered, and runs :meth:`loop`; on a fault it
    calls :meth:`finish_neutral` itself.
    """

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
        # Rows that may wait: 0.1 s of them. Beyond that each cycle writes one itself, so
        # a cost estimate spoilt by one slow row (a model's first call, say) cannot hold
        # the log back.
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
        self.t0 = time.monotonic()  # until t = 0 is known: a fault while waiting ends here
        self.t0 = link.start_run()  # what the link buffered is dropped; the next frame: t = 0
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
            row = (t, cmd_deg, seq, int(CommandFlags.NONE), start, link.snapshot())
            self._pending.append(row)  # written between cycles (_write_pending)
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
