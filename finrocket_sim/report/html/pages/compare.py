"""The pages of a comparison (``compare``, ``rig replay``: Table 1 and the Fig. 7 overlays)
and the verdict of the paper's table (``compare --paper``, whose page is its files').
"""

from __future__ import annotations

import html
from pathlib import Path

from finrocket_sim.core.outputs import sha256_of
from finrocket_sim.report.html.document import Page, cell, fmt, number_cell, pointer
from finrocket_sim.report.html.pages.common import (
    figure_grid,
    line,
    page_json,
    plot_frame,
    read_json,
)
from finrocket_sim.report.html.series import read_columns

__all__ = ["compare_page", "verdict_compare", "verdict_paper"]


def verdict_compare(folder: Path) -> str:
    t = read_json(folder / "table.json")
    ref = t["reference"]["label"]
    parts = [f"{m} vs {ref} {axis} fit {fmt(c.get('nrmse_fit_pct'), 3)} %"
             for axis, a in t["axes"].items() for m, c in a["models"].items()
             if c.get("nrmse_fit_pct") is not None]
    return "; ".join(parts) or "no axis compared"


def verdict_paper(folder: Path) -> str:
    t = read_json(folder / "paper_table.json")
    parts = []
    for axis, a in t["experiment"]["axes"].items():
        best = max(a["models"].items(), key=lambda kv: kv[1].get("peak_score_pct") or -1e9)
        parts.append(f"{axis}: {best[0]} peak {fmt(best[1]['peak_score_pct'], 3)} % of "
                     "the paper's")
    return "; ".join(parts)


TABLE_ROWS = (("Yhat_p", "model peak Ŷp"), ("Y_p", "reference peak Yp"),
              ("Yhat_s", "model steady state Ŷs"), ("Y_s", "reference steady state Ys"),
              ("e_p", "peak error ep"), ("e_m", "RMS error em"),
              ("fit_mean_pct", "fit, mean [%]"), ("fit_low_pct", "fit, low [%]"),
              ("nrmse_fit_pct", "NRMSE fit [%]"))


def compare_page(page: Page, folder: Path, man: dict | None) -> None:
    t = page_json(page, folder, "table.json")
    if t is None:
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
    figure_grid(page, folder, sorted(p.name for p in folder.glob("*.png")), "Figures")


def _source(folder: Path, source: str | None, hashes: set[str]) -> Path | None:
    """A source file named in table.json, as given or from the tree above the output,
    and only the very file compared: its SHA-256 one the manifest recorded (``hashes``;
    a file that changed since, or another file of the same name, is not shown)."""
    if not source or not hashes:
        return None
    p = Path(source)
    for candidate in (p, *(base / p for base in folder.parents)):
        try:
            if candidate.is_file() and sha256_of(candidate) in hashes:
                return candidate
        except OSError:
            continue
    return None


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
        traces = [line(d["t_s"], d[col], label, **({"dash": "dash"}
                                                     if label == t["reference"]["label"] else {}))
                  for label, d in data.items() if col in d]
        if traces:
            page.plot(traces, plot_frame(f"{axis}: {col}", f"[{a['unit']}]"))
    page.add("</div>")
