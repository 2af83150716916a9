"""What the page tests share: outputs made by the real commands, and the numbers a page
shows read back from its HTML."""

from __future__ import annotations

import json
from html.parser import HTMLParser
from pathlib import Path

from finrocket_sim.cli.entry import main

REPO = Path(__file__).resolve().parents[2]


def short_scenario(folder: Path, seconds: float = 2.0) -> Path:
    """The paper's pitch step, cut to a few seconds (the pages' content, not the physics,
    is under test)."""
    text = (REPO / "scenarios" / "paper_pitch_step.yaml").read_text()
    text = text.replace("duration: {value: 13, unit: s}", f"duration: {{value: {seconds}, "
                        "unit: s}")
    assert f"value: {seconds}" in text
    path = folder / "short_pitch.yaml"
    path.write_text(text)
    return path


def make_outputs(tmp: Path, *, nonlinear: bool = True, video: bool = False) -> Path:
    """out/run/short_pitch and out/compare/short_pitch under tmp, by the command line;
    with ``video`` the run renders a small video into its folder where OpenGL works (exit
    3 and no video where it does not: the run's files are written all the same)."""
    scen = short_scenario(tmp)
    out = tmp / "out"
    run = out / "run" / "short_pitch"
    backends = "linear,nonlinear" if nonlinear else "linear"
    extra = (["--video", str(run / "run.mp4"), "--width", "160", "--height", "120",
              "--fps", "10"] if video else [])
    assert main(["run", str(scen), "--backend", backends, "--no-plots", "--out", str(run),
                 *extra]) in ((0, 3) if video else (0,))
    if nonlinear:
        assert main(["compare", str(run / "linear.csv"), str(run / "nonlinear.csv"),
                     "--reference", "nonlinear", "--no-plots",
                     "--out", str(out / "compare" / "short_pitch")]) == 0
    return out


class Cells(HTMLParser):
    """Every element with a data-key: (key, exact value or None, the text shown)."""

    def __init__(self) -> None:
        super().__init__()
        self.cells: list[tuple[str, str | None, str]] = []
        self._open: list | None = None

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if "data-key" in a:
            self._open = [a["data-key"], a.get("data-value"), ""]

    def handle_data(self, data):
        if self._open is not None:
            self._open[2] += data

    def handle_endtag(self, tag):
        if self._open is not None:
            self.cells.append(tuple(self._open))
            self._open = None


def page_cells(page: Path) -> list[tuple[str, str | None, str]]:
    parser = Cells()
    parser.feed(page.read_text(encoding="utf-8"))
    return parser.cells


def plot_specs(page: Path) -> list[dict]:
    """The plots of a page as its script draws them: each plot's spec (its frame and its
    ``series``, `Page.plot`), in page order."""
    import re
    from html import unescape

    text = page.read_text(encoding="utf-8")
    return [json.loads(unescape(m).replace("<\\/", "</")) for m in
            re.findall(r'<script type="application/json" class="plot-spec"[^>]*>(.*?)</script>',
                       text, flags=re.S)]


def value_at(folder: Path, key: str):
    """The value a data-key names: ``FILE#/a/b/0`` (a JSON Pointer, RFC 6901, into the
    output folder's FILE)."""
    name, path = key.split("#", 1)
    node = json.loads((folder / name).read_text())
    for part in path.split("/")[1:]:
        part = part.replace("~1", "/").replace("~0", "~")
        node = node[int(part)] if isinstance(node, list) else node[part]
    return node


def assert_cells_show_files(folder: Path, cells, least: int) -> list:
    """Every number cell ``(data-key, exact value, shown text)`` that names a file's value
    holds that value exactly (a missing value is shown as "-"); at least `least` of them."""
    cells = [c for c in cells if "#" in c[0]]
    assert len(cells) >= least
    for key, exact, shown in cells:
        value = value_at(folder, key)
        if value is None:
            assert exact is None and shown == "-", key
        else:
            assert exact is not None and float(exact) == value, key
    return cells
