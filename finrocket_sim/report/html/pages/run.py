"""The pages of a run (``run``) and of a rig drive (``LOG.summary.json`` beside its log):
the figures of summary.json, the video, and the CSV columns per axis as interactive plots.
(A rig replay's page is a comparison's: compare.py.)
"""

from __future__ import annotations

import html
import json
import os
from pathlib import Path

from finrocket_sim.report.html.document import Page, cell, fmt, number_cell, pointer
from finrocket_sim.report.html.pages.common import (
    final_of,
    json_rows,
    line,
    page_json,
    plot_frame,
    read_json,
)
from finrocket_sim.report.html.series import read_columns

__all__ = ["AXIS_COLUMNS", "DRIVE_FORMAT", "drive_log_of", "drive_page", "run_page",
           "verdict_drive", "verdict_run"]


#: the columns of one axis in the run CSVs (runs/trajectory.py, runs/closed_loop.py)
AXIS_COLUMNS = {
    "pitch": {"angle": "theta_deg", "rate": "thetadot_deg_s", "body": "q_deg_s",
              "ref": "ref_theta_deg", "err": "err_theta_deg", "cmd": "U_theta_deg",
              "label": "θ", "rate_label": "θ̇"},
    "yaw": {"angle": "psi_deg", "rate": "psidot_deg_s", "body": "r_deg_s",
            "ref": "ref_psi_deg", "err": "err_psi_deg", "cmd": "U_psi_deg",
            "label": "ψ", "rate_label": "ψ̇"},
    "roll": {"angle": "phi_deg", "rate": "phidot_deg_s", "body": "p_deg_s",
             "ref": "ref_phidot_deg_s", "err": "err_phidot_deg_s", "cmd": "U_phi_deg",
             "label": "φ", "rate_label": "φ̇"},
}
FIN_COMMANDS = [f"delta{i}_deg" for i in range(1, 5)]
FIN_ANGLES = [f"fin{i}_deg" for i in range(1, 5)]
AIR = ["air_speed_m_s", "wind_v_m_s", "wind_w_m_s"]


def verdict_run(folder: Path) -> str:
    s = read_json(folder / "summary.json")
    comp = s.get("comparison")
    if comp:
        parts = []
        for model, axes in comp["models"].items():
            for axis, signals in axes.items():
                signal = s["backends"][comp["reference"]]["axes"][axis]["signal"]
                c = signals.get(signal, {})
                if c.get("excited") and c.get("nrmse_fit_pct") is not None:
                    parts.append(f"{model} vs {comp['reference']} {axis} fit "
                                 f"{fmt(c['nrmse_fit_pct'], 3)} %")
        if parts:
            return "; ".join(parts)
    for name, b in s["backends"].items():
        for axis, a in b["axes"].items():
            if a.get("excited"):
                return f"{name} {axis} peak {fmt(a['peak'])} {a['unit']}"
    return f"{', '.join(s['backends'])}: no axis excited"


def run_page(page: Page, folder: Path, man: dict | None) -> None:
    s = page_json(page, folder, "summary.json")
    if s is None:
        return
    page.section("The run", "run")
    facts = [("scenario", s.get("scenario")), ("preset", s.get("preset")),
             ("config", s.get("config")), ("duration [s]", s.get("duration_s")),
             ("sample rate [Hz]", s.get("sample_rate_hz")), ("seed", s.get("seed")),
             ("mean air speed [m/s]", s.get("mean_air_speed_m_s"))]
    keys = ["scenario", "preset", "config", "duration_s", "sample_rate_hz", "seed",
            "mean_air_speed_m_s"]
    page.table(["what", "value"],
               [[cell(k), number_cell(v, pointer("summary.json", key))
                 if isinstance(v, (int, float))
                 else cell(str(v))] for (k, v), key in zip(facts, keys, strict=True)])

    page.section("Step figures per backend and axis", "metrics")
    head = ["backend", "axis", "signal", "peak", "peak time [s]", "steady state",
            "overshoot [%]", "rise time [s]", "settling time [s]"]
    rows, classes = [], []
    for name, b in s["backends"].items():
        for axis, a in b["axes"].items():
            k = pointer("summary.json", "backends", name, "axes", axis)
            rows.append([cell(name), cell(axis), cell(f"{a['signal']}")]
                        + [number_cell(a.get(f), pointer(k, f)) for f in
                           ("peak", "peak_time_s", "steady_state", "overshoot_pct",
                            "rise_time_s", "settling_time_s")])
            classes.append("" if a.get("excited") else "off")
    page.table(head, rows, row_class=classes)
    page.text("Grey rows: axes the run did not excite (no step figures).", "note")

    comp = s.get("comparison")
    if comp:
        page.section(f"Differences against {comp['reference']}", "differences")
        rows, classes = [], []
        for model, axes in comp["models"].items():
            for axis, signals in axes.items():
                for col, c in signals.items():
                    k = pointer("summary.json", "comparison", "models", model, axis, col)
                    rows.append([cell(model), cell(axis), cell(col), cell(c.get("unit", ""))]
                                + [number_cell(c.get(f), pointer(k, f)) for f in
                                   ("nrmse_fit_pct", "peak_error", "rms_error")])
                    classes.append("" if c.get("excited") else "off")
        page.table(["model", "axis", "signal", "unit", "NRMSE fit [%]", "peak error",
                    "RMS error"], rows, row_class=classes)

    _sweep_run_section(page, s)
    _video_section(page, folder, s)
    _run_plots(page, folder, list(s["backends"]), s)

    tracking = {n: b["tracking"] for n, b in s["backends"].items() if b.get("tracking")}
    if tracking:
        page.section("Reference tracking (closed loop)", "tracking")
        fields = ("reference_final", "steady_state", "steady_state_error", "max_abs_error",
                  "rms_error", "overshoot_pct", "settling_time_s")
        rows = []
        for name, axes in tracking.items():
            for axis, tr in axes.items():
                k = pointer("summary.json", "backends", name, "tracking", axis)
                rows.append([cell(name), cell(axis), cell(tr.get("unit", ""))]
                            + [number_cell(tr.get(f), pointer(k, f)) for f in fields])
        page.table(["backend", "axis", "unit", "reference final", "steady state",
                    "steady-state error", "max |error|", "RMS error", "overshoot [%]",
                    "settling time [s]"], rows)

    notes = [(n, note) for n, b in s["backends"].items() for note in b.get("notes", [])]
    page.section("What each backend models and leaves out", "notes")
    rows = []
    for name, b in s["backends"].items():
        for k, v in (b.get("meta") or {}).items():
            rows.append([cell(name), cell(k), cell(json.dumps(v) if isinstance(v, (dict, list))
                                                   else fmt(v))])
    page.table(["backend", "setting", "value"], rows)
    for name, note in notes:
        page.text(f"{name}: {note}", "note")


def _sweep_run_section(page: Page, s: dict) -> None:
    """``sweep --only``: which run of which sweep, and the sweep's results row of it."""
    one = s.get("sweep_run")
    if not one:
        return
    page.section(f"Run {one.get('run')} of the sweep {one.get('sweep')} "
                 f"({one.get('runs')} runs)", "sweep-run")
    page.text(f"Its rig drawn exactly as in the sweep ({one.get('source')}): the row of "
              "results.csv the sweep gives run "
              f"{one.get('run')}, as this command computed it.", "note")
    at = pointer("summary.json", "sweep_run", "results_row")
    page.table(["column", "value"],
               [[cell(k), number_cell(v, pointer(at, k)) if not isinstance(v, str)
                 else cell(v)] for k, v in (one.get("results_row") or {}).items()])


def _video_section(page: Page, folder: Path, s: dict) -> None:
    """The run's video: inside the folder by its path there; elsewhere by its path
    relative to the folder (the page works while the two stay where they are); where it
    cannot be found, where it was written."""
    video = s.get("video")
    if not video:
        return
    page.section("Video", "video")
    if video.get("error"):
        page.text(f"The video was not made: {video['error']}", "bad")
        return
    path = Path(video["path"])
    final = Path(os.path.abspath(final_of(folder)))
    where = Path(os.path.abspath(path))  # as the command was given it, from here
    inner = [Path(path.name)]
    if where.is_relative_to(final):
        inner.insert(0, where.relative_to(final))
    href = next((c.as_posix() for c in inner if (folder / c).is_file()), None)
    note = ""
    if href is None and where.is_file():
        href = Path(os.path.relpath(where, final)).as_posix()
        note = f" Written outside this folder, to {where}: linked by its relative path {href}."
    if href is None:
        page.text(f"The video was written outside this folder, to {video['path']}, and is "
                  "not there now (seen from where the page was built).", "note")
        return
    page.video(href)
    page.text(f"{video.get('frames')} frames, {video.get('width')}x{video.get('height')} at "
              f"{fmt(video.get('fps'))} fps, camera {video.get('camera')}.{note}", "note")


def _run_plots(page: Page, folder: Path, backends: list[str], s: dict) -> None:
    data = {}
    for name in backends:
        try:
            data[name] = read_columns(folder / f"{name}.csv")
        except (OSError, ValueError) as exc:
            page.text(f"{name}.csv could not be read: {exc}", "bad")
    if not data:
        return
    for axis, cols in AXIS_COLUMNS.items():
        excited = any(s["backends"][n]["axes"].get(axis, {}).get("excited") for n in data)
        page.section(f"{axis.capitalize()}" + ("" if excited else " (not excited)"), axis)
        page.add('<div class="grid">')
        for what, label in (("angle", cols["label"]), ("rate", cols["rate_label"])):
            col = cols[what]
            unit = "deg/s" if col.endswith("_deg_s") else "deg"
            traces = [line(d["t_s"], d[col], name) for name, d in data.items() if col in d]
            for name, d in data.items():
                ref = cols["ref"]
                if what == "angle" and ref in d and not ref.endswith("_deg_s"):
                    traces.append(line(d["t_s"], d[ref], f"reference ({name})", dash="dash"))
                    break
                if what == "rate" and ref in d and ref.endswith("_deg_s"):
                    traces.append(line(d["t_s"], d[ref], f"reference ({name})", dash="dash"))
                    break
            if traces:
                page.plot(traces, plot_frame(f"{axis}: {col}", f"{label} [{unit}]"))
        errors = [line(d["t_s"], d[cols["err"]], f"error ({name})")
                  for name, d in data.items() if cols["err"] in d]
        errors += [line(d["t_s"], d[cols["cmd"]], f"command {cols['cmd']} ({name})",
                         dash="dot") for name, d in data.items() if cols["cmd"] in d]
        if errors:
            page.plot(errors, plot_frame(f"{axis}: tracking error and channel command", "[deg]"))
        page.add("</div>")
    page.section("Fins", "fins")
    page.add('<div class="grid">')
    traces = [line(d["t_s"], d[c], f"{c} ({name})") for name, d in data.items()
              for c in FIN_COMMANDS if c in d]
    if traces:
        page.plot(traces, plot_frame("fin commands δ1..δ4", "δ [deg]"))
    traces = [line(d["t_s"], d[c], f"{c} ({name})") for name, d in data.items()
              for c in FIN_ANGLES if c in d]
    if traces:
        page.plot(traces, plot_frame("fin angles (servo output)", "fin [deg]"))
    traces = [line(d["t_s"], d[c], f"{c} ({name})") for name, d in data.items()
              for c in AIR if c in d]
    if traces:
        page.plot(traces, plot_frame("air speed and wind", "[m/s]"))
    page.add("</div>")


#: the format line of a drive run's summary (rig/drive/summary.py)
DRIVE_FORMAT = "finrocket-rig-drive-summary 1"
TIMING = ("period_ms", "start_late_ms", "work_ms", "work_cpu_ms", "row_cpu_ms")
LINK = (("telemetry", "age_ms"), ("telemetry", "round_trip_ms"))


def drive_log_of(summary_file: Path) -> Path:
    """The rig log a drive summary (``LOG.summary.json``) belongs to."""
    return summary_file.with_name(summary_file.name.removesuffix(".summary.json"))


def verdict_drive(summary_file: Path) -> str:
    s = read_json(summary_file)
    late = ((s.get("timing") or {}).get("start_late_ms") or {}).get("p99")
    return (f"{s['outcome']}: {s['rows']} cycles at {fmt(s.get('rate_hz'))} Hz, start late "
            f"p99 {fmt(late, 3)} ms, {s['timing'].get('missed_deadlines')} missed deadlines")


def drive_page(page: Page, summary_file: Path) -> None:
    s = read_json(summary_file)
    name = summary_file.name
    page.section("The run", "run")
    facts = ("outcome", "message", "scenario", "device", "codec", "started_utc", "rate_hz",
             "duration_s", "rows", "t_last_s", "values_clipped_rows", "link_alive_at_end")
    page.table(["what", "value"],
               [[cell(k), number_cell(s.get(k), pointer(name, k))
                 if isinstance(s.get(k), (int, float)) and not isinstance(s.get(k), bool)
                 else cell(str(s.get(k)))] for k in facts if k in s])
    page.section("Loop timing [ms]", "timing")
    stats = ("p50", "p99", "min", "max", "mean")
    timing = s.get("timing") or {}
    rows = [[cell(k)] + [number_cell((timing.get(k) or {}).get(f), pointer(name, "timing", k, f))
                         for f in stats] for k in TIMING if timing.get(k)]
    rows += [[cell(f"{a}.{k}")] + [number_cell(((s.get(a) or {}).get(k) or {}).get(f),
                                               pointer(name, a, k, f)) for f in stats]
             for a, k in LINK if (s.get(a) or {}).get(k)]
    page.table(["figure", *stats], rows)
    page.text(timing.get("note", ""), "note")
    page.text(f"missed deadlines {timing.get('missed_deadlines')}; scheduling: "
              f"{timing.get('realtime')}", "note")
    for part in ("telemetry", "commands"):
        prow: list = []
        json_rows({k: v for k, v in (s.get(part) or {}).items()
                    if k not in ("age_ms", "round_trip_ms")}, part, pointer(name, part), prow)
        page.add(f"<h3>{html.escape(part)}</h3>")
        page.table(["key", "value"], prow)
    log = drive_log_of(summary_file)
    try:
        cols = read_columns(log)
    except (OSError, ValueError) as exc:
        page.text(f"The rig log {log.name} could not be read: {exc}", "bad")
        return
    if "t_s" not in cols:
        return
    t = cols["t_s"]
    page.section("The rig and the models per axis", "axes")
    page.add('<div class="grid">')
    for axis, c in AXIS_COLUMNS.items():
        for base, unit in ((c["angle"], "deg"), (c["body"], "deg/s")):
            names = [n for n in cols if n == base or n.endswith("_" + base)]
            if names:
                page.plot([line(t, cols[n], n, **({} if n == base else {"dash": "dash"}))
                           for n in names], plot_frame(f"{axis}: {base}", f"[{unit}]"))
    fins = [n for n in cols if n.startswith("delta")]
    if fins:
        page.plot([line(t, cols[n], n) for n in fins], plot_frame("fins", "δ [deg]"))
    page.add("</div>")
