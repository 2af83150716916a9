"""The page of a regression check (``regress``: summary.json): every metric that drifted
first, with its baseline, its value now and its tolerance; then every metric compared, in
a table sorted by a click on a heading."""

from __future__ import annotations

from pathlib import Path

from finrocket_sim.report.html.document import Page, cell, number_cell, pointer
from finrocket_sim.report.html.pages.common import page_json, read_json

__all__ = ["regress_page", "verdict_regress"]


def verdict_regress(folder: Path) -> str:
    s = read_json(folder / "summary.json")
    drifted, checked = len(s["drifted"]), s["checked"]
    cases = len(s["cases"])
    if drifted:
        return (f"{drifted} of {checked} metrics drifted from {Path(s['baselines']).name} "
                f"({cases} case{'s' if cases != 1 else ''})")
    return (f"{checked} metrics of {cases} case{'s' if cases != 1 else ''} within "
            f"tolerance of {Path(s['baselines']).name}")


def _value_cell(v, key: str) -> str:
    """A metric's value: a number with its key, or the text of a null / other value."""
    if isinstance(v, (int, float)) and not isinstance(v, bool):
        return number_cell(v, key, digits=10)
    return cell("null" if v is None else str(v))


def _rows(names: list[str], metrics: dict) -> list[list[str]]:
    rows = []
    for name in names:
        m = metrics[name]
        k = pointer("summary.json", "metrics", name)
        diff = (m["value"] - m["baseline"]
                if all(isinstance(m[f], (int, float)) and not isinstance(m[f], bool)
                       for f in ("value", "baseline")) else None)
        rows.append([cell(name), _value_cell(m["baseline"], pointer(k, "baseline")),
                     _value_cell(m["value"], pointer(k, "value")),
                     cell("-" if diff is None else f"{diff:+.3g}", "n"),
                     number_cell(m["rtol"], pointer(k, "rtol")),
                     number_cell(m["atol"], pointer(k, "atol")), cell(m["class"]),
                     cell("drifted" if m["drifted"] else "ok",
                          "bad" if m["drifted"] else "good"),
                     cell(m["reason"] or "-")])
    return rows


HEAD = ["metric", "baseline", "now", "now - baseline", "rtol", "atol", "class", "verdict",
        "reason"]


def regress_page(page: Page, folder: Path, man: dict | None) -> None:
    s = page_json(page, folder, "summary.json")
    if s is None:
        return
    metrics = s.get("metrics", {})
    page.section("The check", "check")
    page.table(["what", "value"],
               [[cell("baselines"), cell(str(s.get("baselines")))],
                [cell("cases"), cell(", ".join(s.get("cases", [])))],
                [cell("metrics of the baseline checked"),
                 number_cell(s.get("checked"), "summary.json#/checked")],
                [cell("metrics compared (with those new now)"),
                 number_cell(s.get("compared"), "summary.json#/compared")],
                [cell("drifted"), number_cell(len(s.get("drifted", [])))],
                [cell("passed"), cell("yes" if s.get("passed") else "no",
                                      "good" if s.get("passed") else "bad")]])
    page.text("A metric passes when |now - baseline| <= atol + rtol |baseline| "
              "(finrocket_sim/runs/regress.py, TOLERANCES); an undefined one must stay "
              "undefined, and one missing on either side is a drift.", "note")
    page.section(f"Drifted metrics ({len(s.get('drifted', []))})", "drifted")
    drifted = [n for n in s.get("drifted", []) if n in metrics]
    if drifted:
        page.table(HEAD, _rows(drifted, metrics), row_class=["bad"] * len(drifted))
    else:
        page.text("None: every metric is within its tolerance of the baseline.", "good")
    page.section("Seconds per case", "cases")
    page.table(["case", "seconds"],
               [[cell(c), number_cell(v, pointer("summary.json", "case_seconds", c))]
                for c, v in (s.get("case_seconds") or {}).items()])
    page.section(f"Every metric compared ({len(metrics)}; click a heading to sort)",
                 "metrics")
    names = drifted + [n for n in metrics if n not in set(drifted)]
    page.table(HEAD, _rows(names, metrics), sortable=True, scroll=True,
               row_class=["bad" if metrics[n]["drifted"] else "" for n in names])
