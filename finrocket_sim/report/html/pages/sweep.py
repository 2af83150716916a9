"""The page of a sweep: counts and speed, targets, statistics, histograms, and the table of
every run (sortable)."""

from __future__ import annotations

import html
import shlex
from pathlib import Path

from finrocket_sim.report.html.document import Page, cell, fmt, number_cell, pointer
from finrocket_sim.report.html.pages.common import (
    figure_grid,
    histogram,
    page_json,
    plot_frame,
    read_json,
)
from finrocket_sim.report.html.series import read_columns

__all__ = ["sweep_page", "verdict_sweep"]


def verdict_sweep(folder: Path) -> str:
    s = read_json(folder / "summary.json")
    targets = s.get("targets")
    if targets:
        return (f"{targets['met']} of {targets['runs']} rigs meet the targets "
                f"({s['diverged']} diverged)")
    return f"{s['runs']} runs, {s['diverged']} diverged"


def sweep_page(page: Page, folder: Path, man: dict | None) -> None:
    s = page_json(page, folder, "summary.json")
    if s is None:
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
              "line (with the same --runs), bit for bit. The last column of the table of runs "
              "flies one run alone (--only k, the same --runs: the same rig, the same bits; "
              "its folder out/sweep/<name>-run<k>, a run's page).", "note")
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
            frame = plot_frame(m, "runs", m, hover="closest")
            limit = (targets or {}).get(m, {}).get("limit")
            if limit is not None:  # the target: a dashed vertical line at its limit
                frame["vlines"] = [{"x": limit, "color": "#a01010", "dash": "dash"}]
                frame["title"] = f"{m} (target {fmt(limit)})"
            page.plot([histogram(cols[m], m)], frame, height=280)
        page.add("</div>")
    figure_grid(page, folder, ["envelope.png", "scatter.png"], "Envelope and scatter")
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
        only = html.escape(shlex.join(["finrocket-sim", "sweep", str(s.get("source", "")),
                                       "--runs", str(s.get("runs")), "--only"]))
        index = cols.get("run")
        rows = [[number_cell(_plain(cols[c][i])) for c in names]
                + [f"<td><code>{only} {int(index[i]) if index is not None else i}</code></td>"]
                for i in range(n)]
        classes = ["bad" if diverged is not None and diverged[i] else "" for i in range(n)]
        page.table([*names, "this run alone"], rows, sortable=True, row_class=classes,
                   scroll=True)


def _plain(v: float):
    """A CSV number as an int when it is one (run index, a flag), else the float."""
    return int(v) if float(v).is_integer() and abs(v) < 2**53 else float(v)
