"""The page of an identification (identify.json): estimates and intervals, correlation,
fits before and after; ``identify --paper`` shows its files."""

from __future__ import annotations

from pathlib import Path

from finrocket_sim.report.html.document import Page, cell, fmt, number_cell, pointer
from finrocket_sim.report.html.pages.common import (
    figure_grid,
    files_page,
    heatmap,
    plot_frame,
    read_json,
)

__all__ = ["identify_page", "verdict_identify"]


def verdict_identify(folder: Path) -> str:
    ident = read_json(folder / "identify.json")
    if ident is not None:
        return (f"{len(ident['estimates'])} parameter(s) identified; cost "
                f"{fmt(ident['cost_before'], 3)} -> {fmt(ident['cost_after'], 3)}")
    obs = read_json(folder / "paper_consistency.json")["observations"]
    met = sum(1 for o in obs if o.get("within_10pct"))
    return f"{met} of {len(obs)} of the paper's observations met within 10 %"


ESTIMATE_FIELDS = ("initial", "value", "ci95_half_width", "change_pct", "effective_samples")


def identify_page(page: Page, folder: Path, man: dict | None) -> None:
    ident = read_json(folder / "identify.json")
    if ident is None:
        files_page(page, folder, man)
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
        frame = plot_frame("correlation", "", "", hover="closest")
        frame["x"]["categories"] = frame["y"]["categories"] = list(keys)
        frame["y"]["reversed"] = True  # the first key on top, as in the table below
        page.plot([heatmap(keys, keys, matrix, zmin=-1, zmax=1, palette="diverging",
                           value="correlation")], frame, height=120 + 60 * len(keys))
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
    figure_grid(page, folder, sorted(p.name for p in folder.glob("*.png")), "Overlays")
