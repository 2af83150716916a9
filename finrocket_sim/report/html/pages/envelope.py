"""The page of a fidelity envelope (envelope.json): the fit per air speed and amplitude as
heat maps and tables."""

from __future__ import annotations

import html
from pathlib import Path

from finrocket_sim.report.html.document import Page, cell, fmt, number_cell, pointer
from finrocket_sim.report.html.pages.common import (
    figure_grid,
    heatmap,
    page_json,
    plot_frame,
    read_json,
)

__all__ = ["envelope_page", "verdict_envelope"]


def verdict_envelope(folder: Path) -> str:
    env = read_json(folder / "envelope.json")
    worst = min(((f, cfg, ch) for cfg, chans in env["results"].items()
                 for ch, r in chans.items() for row in r["fit_pct"] for f in row
                 if f is not None), default=None)
    if worst is None:
        return "no fit defined on the grid"
    return (f"lowest linear-vs-nonlinear fit {fmt(worst[0], 3)} % ({worst[1]}, {worst[2]}) "
            f"over {len(env['amplitudes_deg'])} amplitudes x {len(env['speeds_m_s'])} speeds")


def envelope_page(page: Page, folder: Path, man: dict | None) -> None:
    env = page_json(page, folder, "envelope.json")
    if env is None:
        return
    page.section("NRMSE fit of linear against nonlinear over the grid", "heatmaps")
    page.text(env.get("score", ""), "note")
    amps, speeds = env["amplitudes_deg"], env["speeds_m_s"]
    page.add('<div class="grid">')
    for cfg, chans in env["results"].items():
        for ch, r in chans.items():
            frame = plot_frame(f"{cfg}, {ch} ({r.get('signal')}): fit [%]", "air speed [m/s]",
                               "step amplitude [deg]", hover="closest")
            xs, ys = [fmt(a) for a in amps], [fmt(v) for v in speeds]
            frame["x"]["categories"], frame["y"]["categories"] = xs, ys
            page.plot([heatmap(xs, ys, r["fit_pct"], zmin=0, zmax=100, digits=1,
                               value="fit [%]")], frame, height=300)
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
    figure_grid(page, folder, ["envelope.png"], "The command's figure")
