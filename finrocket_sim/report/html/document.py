"""One HTML page: sections of text, tables, figures and interactive plots, written as one
self-standing file that needs nothing but the plotting scripts (BokehJS) of its tree.

What a page may load is fixed by its Content-Security-Policy: scripts from the page itself
and from ``file:`` (the plotting scripts of the output tree), images and videos from
``file:``; no request to any network address can leave it, whatever a library tries.

Every number a page shows that comes from a file carries where it came from, in
``data-key`` (``summary.json#/backends/linear/axes/pitch/peak``: the file and a JSON
Pointer, RFC 6901, into it) and its exact value in
``data-value`` (Python's shortest repr, which reads back to the same float), beside the
rounded text a person reads: the browser tests compare the DOM with the files through
these, and a reader can see which key a cell shows.
"""

from __future__ import annotations

import html
import json
import math
import os
import posixpath
from pathlib import Path

import numpy as np

from finrocket_sim.report.html.assets import SCRIPTS

__all__ = ["SAMPLE_DIGITS", "Page", "cell", "fmt", "link_cell", "number_cell", "pointer"]

#: significant digits of a plotted sample (a plot's resolution is far coarser; the tables
#: carry the exact values)
SAMPLE_DIGITS = 6

#: what a page may load: itself and files (no network of any kind)
CSP = ("default-src 'none'; script-src 'unsafe-inline' 'unsafe-eval' file:; "
       "style-src 'unsafe-inline'; img-src file: data: blob:; media-src file:; "
       "font-src data:; connect-src 'none'")

STYLE = """
body{font:14px/1.45 system-ui,-apple-system,"Segoe UI",sans-serif;margin:0;color:#1c1c1c;
background:#fafafa}
header{background:#1f3b57;color:#fff;padding:14px 24px}
header h1{margin:0;font-size:20px}header .verdict{margin-top:4px;font-size:15px;opacity:.9}
header a{color:#cfe3ff}
main{padding:8px 24px 40px;max-width:1400px}
section{margin:18px 0}h2{font-size:17px;border-bottom:1px solid #ccd;padding-bottom:3px}
h3{font-size:15px;margin:12px 0 4px}
table{border-collapse:collapse;margin:6px 0;font-size:13px;background:#fff}
th,td{border:1px solid #d6d6de;padding:3px 7px;text-align:left;vertical-align:top}
td.n{text-align:right;font-variant-numeric:tabular-nums;white-space:nowrap}
th{background:#eef1f6}th.sort{cursor:pointer}th.sort:after{content:" \\2195";color:#889}
tr.off td{color:#999}
.plot{width:100%;height:330px;background:#fff;border:1px solid #e0e0e8;margin:6px 0}
.plot:empty::before{content:"plot: drawn once in view";display:block;padding:8px;color:#999}
.plot:not(:empty){display:flex;flex-direction:column}
.plot>.fig{flex:1 1 0;min-height:0;position:relative}
.plot canvas.preview{position:absolute;left:0;top:0;width:100%;height:100%}
.plot>.title{font-weight:600;padding:4px 10px 0}
.legend{display:flex;flex-wrap:wrap;justify-content:center;gap:1px 14px;padding:2px 8px 5px;
font-size:12px;color:#333}
.legend span{cursor:pointer;white-space:nowrap;user-select:none}.legend span.off{opacity:.35}
.legend i{display:inline-block;width:22px;margin-right:5px;vertical-align:middle;font-style:normal}
.legend i.mark{width:auto;font-size:15px;line-height:1}
.grid{display:grid;grid-template-columns:repeat(auto-fit,minmax(520px,1fr));gap:10px}
img.fig{max-width:100%;border:1px solid #e0e0e8;background:#fff}
video{max-width:100%}
code,pre{font:12px ui-monospace,Menlo,Consolas,monospace;background:#f0f0f4;padding:1px 4px}
pre{padding:6px;overflow-x:auto;white-space:pre-wrap}
.note{color:#555}.bad{color:#a01010;font-weight:600}.good{color:#106010;font-weight:600}
.scroll{max-height:560px;overflow:auto;border:1px solid #e0e0e8;content-visibility:auto;
contain-intrinsic-size:auto 560px}
"""

#: the page's script (page.js beside this file: the tables' sorting, the plots' loading,
#: previews and drawing), inlined into every page without its whole-line comments (half
#: its text: they are for its readers here, not for the browser)
PAGE_SCRIPT = "\n".join(
    line for line in Path(__file__).with_name("page.js").read_text(encoding="utf-8").splitlines()
    if not line.lstrip().startswith("//"))


def fmt(value, digits: int = 4) -> str:
    """A number as a person reads it: ``digits`` significant digits, '-' for none, 'nan'."""
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        return f"{value:.{digits}g}"
    return str(value)


def _json_value(value):
    """JSON-ready: NaN and infinities (which JSON cannot hold) become null."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _json_value(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_value(v) for v in value]
    return value


def _array_text(values: np.ndarray) -> str:
    """A JSON array of numbers rounded to SAMPLE_DIGITS significant digits (null for NaN).

    Rounded in floating point (x·10^k rounded, divided by the exact power of ten: the
    double nearest the short decimal, whose repr is that decimal) and written by the
    json module's C encoder: about 20 times faster than formatting each number."""
    v = np.asarray(values, dtype=float)
    finite = np.isfinite(v)
    exponent = np.zeros_like(v)
    nonzero = finite & (v != 0)
    exponent[nonzero] = np.floor(np.log10(np.abs(v[nonzero])))
    k = np.clip(SAMPLE_DIGITS - 1 - exponent, -300, 300)
    scale = 10.0 ** np.abs(k)
    with np.errstate(over="ignore", invalid="ignore"):
        rounded = np.where(k >= 0, np.round(v * scale) / scale, np.round(v / scale) * scale)
    rounded = np.where(np.isfinite(rounded), rounded, v)
    if finite.all():
        return json.dumps(rounded.tolist(), separators=(",", ":"))
    return json.dumps([x if ok else None for x, ok in zip(rounded.tolist(), finite.tolist(),
                                                          strict=True)],
                      separators=(",", ":"))


def _script_json(obj) -> str:
    """JSON safe inside a <script> element (no '</' can end it early); numpy arrays in
    obj are written as number arrays (rounded, `_array_text`) without a Python loop."""
    arrays: list[np.ndarray] = []

    def lift(value):
        if isinstance(value, np.ndarray):
            arrays.append(value)
            return f"\x00{len(arrays) - 1}\x00"
        if isinstance(value, dict):
            return {k: lift(v) for k, v in value.items()}
        if isinstance(value, (list, tuple)):
            return [lift(v) for v in value]
        return value

    text = json.dumps(_json_value(lift(obj)), allow_nan=False, separators=(",", ":"))
    if arrays:
        pieces = text.split('"\\u0000')
        out = [pieces[0]]
        for piece in pieces[1:]:
            index, rest = piece.split('\\u0000"', 1)
            out.append(_array_text(arrays[int(index)]) + rest)
        text = "".join(out)
    return text.replace("</", "<\\/")


def pointer(base: str, *parts) -> str:
    """``FILE#/a/b`` (a JSON Pointer into FILE: '~' and '/' in a name escaped as ~0, ~1);
    ``base`` a file name or a pointer already, extended by ``parts``."""
    text = base if "#" in base else f"{base}#"
    return text + "".join("/" + str(p).replace("~", "~0").replace("/", "~1") for p in parts)


def number_cell(value, key: str | None = None, *, digits: int = 4) -> str:
    """A <td> for one number, with its source key and exact value for the tests."""
    attrs = ' class="n"'
    if key is not None:
        attrs += f' data-key="{html.escape(key)}"'
    if isinstance(value, (int, float)) and not isinstance(value, bool) and value is not None:
        attrs += f' data-value="{html.escape(repr(value))}"'
    return f"<td{attrs}>{html.escape(fmt(value, digits))}</td>"


class Page:
    """A page under construction: ``add`` HTML pieces, then ``write``.

    Args:
        title: The heading (and the window's title).
        verdict: One line under the heading (what the output says in a sentence).
    """

    def __init__(self, title: str, verdict: str = "") -> None:
        self.title = title
        self.verdict = verdict
        self.parts: list[str] = []
        self._plots = 0

    # -- pieces ------------------------------------------------------------------------
    def add(self, markup: str) -> None:
        self.parts.append(markup)

    def section(self, heading: str, anchor: str | None = None) -> None:
        ident = f' id="{html.escape(anchor)}"' if anchor else ""
        self.add(f"<h2{ident}>{html.escape(heading)}</h2>")

    def text(self, text: str, cls: str = "") -> None:
        c = f' class="{cls}"' if cls else ""
        self.add(f"<p{c}>{html.escape(text)}</p>")

    def table(self, header: list[str], rows: list[list[str]], *, sortable: bool = False,
              row_class: list[str] | None = None, scroll: bool = False) -> None:
        """rows: lists of ready <td> cells (see `cell`, `number_cell`)."""
        cls = ' class="sortable"' if sortable else ""
        head = "".join(f"<th>{html.escape(h)}</th>" for h in header)
        body = []
        for i, row in enumerate(rows):
            rc = f' class="{row_class[i]}"' if row_class and row_class[i] else ""
            body.append(f"<tr{rc}>{''.join(row)}</tr>")
        markup = f"<table{cls}><thead><tr>{head}</tr></thead><tbody>{''.join(body)}</tbody></table>"
        self.add(f'<div class="scroll">{markup}</div>' if scroll else markup)

    def plot(self, series: list[dict], frame: dict, *, height: int | None = None) -> None:
        """An interactive plot, drawn in the browser by the page's script (page.js's
        ``draw``, with BokehJS) from a small description of what is drawn:

        ``series``: ``{"kind": "line", "name", "x", "y", "dash": "solid"|"dash"|"dot",
        "color", "width", "markers": bool}``, ``{"kind": "markers", "name", "x", "y",
        "marker": "x"|"circle"|..., "size"}``, ``{"kind": "histogram", "name", "edges",
        "counts"}`` (binned here, `pages.common.histogram`), ``{"kind": "heatmap", "x":
        [category], "y": [category], "z": [[value per x] per y], "zmin", "zmax", "palette":
        "viridis"|"diverging", "digits", "value": the values' name}``.
        ``frame``: ``{"title", "x": {"title", "categories", "reversed"}, "y": {...},
        "hover": "x" (the values under the pointer's abscissa) | "closest", "equal": bool
        (one unit as long on both axes), "vlines": [{"x", "color", "dash"}]}``."""
        self._plots += 1
        ident = f"plot{self._plots}"
        style = f' style="height:{height}px"' if height else ""
        self.add(f'<div class="plot" id="{ident}"{style}></div>'
                 f'<script type="application/json" class="plot-spec" data-target="{ident}">'
                 f"{_script_json({**frame, 'series': series})}</script>")

    def image(self, src: str, alt: str) -> None:
        self.add(f'<img class="fig" src="{html.escape(src)}" alt="{html.escape(alt)}" '
                 '>')

    def video(self, src: str) -> None:
        self.add(f'<video src="{html.escape(src)}" controls preload="metadata"></video>')

    # -- the file ----------------------------------------------------------------------
    def html(self, script_href: str | None, links: list[tuple[str, str]] = ()) -> str:
        """The page; ``script_href`` is where the plotting script (`assets.SCRIPT`) is,
        relative to it; its companions (`assets.SCRIPTS`) are beside it."""
        # loaded by page.js once a plot nears the view (file: URLs, as CSP allows)
        hrefs = ([posixpath.join(posixpath.dirname(script_href), name) for name in SCRIPTS]
                 if script_href else [])
        script = (f' data-plot-scripts="{html.escape(" ".join(hrefs))}"'
                  if hrefs and self._plots else "")
        nav = " · ".join(f'<a href="{html.escape(h)}">{html.escape(t)}</a>' for t, h in links)
        verdict = f'<div class="verdict">{html.escape(self.verdict)}</div>' if self.verdict else ""
        missing = ('<p id="noscript" class="bad" hidden>The plotting script '
                   f'({html.escape(", ".join(hrefs))}) is missing: run '
                   '<code>finrocket-sim report</code> on the output tree to put it back; '
                   'the tables below are complete without it.</p>')
        return ("<!doctype html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
                f'<meta http-equiv="Content-Security-Policy" content="{CSP}">'
                '<meta name="viewport" content="width=device-width,initial-scale=1">'
                f"<title>{html.escape(self.title)}</title><style>{STYLE}</style>"
                f"<script>{PAGE_SCRIPT}</script></head><body{script}>"
                f"<header><h1>{html.escape(self.title)}</h1>{verdict}"
                f"{'<div>' + nav + '</div>' if nav else ''}</header>"
                f"<main>{missing}{''.join(self.parts)}</main>"
                "<script>finrocketPage.start();</script></body></html>\n")

    def write(self, path: Path, script_href: str | None,
              links: list[tuple[str, str]] = ()) -> Path:
        """Write the page under a temporary name and rename it onto ``path``."""
        path = Path(path)
        tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
        tmp.write_text(self.html(script_href, links), encoding="utf-8")
        os.replace(tmp, path)
        return path


def cell(text, cls: str = "") -> str:
    """A <td> of plain text."""
    c = f' class="{cls}"' if cls else ""
    return f"<td{c}>{html.escape(fmt(text) if not isinstance(text, str) else text)}</td>"


def link_cell(text: str, href: str) -> str:
    return f'<td><a href="{html.escape(href)}">{html.escape(text)}</a></td>'
