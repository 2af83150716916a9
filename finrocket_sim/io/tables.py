"""Comparison tables as text: Markdown, CSV and JSON of the plain dicts the comparison makes.

Pure formatting. `table_markdown` / `table_csv` / `write_table` take the ``table`` of a
`finrocket_sim.compare.align.Comparison` (Table 1 of models against one reference);
`paper_table_markdown` / `paper_table_csv` / `write_paper_table` the dict of
`finrocket_sim.compare.paper_table.paper_table` (our models next to the paper's
experiment numbers). Figures are rounded in Markdown (4 significant digits, fits to
0.1 %) and written at full precision (`Trajectory` CSV format) in CSV; an undefined figure
(None) is a dash in Markdown and empty in CSV.
"""

from __future__ import annotations

import csv
import io
from pathlib import Path

from finrocket_sim.core import jsonio
from finrocket_sim.core.trajectory import FLOAT_FORMAT

__all__ = ["paper_table_csv", "paper_table_markdown", "table_csv", "table_markdown",
           "write_paper_table", "write_table"]

_QUANTITIES = (  # key, Markdown label, CSV header
    ("Yhat_p", "model peak Ŷ_p", "Yhat_p"),
    ("Y_p", "reference peak Y_p", "Y_p"),
    ("Yhat_s", "model steady state Ŷ_s", "Yhat_s"),
    ("Y_s", "reference steady state Y_s", "Y_s"),
    ("e_p", "peak error e_p", "e_p"),
    ("e_m", "RMS error e_m", "e_m"),
    ("fit_mean_pct", "fit, mean [%]", "fit_mean_pct"),
    ("fit_low_pct", "fit, low [%]", "fit_low_pct"),
    ("nrmse_fit_pct", "NRMSE fit [%]", "nrmse_fit_pct"),
)


def _num(x, pct: bool = False) -> str:
    if x is None:
        return "—"
    if pct:
        return f"{round(x, 1) + 0.0:.1f}"  # no "-0.0"
    return f"{x:.4g}"


def _axis_head(axis: str, a: dict) -> str:
    sym = {"theta_deg": "θ", "psi_deg": "ψ", "phidot_deg_s": "φ̇"}.get(a["signal"], a["signal"])
    kind = "rate" if axis == "roll" else "angle"
    return f"{axis} ({kind} {sym}, {a['unit']})"


def table_markdown(table: dict) -> str:
    """The table as Markdown: one block per model, quantities down, axes across."""
    axes = table["axes"]
    lines = [f"### {table['title']}", ""]
    ref = table["reference"]
    lines.append(f"Reference Y: `{ref['label']}` ({ref['kind']}, {ref['source']})"
                 + (" — **synthetic**: simulator output, not a measurement"
                    if ref["synthetic"] else "") + ".")
    g = table["grid"]
    lines.append(f"Grid: the reference's {g['n_samples']} samples over "
                 f"[{g['t_start_s']:.6g}, {g['t_end_s']:.6g}] s.")
    lines.append("")
    for m in table["models"]:
        lab = m["label"]
        lines.append(f"**Model Ŷ: `{lab}`** ({m['kind']}, {m['source']})")
        lines.append("")
        lines.append("| quantity | " + " | ".join(_axis_head(a, axes[a]) for a in axes) + " |")
        lines.append("| --- |" + " ---: |" * len(axes))
        for key, text, _ in _QUANTITIES:
            pct = key.endswith("_pct")
            lines.append(f"| {text} | "
                         + " | ".join(_num(axes[a]["models"][lab][key], pct) for a in axes)
                         + " |")
        lines.append("")
    notes = list(table.get("notes", []))
    for a in axes.values():
        notes.extend(a.get("notes", []))
    if notes:
        lines.append("Notes:")
        lines.extend(f"- {n}" for n in notes)
        lines.append("")
    lines.append("e = Ŷ − Y; e_p = max|e|; e_m = RMS(e); fit_low = 100(1 − e_p/|Y_p|); "
                 "fit_mean = 100(1 − e_m/|Y_s|); NRMSE fit = 100(1 − ‖Y − Ŷ‖/‖Y − mean Y‖).")
    return "\n".join(lines) + "\n"


def table_csv(table: dict) -> str:
    """The table as CSV: one row per model and axis, full precision."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["model", "reference", "axis", "signal", "unit",
                *[q[2] for q in _QUANTITIES], "synthetic"])
    for m in table["models"]:
        for axis, a in table["axes"].items():
            row = a["models"][m["label"]]
            w.writerow([m["label"], table["reference"]["label"], axis, a["signal"], a["unit"],
                        *["" if row[q[0]] is None else FLOAT_FORMAT % row[q[0]]
                          for q in _QUANTITIES],
                        "true" if table["synthetic"] else "false"])
    return buf.getvalue()


def write_table(table: dict, out: str | Path, *, stem: str = "table") -> list[Path]:
    """Write ``<stem>.md``, ``<stem>.csv`` and ``<stem>.json`` into out."""
    return _write_md_csv_json(table, out, stem, table_markdown, table_csv)


def _write_md_csv_json(table: dict, out, stem: str, markdown, csv_text) -> list[Path]:
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / f"{stem}.md", out / f"{stem}.csv", out / f"{stem}.json"]
    paths[0].write_text(markdown(table))
    paths[1].write_text(csv_text(table))
    jsonio.write_json(paths[2], table)
    return paths


def paper_table_markdown(t: dict) -> str:
    """The paper table as Markdown (experiment numbers, then Table 1 vs the rig model)."""
    ex = t["experiment"]["axes"]
    axes = list(ex)
    head = " | ".join(f"{a} ({'rate' if a == 'roll' else 'angle'}, {ex[a]['unit']})"
                      for a in axes)
    lines = [f"### {t['title']} (preset `{t['preset']}`)", "",
             "**No experimental time series of the paper is public.** The measured column is "
             "the paper's scalars; our models ran the paper's Eq. (47) inputs "
             "(pitch [8 0 −8 0], yaw [0 8 0 −8], roll [−20 −20 −20 −20] deg; "
             "13 s, 13 s, 30 s).", "",
             f"| quantity | {head} |", "| --- |" + " ---: |" * len(axes)]

    def row(text, vals):
        lines.append(f"| {text} | " + " | ".join(vals) + " |")

    row("input U [deg]", [" ".join(f"{x:g}" for x in ex[a]["input_deg"]) for a in axes])
    for key, text in (("Y_p", "measured peak Y_p (paper)"),
                      ("e_p", "paper model: peak error e_p"),
                      ("e_m", "paper model: RMS error e_m"),
                      ("fit_mean_pct", "paper model: fit, mean [%]"),
                      ("fit_low_pct", "paper model: fit, low [%]")):
        row(text, [_num(ex[a]["measured"][key], key.endswith("_pct")) for a in axes])
    for m in ex[axes[0]]["models"]:  # the models in the order they ran
        row(f"`{m}`: peak Ŷ_p", [_num(ex[a]["models"][m]["Yhat_p"]) for a in axes])
        row(f"`{m}`: steady state Ŷ_s", [_num(ex[a]["models"][m]["Yhat_s"]) for a in axes])
        row(f"`{m}`: peak-only score [%]",
            [_num(ex[a]["models"][m]["peak_score_pct"], True) for a in axes])
    lines += ["", "Peak-only score = 100 (1 − ||Ŷ_p| − |Y_p|| / |Y_p|): a comparison of peak "
              "magnitudes only, **not** the paper's e_p / fit_low (those take max_t |e(t)| "
              "and need the measured series). The paper quotes unsigned peaks; ours keep "
              "their sign.", ""]
    sim = t["vs_rig_simulator"]
    lines += [f"### {sim['title']}", "",
              "| model | quantity | " + " | ".join(
                  f"{a} ({'rate' if a == 'roll' else 'angle'}, {sim['axes'][a]['unit']})"
                  for a in sim["axes"]) + " |",
              "| --- | --- |" + " ---: |" * len(sim["axes"])]
    for m in next(iter(sim["axes"].values()))["models"]:  # every model but the reference
        for key, text, _ in _QUANTITIES:
            pct = key.endswith("_pct")
            lines.append(f"| `{m}` | {text} | " + " | ".join(
                _num(sim["axes"][a]["models"][m][key], pct) for a in sim["axes"]) + " |")
    lines += ["", "e = Ŷ − Y with Y = `nonlinear-rig`; e_p = max|e|; e_m = RMS(e); "
              "fit_low = 100(1 − e_p/|Y_p|); fit_mean = 100(1 − e_m/|Y_s|); "
              "NRMSE fit = 100(1 − ‖Y − Ŷ‖/‖Y − mean Y‖)."]
    return "\n".join(lines) + "\n"


def paper_table_csv(t: dict) -> str:
    """Long CSV: source (paper / model), axis, quantity, value."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["table", "model", "axis", "quantity", "value", "unit"])
    for axis, a in t["experiment"]["axes"].items():
        for k, v in a["measured"].items():
            unit = "%" if k.endswith("_pct") else a["unit"]
            w.writerow(["experiment", "paper", axis, k, "" if v is None else FLOAT_FORMAT % v,
                        unit])
        for m, row in a["models"].items():
            for k, v in row.items():
                unit = "%" if k.endswith("_pct") else a["unit"]
                w.writerow(["experiment", m, axis, k, FLOAT_FORMAT % v, unit])
    for axis, a in t["vs_rig_simulator"]["axes"].items():
        for m, row in a["models"].items():
            for k, v in row.items():
                unit = "%" if k.endswith("_pct") else a["unit"]
                w.writerow(["vs_rig_simulator", m, axis, k,
                            "" if v is None else FLOAT_FORMAT % v, unit])
    return buf.getvalue()


def write_paper_table(t: dict, out: str | Path, *, stem: str = "paper_table") -> list[Path]:
    """Write ``<stem>.md``, ``.csv`` and ``.json`` into out."""
    return _write_md_csv_json(t, out, stem, paper_table_markdown, paper_table_csv)
