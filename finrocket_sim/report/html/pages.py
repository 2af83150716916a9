"""The page of one output folder, made from the files its command wrote.

Every figure a page states is read from the folder's files (``summary.json``, the CSVs,
the JSON reports, ``manifest.json``); nothing is recomputed. The plots are drawn from the
CSVs (long records decimated for display, `series.decimate`, which keeps every peak); the
PNG figures a command made are shown as they are where an interactive plot would add
nothing.

One builder per kind of output, chosen by the command named in the folder's manifest;
every page ends with the inputs that made the output (paths and SHA-256), the version and
the command line, and the list of files.
"""

from __future__ import annotations

import hashlib
import html
import json
import shlex
from pathlib import Path

import numpy as np

from finrocket_sim.core.outputs import MANIFEST, read_manifest
from finrocket_sim.report.html.document import (
    Page,
    cell,
    fmt,
    link_cell,
    number_cell,
    pointer,
)
from finrocket_sim.report.html.series import decimate, read_columns

__all__ = ["DRIVE_FORMAT", "REPORT", "build_drive_page", "build_page", "drive_log_of",
           "output_kind", "verdict"]

#: the page's file name in every output folder
REPORT = "report.html"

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


# -- what an output is -------------------------------------------------------------------
def output_kind(folder: Path) -> tuple[str, dict | None]:
    """(command, manifest) of an output folder: the command its manifest names; a sweep's
    folder (its own manifest of chunks) is ``sweep``; '' for a folder of neither."""
    man = read_manifest(folder)
    if man is not None:
        return str(man.get("command", "")), man
    try:
        doc = json.loads((folder / MANIFEST).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return "", None
    if isinstance(doc, dict) and "sweep" in doc and (folder / "summary.json").is_file():
        return "sweep", None
    return "", None


def _read_json(path: Path):
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None


def verdict(folder: Path, command: str) -> str:
    """One line saying what the output found (the index and the page's header)."""
    try:
        if command == "rig drive":
            return _verdict_drive(folder)
        return _VERDICTS.get(command, _verdict_files)(folder)
    except (KeyError, TypeError, ValueError, AttributeError, IndexError):
        return "(its summary could not be read)"


def _fits(models: dict, reference: str) -> list[str]:
    return [f"{model} vs {reference} {axis} fit {fmt(c.get('nrmse_fit_pct'), 3)} %"
            for model, axes in models.items() for axis, c in axes.items()
            if c.get("nrmse_fit_pct") is not None]


def _verdict_run(folder: Path) -> str:
    s = _read_json(folder / "summary.json")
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


def _verdict_compare(folder: Path) -> str:
    t = _read_json(folder / "table.json")
    ref = t["reference"]["label"]
    parts = [f"{m} vs {ref} {axis} fit {fmt(c.get('nrmse_fit_pct'), 3)} %"
             for axis, a in t["axes"].items() for m, c in a["models"].items()
             if c.get("nrmse_fit_pct") is not None]
    return "; ".join(parts) or "no axis compared"


def _verdict_paper(folder: Path) -> str:
    t = _read_json(folder / "paper_table.json")
    parts = []
    for axis, a in t["experiment"]["axes"].items():
        best = max(a["models"].items(), key=lambda kv: kv[1].get("peak_score_pct") or -1e9)
        parts.append(f"{axis}: {best[0]} peak {fmt(best[1]['peak_score_pct'], 3)} % of "
                     "the paper's")
    return "; ".join(parts)


def _verdict_sweep(folder: Path) -> str:
    s = _read_json(folder / "summary.json")
    targets = s.get("targets")
    if targets:
        return (f"{targets['met']} of {targets['runs']} rigs meet the targets "
                f"({s['diverged']} diverged)")
    return f"{s['runs']} runs, {s['diverged']} diverged"


def _verdict_design(folder: Path) -> str:
    d = _read_json(folder / "design.json")
    worst = None
    for plant, p in d["plants"].items():
        for loop, m in p["loops"].items():
            if m.get("pm_deg") is not None and (worst is None or m["pm_deg"] < worst[0]):
                worst = (m["pm_deg"], m.get("gm_db"), plant, loop)
    if worst is None:
        return "no loop margins"
    return (f"smallest phase margin {fmt(worst[0], 3)} deg ({worst[2]} {worst[3]}, gain "
            f"margin {fmt(worst[1], 3)} dB)")


def _verdict_envelope(folder: Path) -> str:
    env = _read_json(folder / "envelope.json")
    worst = min(((f, cfg, ch) for cfg, chans in env["results"].items()
                 for ch, r in chans.items() for row in r["fit_pct"] for f in row
                 if f is not None), default=None)
    if worst is None:
        return "no fit defined on the grid"
    return (f"lowest linear-vs-nonlinear fit {fmt(worst[0], 3)} % ({worst[1]}, {worst[2]}) "
            f"over {len(env['amplitudes_deg'])} amplitudes x {len(env['speeds_m_s'])} speeds")


def _verdict_identify(folder: Path) -> str:
    ident = _read_json(folder / "identify.json")
    if ident is not None:
        return (f"{len(ident['estimates'])} parameter(s) identified; cost "
                f"{fmt(ident['cost_before'], 3)} -> {fmt(ident['cost_after'], 3)}")
    obs = _read_json(folder / "paper_consistency.json")["observations"]
    met = sum(1 for o in obs if o.get("within_10pct"))
    return f"{met} of {len(obs)} of the paper's observations met within 10 %"


def _verdict_analyze(folder: Path) -> str:
    preset = (read_manifest(folder) or {}).get("settings", {}).get("preset") or folder.name
    figures = [p.stem.replace("_", " ") for p in sorted(folder.glob("*.png"))]
    return f"preset {preset}: {', '.join(figures) or 'no figures'}"


def _verdict_files(folder: Path) -> str:
    figures = sorted(p.name for p in folder.glob("*.png"))
    reports = sorted(p.name for p in folder.glob("*.json") if p.name != MANIFEST)
    what = ", ".join(reports + figures[:4]) or "no figures"
    return what if len(what) < 120 else what[:117] + "..."


_VERDICTS = {"run": _verdict_run, "compare": _verdict_compare, "rig replay": _verdict_compare,
             "compare --paper": _verdict_paper, "sweep": _verdict_sweep,
             "design": _verdict_design, "envelope": _verdict_envelope,
             "identify": _verdict_identify, "analyze": _verdict_analyze,
             "linearize": _verdict_analyze}


# -- pieces every page has ---------------------------------------------------------------
def _line(t, y, name: str, **style) -> dict:
    td, yd = decimate(t, y)
    trace = {"type": "scatter", "mode": "lines", "name": name, "x": td, "y": yd}
    if style:
        trace["line"] = style
    return trace


def _layout(title: str, ylabel: str, xlabel: str = "t [s]") -> dict:
    return {"title": {"text": title, "font": {"size": 14}},
            "xaxis": {"title": {"text": xlabel}}, "yaxis": {"title": {"text": ylabel}},
            "hovermode": "x", "legend": {"orientation": "h", "y": -0.28},
            "margin": {"l": 60, "r": 20, "t": 36, "b": 70}}


def _inputs_section(page: Page, folder: Path, man: dict | None) -> None:
    page.section("Inputs and version", "inputs")
    if man is None:
        page.text(f"No {MANIFEST} of the output format here: the inputs are not recorded.",
                  "note")
        return
    argv = man.get("argv") or []
    rows = [[cell("command"), cell(f"finrocket-sim {man.get('command', '')}")],
            [cell("command line"), _code(shlex.join(["finrocket-sim", *argv]))],
            [cell("version"), cell(str(man.get("version", "-")))],
            [cell("written (UTC)"), cell(str(man.get("written_utc", "-")))]]
    for k, v in (man.get("settings") or {}).items():
        rows.append([cell(f"setting {k}"), cell(json.dumps(v))])
    page.table(["what", "value"], rows)
    inputs = man.get("inputs") or []
    if inputs:
        page.table(["input file", "SHA-256"],
                   [[cell(str(e.get("path", ""))), _code(e.get("sha256", "unreadable"))]
                    for e in inputs])


def _code(text: str) -> str:
    return f"<td><code>{html.escape(text)}</code></td>"


def _files_section(page: Page, folder: Path, man: dict | None) -> None:
    page.section("Files", "files")
    listed = {e["name"]: e for e in (man or {}).get("files", []) if isinstance(e, dict)}
    names = sorted(set(listed) | {p.relative_to(folder).as_posix() for p in folder.rglob("*")
                                  if p.is_file() and not p.name.startswith(".")
                                  and p.parent == folder})
    rows = []
    for name in names:
        if name == REPORT:
            continue
        e = listed.get(name, {})
        size = e.get("bytes")
        if size is None and (folder / name).is_file():
            size = (folder / name).stat().st_size
        rows.append([link_cell(name, name), number_cell(size)])
    page.table(["file", "bytes"], rows)


def _figures(page: Page, folder: Path, names: list[str], heading: str | None = None) -> None:
    present = [n for n in names if (folder / n).is_file()]
    if not present:
        return
    if heading:
        page.add(f"<h3>{html.escape(heading)}</h3>")
    page.add('<div class="grid">')
    for name in present:
        page.image(name, name)
    page.add("</div>")


def _json_rows(doc, label: str, key: str, rows: list, limit: int = 600) -> None:
    """Rows (key, value) of a JSON document's leaves; long lists and matrices summarised.
    ``label``: the dotted name shown; ``key``: the pointer to the same place."""
    if len(rows) >= limit:
        return
    if isinstance(doc, dict):
        for k, v in doc.items():
            _json_rows(v, f"{label}.{k}" if label else str(k), pointer(key, k), rows, limit)
        return
    if isinstance(doc, list):
        if doc and all(isinstance(v, list) for v in doc):
            rows.append([cell(label), cell(f"{len(doc)} x {len(doc[0])} matrix")])
        elif len(doc) <= 8 and all(not isinstance(v, (dict, list)) for v in doc):
            rows.append([cell(label), cell(", ".join(fmt(v) for v in doc) or "(none)")])
        elif all(isinstance(v, dict) for v in doc) and len(doc) <= 20:
            for i, v in enumerate(doc):
                _json_rows(v, f"{label}[{i}]", pointer(key, i), rows, limit)
        else:
            rows.append([cell(label), cell(f"list of {len(doc)}")])
        return
    if isinstance(doc, (int, float)) and not isinstance(doc, bool):
        rows.append([cell(label), number_cell(doc, key)])
    else:
        rows.append([cell(label), cell(fmt(doc) if doc is not None else "-")])


def _json_section(page: Page, folder: Path, skip: tuple[str, ...] = ()) -> None:
    for path in sorted(folder.glob("*.json")):
        if path.name in (MANIFEST, *skip):
            continue
        doc = _read_json(path)
        if doc is None:
            continue
        rows: list = []
        _json_rows(doc, "", pointer(path.name), rows)
        page.section(path.name, path.stem)
        page.table(["key", "value"], rows, scroll=len(rows) > 40)


# -- run ---------------------------------------------------------------------------------
def _run_page(page: Page, folder: Path, man: dict | None) -> None:
    s = _read_json(folder / "summary.json")
    if s is None:
        page.text("summary.json is missing or unreadable.", "bad")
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


def _video_section(page: Page, folder: Path, s: dict) -> None:
    video = s.get("video")
    if not video:
        return
    page.section("Video", "video")
    if video.get("error"):
        page.text(f"The video was not made: {video['error']}", "bad")
        return
    path = Path(video["path"])
    inside = next((c for c in (folder / path.name, folder / path) if c.is_file()), None)
    if inside is None:
        page.text(f"The video was written outside this folder: {video['path']}", "note")
        return
    page.video(inside.relative_to(folder).as_posix())
    page.text(f"{video.get('frames')} frames, {video.get('width')}x{video.get('height')} at "
              f"{fmt(video.get('fps'))} fps, camera {video.get('camera')}", "note")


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
            traces = [_line(d["t_s"], d[col], name) for name, d in data.items() if col in d]
            for name, d in data.items():
                ref = cols["ref"]
                if what == "angle" and ref in d and not ref.endswith("_deg_s"):
                    traces.append(_line(d["t_s"], d[ref], f"reference ({name})", dash="dash"))
                    break
                if what == "rate" and ref in d and ref.endswith("_deg_s"):
                    traces.append(_line(d["t_s"], d[ref], f"reference ({name})", dash="dash"))
                    break
            if traces:
                page.plot(traces, _layout(f"{axis}: {col}", f"{label} [{unit}]"))
        errors = [_line(d["t_s"], d[cols["err"]], f"error ({name})")
                  for name, d in data.items() if cols["err"] in d]
        errors += [_line(d["t_s"], d[cols["cmd"]], f"command {cols['cmd']} ({name})",
                         dash="dot") for name, d in data.items() if cols["cmd"] in d]
        if errors:
            page.plot(errors, _layout(f"{axis}: tracking error and channel command", "[deg]"))
        page.add("</div>")
    page.section("Fins", "fins")
    page.add('<div class="grid">')
    traces = [_line(d["t_s"], d[c], f"{c} ({name})") for name, d in data.items()
              for c in FIN_COMMANDS if c in d]
    if traces:
        page.plot(traces, _layout("fin commands δ1..δ4", "δ [deg]"))
    traces = [_line(d["t_s"], d[c], f"{c} ({name})") for name, d in data.items()
              for c in FIN_ANGLES if c in d]
    if traces:
        page.plot(traces, _layout("fin angles (servo output)", "fin [deg]"))
    traces = [_line(d["t_s"], d[c], f"{c} ({name})") for name, d in data.items()
              for c in AIR if c in d]
    if traces:
        page.plot(traces, _layout("air speed and wind", "[m/s]"))
    page.add("</div>")


# -- compare, rig replay -----------------------------------------------------------------
TABLE_ROWS = (("Yhat_p", "model peak Ŷp"), ("Y_p", "reference peak Yp"),
              ("Yhat_s", "model steady state Ŷs"), ("Y_s", "reference steady state Ys"),
              ("e_p", "peak error ep"), ("e_m", "RMS error em"),
              ("fit_mean_pct", "fit, mean [%]"), ("fit_low_pct", "fit, low [%]"),
              ("nrmse_fit_pct", "NRMSE fit [%]"))


def _compare_page(page: Page, folder: Path, man: dict | None) -> None:
    t = _read_json(folder / "table.json")
    if t is None:
        page.text("table.json is missing or unreadable.", "bad")
        return
    ref = t["reference"]
    page.section("Table 1", "table1")
    page.text(f"Reference Y: {ref['label']} ({ref.get('kind')}, {ref.get('source')}); grid: "
              f"{t['grid'].get('n_samples')} samples over [{fmt(t['grid'].get('t_start_s'))}, "
              f"{fmt(t['grid'].get('t_end_s'))}] s.")
    for axis, a in t["axes"].items():
        models = list(a["models"])
        page.add(f"<h3>{html.escape(axis)} ({html.escape(a['signal'])}, "
                 f"{html.escape(a['unit'])})</h3>")
        rows = [[cell(label)] + [number_cell(a["models"][m].get(key),
                                             pointer("table.json", "axes", axis, "models", m, key))
                                 for m in models] for key, label in TABLE_ROWS]
        page.table(["quantity", *models], rows)
        for note in a.get("notes", []):
            page.text(note, "note")
    for note in t.get("notes", []):
        page.text(note, "note")
    defs = t.get("definitions") or {}
    if defs:
        page.table(["symbol", "definition"], [[cell(k), cell(v)] for k, v in defs.items()])
    page.section("Fig. 7: the models over the reference", "fig7")
    _compare_overlays(page, folder, t, man)
    _figures(page, folder, sorted(p.name for p in folder.glob("*.png")), "Figures")


def _source(folder: Path, source: str | None, hashes: set[str]) -> Path | None:
    """A source file named in table.json, as given or from the tree above the output,
    and only the very file compared: its SHA-256 one the manifest recorded (``hashes``;
    a file that changed since, or another file of the same name, is not shown)."""
    if not source or not hashes:
        return None
    p = Path(source)
    for candidate in (p, *(base / p for base in folder.parents)):
        try:
            if candidate.is_file() and _sha256(candidate) in hashes:
                return candidate
        except OSError:
            continue
    return None


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _compare_overlays(page: Page, folder: Path, t: dict, man: dict | None) -> None:
    entries = [t["reference"], *t["models"]]
    hashes = {e["sha256"] for e in (man or {}).get("inputs", []) if e.get("sha256")}
    data = {}
    for e in entries:
        path = _source(folder, e.get("source"), hashes)
        if path is None:
            continue
        try:
            cols = read_columns(path)
        except (OSError, ValueError):
            continue
        if "t_s" in cols:
            data[e["label"]] = cols
    if len(data) < 2:
        page.text("The compared files are not where table.json names them, or changed "
                  "since (their SHA-256 is not the manifest's): the figures below are the "
                  "command's own.", "note")
        return
    page.add('<div class="grid">')
    for axis, a in t["axes"].items():
        col = a["signal"]
        traces = [_line(d["t_s"], d[col], label, **({"dash": "dash"}
                                                     if label == t["reference"]["label"] else {}))
                  for label, d in data.items() if col in d]
        if traces:
            page.plot(traces, _layout(f"{axis}: {col}", f"[{a['unit']}]"))
    page.add("</div>")


# -- sweep -------------------------------------------------------------------------------
def _sweep_page(page: Page, folder: Path, man: dict | None) -> None:
    s = _read_json(folder / "summary.json")
    if s is None:
        page.text("summary.json is missing or unreadable.", "bad")
        return
    page.section("The sweep", "sweep")
    facts = ["runs", "diverged", "wall_s", "runs_per_s", "steps_per_s", "where"]
    page.table(["what", "value"],
               [[cell(k), number_cell(s.get(k), pointer("summary.json", k))
                 if isinstance(s.get(k), (int, float)) else cell(str(s.get(k)))]
                for k in facts if k in s])
    command = shlex.join(["finrocket-sim", "sweep", str(s.get("source", "")), "--runs",
                          str(s.get("runs"))])
    page.add(f"<p>Reproduce: <code id=\"reproduce\">{html.escape(command)}</code></p>")
    page.text("Every run's values are drawn up front by one generator seeded in the sweep "
              "file, per quantity over all runs: run k of the table is run k of this command "
              "line (with the same --runs), bit for bit.", "note")
    targets = (s.get("targets") or {}).get("targets")
    if targets:
        page.section("Targets", "targets")
        at = pointer("summary.json", "targets", "targets")
        rows = [[cell(m), number_cell(v.get("limit"), pointer(at, m, "limit")),
                 cell("|value|" if v.get("absolute") else "value"),
                 number_cell(v.get("met"), pointer(at, m, "met")),
                 number_cell(v.get("fraction_met"), pointer(at, m, "fraction_met"))]
                for m, v in targets.items()]
        page.table(["metric", "limit", "bounds", "runs meeting it", "fraction"], rows)
    page.section("Metrics over the runs", "metrics")
    stats = ("mean", "std", "p5", "p50", "p95", "n")
    rows = [[cell(m)] + [number_cell((v or {}).get(f), pointer("summary.json", "metrics", m, f))
                         for f in stats] for m, v in s.get("metrics", {}).items()]
    page.table(["metric", *stats], rows)
    try:
        cols = read_columns(folder / "results.csv")
    except (OSError, ValueError) as exc:
        page.text(f"results.csv could not be read: {exc}", "bad")
        cols = {}
    metrics = [m for m in s.get("metrics", {}) if m in cols]
    if metrics:
        page.section("Histograms", "histograms")
        page.add('<div class="grid">')
        for m in metrics:
            layout = _layout(m, "runs", m)
            limit = (targets or {}).get(m, {}).get("limit")
            if limit is not None:
                layout["shapes"] = [{"type": "line", "xref": "x", "yref": "paper",
                                     "x0": limit, "x1": limit, "y0": 0, "y1": 1,
                                     "line": {"color": "#a01010", "dash": "dash"}}]
                layout["title"]["text"] = f"{m} (target {fmt(limit)})"
            page.plot([{"type": "histogram", "x": cols[m], "name": m}], layout,
                      height=280)
        page.add("</div>")
    _figures(page, folder, ["envelope.png", "scatter.png"], "Envelope and scatter")
    sampled = s.get("sampled") or {}
    if sampled:
        page.section("What varied", "sampled")
        page.table(["quantity", "mean", "std"],
                   [[cell(k), number_cell(v.get("mean"), pointer("summary.json", "sampled", k,
                                                                 "mean")),
                     number_cell(v.get("std"), pointer("summary.json", "sampled", k, "std"))]
                    for k, v in sampled.items()])
    if cols:
        page.section("Runs (click a heading to sort)", "runs")
        names = list(cols)
        n = len(cols[names[0]])
        diverged = cols.get("diverged")
        rows = [[number_cell(_plain(cols[c][i])) for c in names] for i in range(n)]
        classes = ["bad" if diverged is not None and diverged[i] else "" for i in range(n)]
        page.table(names, rows, sortable=True, row_class=classes, scroll=True)


def _plain(v: float):
    """A CSV number as an int when it is one (run index, a flag), else the float."""
    return int(v) if float(v).is_integer() and abs(v) < 2**53 else float(v)


# -- design ------------------------------------------------------------------------------
MARGINS = (("pm_deg", "phase margin [deg]"), ("wc_rad_s", "crossover [rad/s]"),
           ("gm_db", "gain margin [dB]"), ("wpc_rad_s", "phase crossover [rad/s]"),
           ("dm_ms", "delay margin [ms]"), ("peak_sensitivity", "peak sensitivity"),
           ("disk_alpha", "disk margin α"))


def _design_page(page: Page, folder: Path, man: dict | None) -> None:
    d = _read_json(folder / "design.json")
    if d is None:
        page.text("design.json is missing or unreadable.", "bad")
        return
    page.section("Margins per loop", "margins")
    rows = []
    for plant, p in d.get("plants", {}).items():
        for loop, m in p.get("loops", {}).items():
            k = pointer("design.json", "plants", plant, "loops", loop)
            rows.append([cell(plant), cell(loop)]
                        + [number_cell(m.get(f), pointer(k, f)) for f, _ in MARGINS])
    page.table(["plant", "loop", *(label for _, label in MARGINS)], rows)
    plants = d.get("plants", {})
    disks = {n: p["disk"] for n, p in plants.items() if isinstance(p.get("disk"), dict)}
    if disks:
        page.section("Disk margins (all loops at once)", "disk")
        fields = (("alpha", "α"), ("gm_db", "gain margin [dB]"), ("pm_deg", "phase margin [deg]"),
                  ("w_rad_s", "at [rad/s]"))
        page.table(["plant", *(label for _, label in fields), "peak input sensitivity",
                    "stable", "largest |pole|"],
                   [[cell(n)] + [number_cell(m.get(f), pointer("design.json", "plants", n, "disk",
                                                               f)) for f, _ in fields]
                    + [number_cell(plants[n].get("peak_input_sensitivity"),
                                   pointer("design.json", "plants", n, "peak_input_sensitivity")),
                       cell("yes" if plants[n].get("stable") else "no",
                            "" if plants[n].get("stable") else "bad"),
                       number_cell(plants[n].get("max_pole_magnitude"),
                                   pointer("design.json", "plants", n, "max_pole_magnitude"))]
                    for n, m in disks.items()])
    poles = {n: p["closed_loop_poles"] for n, p in plants.items() if p.get("closed_loop_poles")}
    if poles:
        page.section("Closed-loop poles (z-plane)", "poles")
        circle = np.linspace(0, 2 * np.pi, 361)
        traces = [{"type": "scatter", "mode": "lines", "name": "unit circle",
                   "x": np.cos(circle), "y": np.sin(circle),
                   "line": {"color": "#999", "width": 1}}]
        traces += [{"type": "scatter", "mode": "markers", "name": n,
                    "x": np.array([z[0] for z in zs]), "y": np.array([z[1] for z in zs]),
                    "marker": {"symbol": "x", "size": 8}} for n, zs in poles.items()]
        layout = _layout("closed-loop poles", "Im z", "Re z")
        layout["yaxis"]["scaleanchor"] = "x"
        page.plot(traces, layout, height=420)
    steps = [(n, axis, st) for n, p in plants.items() for axis, st in (p.get("step") or {}).items()]
    if steps:
        page.section("Linear closed-loop unit reference steps", "steps")
        fields = ("overshoot_pct", "rise_time_s", "settling_time_s", "steady_state_error",
                  "peak_command")
        page.table(["plant", "axis", "signal", "overshoot [%]", "rise time [s]",
                    "settling time [s]", "steady-state error", "peak |U| per unit"],
                   [[cell(n), cell(axis), cell(str(st.get("signal")))]
                    + [number_cell(st.get(f), pointer("design.json", "plants", n, "step", axis, f))
                       for f in fields] for n, axis, st in steps])
    page.section("Bode and Nyquist per plant", "bode")
    _figures(page, folder, sorted(p.name for p in folder.glob("*.png")))


# -- envelope ----------------------------------------------------------------------------
def _envelope_page(page: Page, folder: Path, man: dict | None) -> None:
    env = _read_json(folder / "envelope.json")
    if env is None:
        page.text("envelope.json is missing or unreadable.", "bad")
        return
    page.section("NRMSE fit of linear against nonlinear over the grid", "heatmaps")
    page.text(env.get("score", ""), "note")
    amps, speeds = env["amplitudes_deg"], env["speeds_m_s"]
    page.add('<div class="grid">')
    for cfg, chans in env["results"].items():
        for ch, r in chans.items():
            layout = _layout(f"{cfg}, {ch} ({r.get('signal')}): fit [%]", "air speed [m/s]",
                             "step amplitude [deg]")
            layout["xaxis"]["type"] = layout["yaxis"]["type"] = "category"
            page.plot([{"type": "heatmap", "x": amps, "y": speeds, "z": r["fit_pct"],
                        "zmin": 0, "zmax": 100, "colorscale": "Viridis",
                        "texttemplate": "%{z:.1f}", "hovertemplate":
                        "amplitude %{x} deg, speed %{y} m/s: fit %{z:.2f} %<extra></extra>"}],
                      layout, height=300)
    page.add("</div>")
    for cfg, chans in env["results"].items():
        for ch, r in chans.items():
            page.add(f"<h3>{html.escape(cfg)}, {html.escape(ch)}: fit [%] per air speed "
                     "(rows) and amplitude (columns)</h3>")
            rows = [[cell(f"{fmt(v)} m/s")]
                    + [number_cell(r["fit_pct"][i][j],
                                   pointer("envelope.json", "results", cfg, ch, "fit_pct", i, j))
                       for j in range(len(amps))] for i, v in enumerate(speeds)]
            page.table(["speed", *(f"{fmt(a)} deg" for a in amps)], rows)
    _figures(page, folder, ["envelope.png"], "The command's figure")


# -- identify ----------------------------------------------------------------------------
ESTIMATE_FIELDS = ("initial", "value", "ci95_half_width", "change_pct", "effective_samples")


def _identify_page(page: Page, folder: Path, man: dict | None) -> None:
    ident = _read_json(folder / "identify.json")
    if ident is None:
        _files_page(page, folder, man)
        return
    page.section("Estimates with their 95 % intervals", "estimates")
    rows = []
    for key, e in ident["estimates"].items():
        k = pointer("identify.json", "estimates", key)
        lo, hi = e["ci95"]
        rows.append([cell(key), cell(e.get("unit", ""))]
                    + [number_cell(e.get(f), pointer(k, f)) for f in ESTIMATE_FIELDS[:2]]
                    + [number_cell(lo, pointer(k, "ci95", 0)),
                       number_cell(hi, pointer(k, "ci95", 1))]
                    + [number_cell(e.get(f), pointer(k, f)) for f in ESTIMATE_FIELDS[2:]]
                    + [cell("yes" if e.get("at_bound") else "no",
                            "bad" if e.get("at_bound") else "")])
    page.table(["parameter", "unit", "initial", "estimate", "95 % low", "95 % high",
                "half width", "change [%]", "effective samples", "at a bound"], rows)
    keys, matrix = ident["correlation"]["keys"], ident["correlation"]["matrix"]
    if keys:
        page.section("Correlation of the estimates", "correlation")
        layout = _layout("correlation", "", "")
        layout["yaxis"]["autorange"] = "reversed"
        layout["margin"] = {**layout["margin"], "l": 40 + 8 * max(len(k) for k in keys)}
        page.plot([{"type": "heatmap", "x": keys, "y": keys, "z": matrix, "zmin": -1,
                    "zmax": 1, "colorscale": "RdBu", "texttemplate": "%{z:.2f}"}], layout,
                  height=120 + 60 * len(keys))
        at = pointer("identify.json", "correlation", "matrix")
        page.table(["", *keys], [[cell(a)] + [number_cell(matrix[i][j], pointer(at, i, j))
                                              for j in range(len(keys))]
                                 for i, a in enumerate(keys)])
    page.section("Fits before and after", "fits")
    rows = []
    for log, before in (ident.get("fit_before") or {}).items():
        after = (ident.get("fit_after") or {}).get(log, {})
        for axis in before:
            rows.append([cell(log), cell(axis),
                         number_cell(before[axis],
                                     pointer("identify.json", "fit_before", log, axis)),
                         number_cell(after.get(axis),
                                     pointer("identify.json", "fit_after", log, axis))])
    page.table(["log", "axis", "fit before [%]", "fit after [%]"], rows)
    page.table(["", "cost before", "cost after"],
               [[cell("all logs"), number_cell(ident.get("cost_before"),
                                               "identify.json:cost_before"),
                 number_cell(ident.get("cost_after"), "identify.json:cost_after")]])
    for w in ident.get("warnings", []):
        page.text(w, "bad")
    _figures(page, folder, sorted(p.name for p in folder.glob("*.png")), "Overlays")


# -- rig drive ---------------------------------------------------------------------------
#: the format line of a drive run's summary (rig/drive/summary.py)
DRIVE_FORMAT = "finrocket-rig-drive-summary 1"
TIMING = ("period_ms", "start_late_ms", "work_ms", "work_cpu_ms", "row_cpu_ms")
LINK = (("telemetry", "age_ms"), ("telemetry", "round_trip_ms"))


def drive_log_of(summary_file: Path) -> Path:
    """The rig log a drive summary (``LOG.summary.json``) belongs to."""
    return summary_file.with_name(summary_file.name.removesuffix(".summary.json"))


def _verdict_drive(summary_file: Path) -> str:
    s = _read_json(summary_file)
    late = ((s.get("timing") or {}).get("start_late_ms") or {}).get("p99")
    return (f"{s['outcome']}: {s['rows']} cycles at {fmt(s.get('rate_hz'))} Hz, start late "
            f"p99 {fmt(late, 3)} ms, {s['timing'].get('missed_deadlines')} missed deadlines")


def _drive_page(page: Page, summary_file: Path) -> None:
    s = _read_json(summary_file)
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
        _json_rows({k: v for k, v in (s.get(part) or {}).items()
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
                page.plot([_line(t, cols[n], n, **({} if n == base else {"dash": "dash"}))
                           for n in names], _layout(f"{axis}: {base}", f"[{unit}]"))
    fins = [n for n in cols if n.startswith("delta")]
    if fins:
        page.plot([_line(t, cols[n], n) for n in fins], _layout("fins", "δ [deg]"))
    page.add("</div>")


# -- everything else ---------------------------------------------------------------------
def _files_page(page: Page, folder: Path, man: dict | None) -> None:
    _figures(page, folder, sorted(p.name for p in folder.glob("*.png")), "Figures")
    _json_section(page, folder)


_BUILDERS = {"run": _run_page, "compare": _compare_page, "rig replay": _compare_page,
             "sweep": _sweep_page, "design": _design_page, "envelope": _envelope_page,
             "identify": _identify_page}

TITLES = {"run": "Run", "compare": "Comparison", "rig replay": "Rig replay",
          "compare --paper": "The paper's numbers against the models", "sweep": "Sweep",
          "design": "Controller design", "identify": "Identification",
          "envelope": "Fidelity envelope", "analyze": "Linear analysis",
          "linearize": "Linearization of the rig"}


def build_drive_page(summary_file: Path) -> Page:
    """The page of a ``rig drive`` run: its summary (timing, link) and its log."""
    page = Page(f"Rig drive: {drive_log_of(summary_file).name}", _verdict_drive(summary_file))
    _drive_page(page, summary_file)
    return page


def build_page(folder: Path, command: str | None = None, *,
               script_href: str | None = None, index_href: str | None = None) -> Page:
    """The page of an output folder (``command``: as its manifest will say; read from the
    manifest when None)."""
    folder = Path(folder)
    man = read_manifest(folder)
    if command is None:
        command = output_kind(folder)[0]
    title = f"{TITLES.get(command, command or 'Output')}: {_display_name(folder)}"
    page = Page(title, verdict(folder, command))
    _BUILDERS.get(command, _files_page)(page, folder, man)
    _inputs_section(page, folder, man)
    _files_section(page, folder, man)
    return page


def _display_name(folder: Path) -> str:
    name = folder.name
    if ".partial-" in name:  # a staging folder: the final name
        name = name[1:name.index(".partial-")]
    return name
