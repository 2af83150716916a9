"""The summary of a drive run: timing statistics, link counters and the outcome.

The rig log admits no comment lines after its header row, so what a run measured
about itself goes into a JSON sidecar, ``LOG.summary.json`` (:func:`summary_path`),
and on screen (:func:`format_summary`).
"""

from __future__ import annotations

import os
import time
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from finrocket_sim.core import jsonio
from finrocket_sim.rig.drive.host_link import HostLink
from finrocket_sim.rig.limiter import CommandLimiter
from finrocket_sim.rig.protocol import TelemetryStatus

__all__ = [
    "SUMMARY_FORMAT",
    "CycleTimes",
    "build_summary",
    "format_summary",
    "percentiles",
    "summary_path",
    "write_summary",
]

SUMMARY_FORMAT = "finrocket-rig-drive-summary 1"


def summary_path(log_path: str | os.PathLike) -> Path:
    """The JSON sidecar of a log: ``LOG.summary.json`` next to it."""
    p = Path(log_path)
    return p.with_name(p.name + ".summary.json")


@dataclass
class CycleTimes:
    """What the loop measured about its cycles, one entry per cycle [s].

    Attributes:
        late: Cycle start minus its deadline k / rate.
        periods: Time between consecutive cycle starts.
        work: Wall time from cycle start to command sent (the log row is written
            between cycles).
        cpu: The same in this thread's CPU time.
        model_cpu: CPU time of each row written between cycles (models and log).
        telemetry_age: Age of the newest TELEMETRY when the row was written.
        missed: Period slots skipped because a cycle started a period or more late.
    """

    late: list[float] = field(default_factory=list)
    periods: list[float] = field(default_factory=list)
    work: list[float] = field(default_factory=list)
    cpu: list[float] = field(default_factory=list)
    model_cpu: list[float] = field(default_factory=list)
    telemetry_age: list[float] = field(default_factory=list)
    missed: int = 0


def percentiles(values: list[float] | np.ndarray, scale: float = 1e3) -> dict[str, Any] | None:
    """p50, p99, min, max, mean and count of ``values * scale`` (default: s -> ms).

    Returns:
        None for no values.
    """
    a = np.asarray(values, dtype=float) * scale
    if a.size == 0:
        return None
    return {
        "p50": float(np.percentile(a, 50)),
        "p99": float(np.percentile(a, 99)),
        "min": float(a.min()),
        "max": float(a.max()),
        "mean": float(a.mean()),
        "n": int(a.size),
    }


def build_summary(
    outcome: str,
    message: str,
    note: str,
    *,
    run: Mapping[str, Any],
    rows: int,
    t_last_s: float,
    times: CycleTimes,
    link: HostLink,
    limiter: CommandLimiter,
    neutral_sent: int,
    values_clipped_rows: int,
    realtime: str = "not requested",
    backlog_max: int = 0,
) -> dict[str, Any]:
    """The summary of a run.

    Args:
        outcome: ``completed``, ``fault`` or ``interrupted``.
        message: The fault or interruption message.
        note: What the end procedure could send.
        run: ``log``, ``scenario``, ``device``, ``rate_hz``, ``duration_s`` and
            ``started_wall`` (``time.time()`` at the start) of the run.
        rows: Rows written (= cycles run).
        t_last_s: Time of the last row [s].
        times: The loop's cycle timing.
        link: The link (telemetry and command counters, decoder statistics).
        limiter: The safety limiter (how many commands it changed).
        neutral_sent: NEUTRAL commands sent at the end.
        values_clipped_rows: Rows whose telemetry was clipped to the log's ranges.
        realtime: The scheduling the loop got (``SCHED_FIFO ...``, or why not).
        backlog_max: Most rows waiting for the models at once.
    """
    dur = t_last_s if rows else 0.0
    return {
        "format": SUMMARY_FORMAT,
        "outcome": outcome,
        "message": message,
        "end_note": note,
        "log": str(run["log"]),
        "scenario": run["scenario"],
        "device": run["device"],
        "codec": link.codec.name,
        "started_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime(run["started_wall"])),
        "rate_hz": run["rate_hz"],
        "duration_s": run["duration_s"],
        "rows": rows,
        "cycles": rows,
        "t_last_s": dur,
        "timing": {
            "period_ms": percentiles(times.periods),
            "start_late_ms": percentiles(times.late),
            "max_jitter_ms": float(max(times.late) * 1e3) if times.late else None,
            "missed_deadlines": times.missed,
            "work_ms": percentiles(times.work),
            "work_cpu_ms": percentiles(times.cpu),
            "row_cpu_ms": percentiles(times.model_cpu),
            "row_backlog_max": backlog_max,
            "realtime": realtime,
            "note": "start_late: cycle start minus its deadline k/rate (the loop's "
            "jitter); missed_deadlines: period slots skipped because a cycle "
            "started a full period or more late; work: wall time from cycle "
            "start to command sent, work_cpu: the same in this thread's CPU "
            "time (work >> work_cpu means the OS preempted the loop); row_cpu: "
            "CPU time of one log row (models included), written between cycles; "
            "row_backlog_max: most rows waiting at once",
        },
        "telemetry": {
            "frames": link.tel_frames,
            "rate_hz": link.telemetry_rate_hz(),
            "before_start": link.before_start,
            "repeated": link.repeated,
            "late": link.late,
            "note": "frames: fresh TELEMETRY from t = 0 on; rate_hz: those frames per "
            "second of the rig's own clock (rig time of the last minus the first); "
            "before_start: frames received before t = 0, dropped; repeated: frames that "
            "repeated the newest rig time (not fresh); late: UDP datagrams overtaken on "
            "the way (dropped)",
            "age_ms": percentiles(times.telemetry_age),
            "round_trip_ms": percentiles(link.rtt),
            "flags_seen": [
                f.name for f in TelemetryStatus if f.value and link.flags_seen & f.value
            ],
            "decoder": asdict(link.codec.stats),
        },
        "commands": {
            "sent": link.commands_sent,
            "clipped": limiter.clipped,
            "slew_limited": limiter.slewed,
            "neutral_sent": neutral_sent,
            "last_sent": link.last_sent,
        },
        "values_clipped_rows": values_clipped_rows,
        "link_alive_at_end": link.alive,
    }


def write_summary(path: Path, summary: Mapping[str, Any]) -> None:
    """Write the summary as JSON, atomically (a reader never sees half a file)."""
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(jsonio.dumps(summary, indent=2) + "\n", encoding="utf-8")
    os.replace(tmp, path)


def progress_line(t: float, rows: int, link: HostLink, times: CycleTimes, rate_hz: float) -> str:
    """The status line the loop prints now and then (last second's lateness)."""
    tel = link.latest
    lat = np.asarray(times.late[-int(rate_hz):]) * 1e3
    th = f"theta rig {tel.attitude_deg[1]:+7.2f} deg" if tel is not None else ""
    return (f"  t = {t:6.2f} s  rows {rows:6d}  telemetry {link.tel_frames:6d}  "
            f"late p99 {np.percentile(lat, 99):5.2f} ms  missed {times.missed}  {th}")


def format_summary(summary: Mapping[str, Any]) -> list[str]:
    """Human-readable lines of a drive summary."""
    tm = summary["timing"]
    tel = summary["telemetry"]
    lines = [
        f"rig drive: {summary['outcome']}: {summary['rows']} cycles over "
        f"{summary['t_last_s']:.3f} s at {summary['rate_hz']:g} Hz -> {summary['log']}"
    ]
    if tm["period_ms"]:
        p, lt = tm["period_ms"], tm["start_late_ms"]
        lines.append(
            f"  loop period p50 {p['p50']:.3f} ms, p99 {p['p99']:.3f} ms, "
            f"max {p['max']:.3f} ms; start jitter p50 {lt['p50']:.3f} ms, "
            f"p99 {lt['p99']:.3f} ms, max {lt['max']:.3f} ms; "
            f"missed deadlines {tm['missed_deadlines']}"
        )
    if tm["work_ms"]:
        w, c = tm["work_ms"], tm["work_cpu_ms"]
        lines.append(
            f"  work per cycle p50 {w['p50']:.3f} ms, p99 {w['p99']:.3f} ms, "
            f"max {w['max']:.3f} ms (CPU p50 {c['p50']:.3f} ms, p99 {c['p99']:.3f} ms)"
        )
    if tm.get("row_cpu_ms"):
        r = tm["row_cpu_ms"]
        lines.append(
            f"  log rows between cycles: CPU p50 {r['p50']:.3f} ms, p99 {r['p99']:.3f} ms; "
            f"most waiting {tm['row_backlog_max']}; scheduling {tm['realtime']}"
        )
    d = tel["decoder"]
    rate = f"{tel['rate_hz']:.1f} frames/s of rig time" if tel["rate_hz"] else "-"
    if tel.get("before_start"):
        rate += f"; {tel['before_start']} before t = 0 dropped"
    rtt = tel["round_trip_ms"]
    rtt_s = f", round trip p50 {rtt['p50']:.2f} ms p99 {rtt['p99']:.2f} ms" if rtt else ""
    lines.append(
        f"  telemetry {tel['frames']} frames ({rate}){rtt_s}; CRC failures "
        f"{d['crc_failures']}, lost {d['missed_seq']}, garbage bytes "
        f"{d['garbage_bytes']}; flags seen {', '.join(tel['flags_seen']) or '-'}"
    )
    c = summary["commands"]
    lines.append(
        f"  commands sent {c['sent']}, clipped {c['clipped']}, slew-limited "
        f"{c['slew_limited']}, NEUTRAL at the end {c['neutral_sent']}"
    )
    if summary.get("end_note"):
        lines.append(f"  end: {summary['end_note']}")
    return lines
