"""The pages of the linear analysis (``analyze``: summary.json, the figures its table
prints) and of the rig's linearization (``linearize``: its files), and the verdict of a
page of files alone."""

from __future__ import annotations

import html
from pathlib import Path

from finrocket_sim.core.outputs import MANIFEST, read_manifest
from finrocket_sim.report.html.document import Page, cell, fmt, number_cell, pointer
from finrocket_sim.report.html.pages.common import figure_grid, read_json

__all__ = ["analyze_page", "verdict_analyze", "verdict_files", "verdict_linearize"]

#: the margins of the command's table, as summary.json names them
MARGINS = (("pm_deg", "phase margin [deg]"), ("wc_rad_s", "gain crossover [rad/s]"),
           ("gm_db", "gain margin [dB]"), ("dm_ms", "delay margin [ms]"))
STEP = ("dc_gain", "peak", "peak_time_s", "overshoot_pct", "rise_time_s", "settling_time_s")


def verdict_analyze(folder: Path) -> str:
    s = read_json(folder / "summary.json")
    if isinstance(s, dict) and "margins" in s:
        axes = list(s["margins"])
        ours = ", ".join(f"{a} {fmt(s['margins'][a].get('pm_deg'), 3)}" for a in axes)
        paper = ", ".join(fmt((s.get("paper_margins") or {}).get(a, {}).get("pm_deg"), 3)
                          for a in axes)
        return f"preset {s['preset']}: phase margins {ours} deg (the paper's {paper})"
    preset = (read_manifest(folder) or {}).get("settings", {}).get("preset") or folder.name
    figures = [p.stem.replace("_", " ") for p in sorted(folder.glob("*.png"))]
    return f"preset {preset}: {', '.join(figures) or 'no figures'}"


def verdict_linearize(folder: Path) -> str:
    s = read_json(folder / "summary.json")
    if not isinstance(s, dict) or "max_rel_diff_A" not in s:
        return verdict_analyze(folder)
    b = s.get("max_rel_diff_B")
    pms = ", ".join(f"{a} {fmt(m['fd'].get('pm_deg'), 4)}" for a, m in s["margins"].items())
    return (f"finite differences against the analytic model: A within "
            f"{fmt(s['max_rel_diff_A'], 2)}" + ("" if b is None else f", B {fmt(b, 2)}")
            + f" (relative); phase margins {pms} deg")


def verdict_files(folder: Path) -> str:
    figures = sorted(p.name for p in folder.glob("*.png"))
    reports = sorted(p.name for p in folder.glob("*.json") if p.name != MANIFEST)
    what = ", ".join(reports + figures[:4]) or "no figures"
    return what if len(what) < 120 else what[:117] + "..."


def _deviation(ours, theirs) -> str:
    """The command's diff column: 100 (ours - paper) / paper, as it prints it."""
    if not isinstance(ours, (int, float)) or not isinstance(theirs, (int, float)) or not theirs:
        return "<td class=\"n\">-</td>"
    return f'<td class="n">{100 * (ours - theirs) / theirs:+.2f} %</td>'


def analyze_page(page: Page, folder: Path, man: dict | None) -> None:
    s = read_json(folder / "summary.json")
    if not isinstance(s, dict) or "margins" not in s:
        page.text("summary.json is missing or unreadable: the figures alone.", "bad")
        figure_grid(page, folder, sorted(p.name for p in folder.glob("*.png")), "Figures")
        return
    page.section("The linear model", "model")
    page.table(["what", "value"],
               [[cell("preset"), cell(str(s.get("preset")))],
                [cell("air speed [m/s]"), number_cell(s.get("air_speed_m_s"),
                                                      "summary.json#/air_speed_m_s")]])
    page.section("Margins against the paper's", "margins")
    rows = []
    for axis, m in s["margins"].items():
        theirs = (s.get("paper_margins") or {}).get(axis, {})
        for key, label in MARGINS:
            rows.append([cell(axis), cell(f"{label} {key}"),
                         number_cell(m.get(key), pointer("summary.json", "margins", axis, key)),
                         number_cell(theirs.get(key),
                                     pointer("summary.json", "paper_margins", axis, key)),
                         _deviation(m.get(key), theirs.get(key))])
    page.table(["axis", "quantity", "ours", "the paper's", "difference"], rows)
    page.text(str(s.get("convention", "")), "note")
    page.table(["axis", "phase crossover [rad/s]", "gain crossovers [rad/s]",
                "phase margin at each [deg]"],
               [[cell(axis), number_cell(m.get("wpc_rad_s"),
                                         pointer("summary.json", "margins", axis, "wpc_rad_s")),
                 cell(", ".join(fmt(v) for v in m.get("gain_crossovers_rad_s") or []) or "-"),
                 cell(", ".join(fmt(v) for v in m.get("pm_at_crossovers_deg") or []) or "-")]
                for axis, m in s["margins"].items()])
    page.section("Checks", "checks")
    page.table(["check", "ours"],
               [[cell("roll rate at 10 deg [deg/s]"),
                 number_cell(s.get("roll_rate_at_10deg_deg_s"),
                             "summary.json#/roll_rate_at_10deg_deg_s")],
                [cell("pitch settling time (2 %) [s]"),
                 number_cell((s.get("step_info") or {}).get("pitch", {}).get("settling_time_s"),
                             "summary.json#/step_info/pitch/settling_time_s")]])
    steps = s.get("step_info") or {}
    if steps:
        page.section("Open-loop unit steps per channel", "steps")
        page.table(["axis", "output", "DC gain", "peak", "peak time [s]", "overshoot [%]",
                    "rise time [s]", "settling time [s]"],
                   [[cell(axis), cell(str(st.get("output")))]
                    + [number_cell(st.get(f), pointer("summary.json", "step_info", axis, f))
                       for f in STEP] for axis, st in steps.items()])
    poles = s.get("poles") or {}
    if poles:
        page.section("Poles per channel", "poles")
        page.table(["axis", "real [1/s]", "imaginary [rad/s]"],
                   [[cell(axis), number_cell(z[0], pointer("summary.json", "poles", axis, i, 0)),
                     number_cell(z[1], pointer("summary.json", "poles", axis, i, 1))]
                    for axis, zs in poles.items() for i, z in enumerate(zs)])
    for name, rows_of, cols_of in (("A", "state_names", "state_names"),
                                   ("B", "state_names", "input_names")):
        matrix = s.get(name)
        if not matrix:
            continue
        rows, cols = s.get(rows_of) or [], s.get(cols_of) or []
        page.add(f"<h3>{html.escape(name)}</h3>")
        page.table(["", *cols],
                   [[cell(rows[i] if i < len(rows) else str(i))]
                    + [number_cell(v, pointer("summary.json", name, i, j))
                       for j, v in enumerate(row)] for i, row in enumerate(matrix)],
                   scroll=True)
    page.section("Figures", "figures")
    figure_grid(page, folder, sorted(p.name for p in folder.glob("*.png")))
