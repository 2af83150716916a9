"""The design page's section about a steady spin (``design --spin``: design.json's
"spin"): per plant a table of every roll rate and resolver (without, with the lead), and
the trend of the margins over the roll rate."""

from __future__ import annotations

import html

import numpy as np

from finrocket_sim.report.html.document import Page, cell, fmt, number_cell, pointer
from finrocket_sim.report.html.pages.common import line, plot_frame

__all__ = ["spin_section"]

#: (path in an entry, heading) of the table's number columns
COLUMNS = ((("max_pole_magnitude",), "max |z|"), (("disk", "alpha"), "disk α"),
           (("disk", "gm_db"), "disk gain margin [dB]"),
           (("disk", "pm_deg"), "disk phase margin [deg]"), (("disk", "w_rad_s"), "at [rad/s]"),
           (("common_delay", "dm_ms"), "pitch+yaw delay margin [ms]"),
           (("loops", "pitch", "pm_deg"), "pitch PM [deg]"),
           (("loops", "pitch", "gm_db"), "pitch GM [dB]"),
           (("loops", "yaw", "pm_deg"), "yaw PM [deg]"), (("loops", "yaw", "gm_db"), "yaw GM [dB]"),
           (("resolver_rotation_deg",), "resolver rotation [deg]"), (("asymmetry",), "asymmetry"))
#: the trend's panels: (path in an entry, axis title)
TREND = ((("disk", "alpha"), "disk margin α"), (("common_delay", "dm_ms"),
                                                 "pitch+yaw delay margin [ms]"))


def _at(entry: dict, path: tuple):
    node = entry
    for part in path:
        node = node.get(part) if isinstance(node, dict) else None
    return node


def spin_section(page: Page, spin: dict) -> None:
    plants = spin.get("plants") or {}
    if not plants:
        return
    page.section("About a steady spin (pitch and yaw, roll-resolved frame)", "spin")
    lag = spin.get("resolver_lag_s")
    page.text(f"Per plant, roll rate and resolver: the 2 x 2 disk margin of pitch and yaw "
              f"broken together at the plant input, the loops one at a time, the delay margin "
              f"of both delayed together. The resolver lags (delay + 1) dt = "
              f"{fmt(lag * 1e3 if isinstance(lag, (int, float)) else None)} ms; with the "
              "lead it predicts the roll for when the command acts. An unstable closed loop "
              "has no margins (red).", "note")
    for plant, entries in plants.items():
        page.add(f"<h3>{html.escape(plant)}</h3>")
        rows, classes = [], []
        for i, e in enumerate(entries):
            at = pointer("design.json", "spin", "plants", plant, i)
            rows.append([number_cell(e.get("roll_rate_deg_s"), pointer(at, "roll_rate_deg_s")),
                         cell("with" if e.get("resolver_lead") else "without"),
                         cell("yes" if e.get("stable") else "no",
                              "" if e.get("stable") else "bad")]
                        + [number_cell(_at(e, path), pointer(at, *path))
                           for path, _ in COLUMNS])
            classes.append("" if e.get("stable") else "bad")
        page.table(["roll rate [deg/s]", "lead", "stable", *(h for _, h in COLUMNS)], rows,
                   row_class=classes)
    page.add('<div class="grid">')
    for path, title in TREND:
        traces = []
        for plant, entries in plants.items():
            for lead in (False, True):
                pts = [(e.get("roll_rate_deg_s"), _at(e, path)) for e in entries
                       if bool(e.get("resolver_lead")) == lead]
                if not pts:
                    continue
                traces.append(line([p[0] for p in pts],
                                   [np.nan if p[1] is None else p[1] for p in pts],
                                   f"{plant}, {'with' if lead else 'without'} the lead",
                                   dash="solid" if lead else "dot", markers=True, keep=True))
        if traces:
            page.plot(traces, plot_frame(f"{title} over the roll rate", title,
                                         "roll rate [deg/s]", hover="closest"))
    page.add("</div>")
