"""What every page has: its file name, reading the folder's JSON files, the plots' pieces
(lines, markers, histograms, heat maps, their frame), the figures a command made, a JSON
file as a table of its leaves, and the closing sections (the inputs with their SHA-256,
the version and command line, the files).
"""

from __future__ import annotations

import html
import json
import shlex
from pathlib import Path

import numpy as np

from finrocket_sim.core.outputs import MANIFEST
from finrocket_sim.report.html.document import Page, cell, fmt, link_cell, number_cell, pointer
from finrocket_sim.report.html.series import decimate

__all__ = ["REPORT", "code_cell", "final_of", "figure_grid", "files_page", "files_section",
           "heatmap", "histogram", "inputs_section", "json_rows", "json_section", "line",
           "markers", "page_json", "plot_frame", "read_json"]


#: the page's file name in every output folder
REPORT = "report.html"
_PARTIAL = ".partial-"


def final_of(folder: Path) -> Path:
    """The folder a staging folder (``.name.partial-PID``) becomes; others as they are."""
    name = folder.name
    if name.startswith(".") and _PARTIAL in name:
        return folder.with_name(name[1:name.index(_PARTIAL)])
    return folder


def read_json(path: Path):
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None


def page_json(page: Page, folder: Path, name: str):
    """The output's JSON file `name`, or None with a line on the page saying it is missing."""
    data = read_json(folder / name)
    if data is None:
        page.text(f"{name} is missing or unreadable.", "bad")
    return data


# -- pieces every page has ---------------------------------------------------------------
# A plot is a list of series and a frame (`Page.plot`): what is drawn, not how a plotting
# library spells it.
def line(t, y, name: str, *, dash: str = "solid", color: str | None = None,
         width: float | None = None, markers: bool = False, keep: bool = False) -> dict:
    """A line of (t, y), decimated for display (`series.decimate`, every peak kept) unless
    ``keep``; ``dash``: "solid", "dash" or "dot"."""
    td, yd = (np.asarray(t, dtype=float), np.asarray(y, dtype=float)) if keep else decimate(t, y)
    out = {"kind": "line", "name": name, "x": td, "y": yd, "dash": dash}
    if color:
        out["color"] = color
    if width:
        out["width"] = width
    if markers:
        out["markers"] = True
    return out


def markers(x, y, name: str, *, marker: str = "circle", size: int = 8) -> dict:
    """Points alone (``marker``: "circle", "x", "square", ...)."""
    return {"kind": "markers", "name": name, "x": np.asarray(x, dtype=float),
            "y": np.asarray(y, dtype=float), "marker": marker, "size": size}


#: at most this many bars in a histogram
MAX_BINS = 80


def histogram(values, name: str) -> dict:
    """A histogram of the finite ``values``, binned here (numpy's "auto" bins, at most
    MAX_BINS): the bin edges and the counts, so the browser draws bars and bins nothing."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    if not v.size:
        return {"kind": "histogram", "name": name, "edges": np.zeros(0), "counts": []}
    edges = np.histogram_bin_edges(v, bins="auto")
    if len(edges) - 1 > MAX_BINS:
        edges = np.histogram_bin_edges(v, bins=MAX_BINS)
    counts, edges = np.histogram(v, bins=edges)
    return {"kind": "histogram", "name": name, "edges": edges,
            "counts": [int(c) for c in counts]}


def heatmap(x: list, y: list, z, *, zmin: float, zmax: float, palette: str = "viridis",
            digits: int = 2, value: str = "value") -> dict:
    """Values over categories: ``z[i][j]`` at (``x[j]``, ``y[i]``), each cell coloured on
    [zmin, zmax] (``palette``: "viridis" or "diverging") and its value written in it
    (``digits`` decimals); None for no value."""
    return {"kind": "heatmap", "x": [str(a) for a in x], "y": [str(b) for b in y],
            "z": [[None if v is None else float(v) for v in row] for row in z],
            "zmin": zmin, "zmax": zmax, "palette": palette, "digits": digits,
            "value": value}


def plot_frame(title: str, ylabel: str, xlabel: str = "t [s]", *, hover: str = "x") -> dict:
    """A plot's title and axes (`Page.plot`); ``hover``: "x" (the values at the pointer's
    abscissa) or "closest"."""
    return {"title": title, "x": {"title": xlabel}, "y": {"title": ylabel}, "hover": hover}


def inputs_section(page: Page, folder: Path, man: dict | None) -> None:
    page.section("Inputs and version", "inputs")
    if man is None:
        page.text(f"No {MANIFEST} of the output format here: the inputs are not recorded.",
                  "note")
        return
    argv = man.get("argv") or []
    rows = [[cell("command"), cell(f"finrocket-sim {man.get('command', '')}")],
            [cell("command line"), code_cell(shlex.join(["finrocket-sim", *argv]))],
            [cell("version"), cell(str(man.get("version", "-")))],
            [cell("written (UTC)"), cell(str(man.get("written_utc", "-")))]]
    for k, v in (man.get("settings") or {}).items():
        rows.append([cell(f"setting {k}"), cell(json.dumps(v))])
    page.table(["what", "value"], rows)
    inputs = man.get("inputs") or []
    if inputs:
        page.table(["input file", "SHA-256"],
                   [[cell(str(e.get("path", ""))), code_cell(e.get("sha256", "unreadable"))]
                    for e in inputs])


def code_cell(text: str) -> str:
    return f"<td><code>{html.escape(text)}</code></td>"


def files_section(page: Page, folder: Path, man: dict | None) -> None:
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


def figure_grid(page: Page, folder: Path, names: list[str], heading: str | None = None) -> None:
    present = [n for n in names if (folder / n).is_file()]
    if not present:
        return
    if heading:
        page.add(f"<h3>{html.escape(heading)}</h3>")
    page.add('<div class="grid">')
    for name in present:
        page.image(name, name)
    page.add("</div>")


def json_rows(doc, label: str, key: str, rows: list, limit: int = 600) -> None:
    """Rows (key, value) of a JSON document's leaves; long lists and matrices summarised.
    ``label``: the dotted name shown; ``key``: the pointer to the same place."""
    if len(rows) >= limit:
        return
    if isinstance(doc, dict):
        for k, v in doc.items():
            json_rows(v, f"{label}.{k}" if label else str(k), pointer(key, k), rows, limit)
        return
    if isinstance(doc, list):
        if doc and all(isinstance(v, list) for v in doc):
            rows.append([cell(label), cell(f"{len(doc)} x {len(doc[0])} matrix")])
        elif len(doc) <= 8 and all(not isinstance(v, (dict, list)) for v in doc):
            rows.append([cell(label), cell(", ".join(fmt(v) for v in doc) or "(none)")])
        elif all(isinstance(v, dict) for v in doc) and len(doc) <= 20:
            for i, v in enumerate(doc):
                json_rows(v, f"{label}[{i}]", pointer(key, i), rows, limit)
        else:
            rows.append([cell(label), cell(f"list of {len(doc)}")])
        return
    if isinstance(doc, (int, float)) and not isinstance(doc, bool):
        rows.append([cell(label), number_cell(doc, key)])
    else:
        rows.append([cell(label), cell(fmt(doc) if doc is not None else "-")])


def json_section(page: Page, folder: Path, skip: tuple[str, ...] = ()) -> None:
    for path in sorted(folder.glob("*.json")):
        if path.name in (MANIFEST, *skip):
            continue
        doc = read_json(path)
        if doc is None:
            continue
        rows: list = []
        json_rows(doc, "", pointer(path.name), rows)
        page.section(path.name, path.stem)
        page.table(["key", "value"], rows, scroll=len(rows) > 40)


def files_page(page: Page, folder: Path, man: dict | None) -> None:
    figure_grid(page, folder, sorted(p.name for p in folder.glob("*.png")), "Figures")
    json_section(page, folder)
