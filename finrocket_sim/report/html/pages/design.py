"""The page of a controller design (design.json): margins per plant and loop, the disk
margins, the closed-loop poles, the linear steps, the loops about a steady spin
(``--spin``: spin.py), the Bode and Nyquist figures."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from finrocket_sim.report.html.document import Page, cell, fmt, number_cell, pointer
from finrocket_sim.report.html.pages.common import (
    figure_grid,
    line,
    markers,
    page_json,
    plot_frame,
    read_json,
)
from finrocket_sim.report.html.pages.spin import spin_section

__all__ = ["MARGINS", "design_page", "verdict_design"]


def verdict_design(folder: Path) -> str:
    d = read_json(folder / "design.json")
    worst = None
    for plant, p in d["plants"].items():
        for loop, m in p["loops"].items():
            if m.get("pm_deg") is not None and (worst is None or m["pm_deg"] < worst[0]):
                worst = (m["pm_deg"], m.get("gm_db"), plant, loop)
    if worst is None:
        return "no loop margins"
    return (f"smallest phase margin {fmt(worst[0], 3)} deg ({worst[2]} {worst[3]}, gain "
            f"margin {fmt(worst[1], 3)} dB)")


MARGINS = (("pm_deg", "phase margin [deg]"), ("wc_rad_s", "crossover [rad/s]"),
           ("gm_db", "gain margin [dB]"), ("wpc_rad_s", "phase crossover [rad/s]"),
           ("dm_ms", "delay margin [ms]"), ("peak_sensitivity", "peak sensitivity"),
           ("disk_alpha", "disk margin α"))


def design_page(page: Page, folder: Path, man: dict | None) -> None:
    d = page_json(page, folder, "design.json")
    if d is None:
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
        series = [line(np.cos(circle), np.sin(circle), "unit circle", color="#999", width=1,
                       keep=True)]
        series += [markers([z[0] for z in zs], [z[1] for z in zs], n, marker="x")
                   for n, zs in poles.items()]
        frame = plot_frame("closed-loop poles", "Im z", "Re z", hover="closest")
        frame["equal"] = True  # one unit as long on both axes: the circle a circle
        page.plot(series, frame, height=420)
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
    if isinstance(d.get("spin"), dict):
        spin_section(page, d["spin"])
    page.section("Bode and Nyquist per plant", "bode")
    figure_grid(page, folder, sorted(p.name for p in folder.glob("*.png")))
