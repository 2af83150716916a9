"""report.html in every output folder: written with the command's own files and listed in
its manifest, showing the numbers of summary.json / table.json exactly, loading nothing but
the one plotting script of its output tree; `finrocket-sim report` rebuilds them and the
index. (The same pages in a real browser: test_html_browser.py.)"""

from __future__ import annotations

import hashlib
import json
import re
from pathlib import Path

import pytest

from finrocket_sim.cli.entry import main
from finrocket_sim.report.html import INDEX, REPORT
from finrocket_sim.report.html.assets import SCRIPTS, bokeh_js
from tests.report.html_pages import make_outputs, page_cells, plot_specs, value_at


@pytest.fixture(scope="module")
def out(tmp_path_factory):
    return make_outputs(tmp_path_factory.mktemp("pages"))


def _sha(path):
    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.mark.parametrize("output", ["run/short_pitch", "compare/short_pitch"])
def test_the_page_is_part_of_the_output_and_its_manifest(out, output):
    folder = out / output
    page = folder / REPORT
    man = json.loads((folder / "manifest.json").read_text())
    entry = {f["name"]: f for f in man["files"]}[REPORT]
    assert entry["bytes"] == page.stat().st_size and entry["sha256"] == _sha(page)
    assert man["complete"]


@pytest.mark.parametrize("output, least", [("run/short_pitch", 30), ("compare/short_pitch", 9)])
def test_every_number_shown_is_the_files_value(out, output, least):
    folder = out / output
    cells = [c for c in page_cells(folder / REPORT) if "#" in c[0]]
    assert len(cells) >= least  # the tables are there (run: 2 backends x 3 axes x 6 figures)
    for key, exact, shown in cells:
        value = value_at(folder, key)
        if value is None:
            assert exact is None and shown == "-", key
            continue
        assert exact is not None and float(exact) == value, key  # the same float, exactly
        # the text a person reads: the value to 4 significant digits (half a unit of the
        # 4th digit apart at most)
        if isinstance(value, float):
            assert abs(float(shown) - value) <= 5e-4 * abs(value) + 1e-300, (key, shown)
        else:
            assert int(shown) == value


def test_the_page_loads_only_the_trees_script(out):
    # one copy of BokehJS per output tree, the installed bokeh's bytes; the page names
    # it relatively and names no other script, style sheet or network address
    for name in SCRIPTS:
        assert (out / name).read_bytes() == bokeh_js(name).read_bytes()
    for output in ("run/short_pitch", "compare/short_pitch"):
        text = (out / output / REPORT).read_text()
        sources = re.findall(r'<(?:script|img|video|link|iframe)[^>]*\b(?:src|href)="([^"]+)"',
                             text)
        # the plotting scripts: loaded by the page's own script once a plot nears the view
        assert re.findall(r'<body data-plot-scripts="([^"]+)">', text) == [
            " ".join(f"../../{name}" for name in SCRIPTS)]
        assert not re.findall(r"<script[^>]*\bsrc=", text)
        assert all("://" not in s and not s.startswith("//") for s in sources), sources
        assert not any((out / output / name).exists() for name in SCRIPTS)


def test_the_plots_are_described_not_spelled_in_a_librarys_terms(out):
    # each plot a frame (title, axis titles) and its series: the run's lines per backend,
    # decimated to DISPLAY_POINTS at most, the references dashed; no plotting library's
    # own vocabulary (traces, layouts) in them
    from finrocket_sim.report.html.series import DISPLAY_POINTS

    specs = plot_specs(out / "run" / "short_pitch" / REPORT)
    assert len(specs) >= 5
    for spec in specs:
        assert set(spec) <= {"title", "x", "y", "hover", "equal", "vlines", "series"}
        assert spec["x"]["title"] == "t [s]" and spec["y"]["title"] and spec["series"]
        for line in spec["series"]:
            assert line["kind"] == "line" and line["dash"] in ("solid", "dash", "dot")
            assert len(line["x"]) == len(line["y"]) <= DISPLAY_POINTS + 4
    names = [line["name"] for spec in specs for line in spec["series"]]
    assert {"linear", "nonlinear"} <= set(names)
    assert all(line["dash"] == "dash" for spec in specs for line in spec["series"]
               if line["name"].startswith("reference"))


def test_report_rebuilds_every_page_and_the_index(out, capsys):
    page = out / "run" / "short_pitch" / REPORT
    page.write_text("stale")
    assert main(["report", str(out)]) == 0
    assert capsys.readouterr().out.strip().splitlines()[-1] == f"wrote {out / INDEX}"
    assert page.read_text().startswith("<!doctype html>")
    man = json.loads((page.parent / "manifest.json").read_text())
    assert {f["name"]: f for f in man["files"]}[REPORT]["sha256"] == _sha(page)
    index = (out / INDEX).read_text()
    for output in ("run/short_pitch", "compare/short_pitch"):
        assert f'href="{output}/{REPORT}"' in index
    # the verdict of the run: the linear model's pitch fit from summary.json
    fit = value_at(out / "run" / "short_pitch",
                   "summary.json#/comparison/models/linear/pitch/theta_deg/nrmse_fit_pct")
    assert f"linear vs nonlinear pitch fit {fit:.3g} %" in index


def test_a_page_that_cannot_be_built_costs_no_output(tmp_path, monkeypatch, capsys):
    from finrocket_sim.report.html import pages

    def broken(*args, **kwargs):
        raise RuntimeError("no page today")

    monkeypatch.setattr(pages, "build_page", broken)
    monkeypatch.setattr("finrocket_sim.report.html.build_page", broken)
    out = make_outputs(tmp_path, nonlinear=False)
    folder = out / "run" / "short_pitch"
    assert (folder / "linear.csv").is_file() and not (folder / REPORT).exists()
    err = capsys.readouterr().err.strip().splitlines()  # progress lines may come too
    assert [line for line in err if "report.html" in line] == [
        "finrocket-sim: warning: report.html not written (RuntimeError: no page today); "
        "the command's files are; `finrocket-sim report` builds it"]


def test_report_refuses_a_tree_without_outputs(tmp_path, capsys):
    assert main(["report", str(tmp_path)]) == 2
    assert main(["report", str(tmp_path / "nowhere")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and all(line.startswith("finrocket-sim: error: ") for line in err)


def test_report_on_one_output_rebuilds_its_page_alone(out, capsys):
    folder = out / "run" / "short_pitch"
    before = sorted(p.name for p in folder.iterdir())
    assert main(["report", str(folder)]) == 0
    assert capsys.readouterr().out.strip().splitlines() == [f"wrote {folder / REPORT}"]
    assert sorted(p.name for p in folder.iterdir()) == before  # no index, no script copy
    man = json.loads((folder / "manifest.json").read_text())
    assert {f["name"]: f for f in man["files"]}[REPORT]["sha256"] == _sha(folder / REPORT)


def test_the_overlays_show_only_the_very_files_compared(out, tmp_path):
    # a copy of the tree whose table.json names the copy's CSVs: the same bytes, so the
    # page overlays them; once one changed (its SHA-256 no longer the manifest's), the
    # page shows the command's own figures only and says why
    import shutil

    from finrocket_sim.report.html import write_page

    tree = tmp_path / "out"
    shutil.copytree(out, tree)
    table = tree / "compare" / "short_pitch" / "table.json"
    doc = json.loads(table.read_text())
    for entry in (doc["reference"], *doc["models"]):
        entry["source"] = str(tree / "run" / "short_pitch" / Path(entry["source"]).name)
    table.write_text(json.dumps(doc))
    page = write_page(table.parent)
    assert page.read_text().count('class="plot-spec"') == len(doc["axes"])
    csv = tree / "run" / "short_pitch" / "linear.csv"
    csv.write_text(csv.read_text().replace("\n0,", "\n0.0,", 1))
    text = write_page(table.parent).read_text()
    assert 'class="plot-spec"' not in text and "changed since" in text


def test_a_video_outside_the_folder_is_linked_by_its_relative_path(out, tmp_path):
    # the run's summary names a video elsewhere: the page links it by its path relative to
    # the folder; once it is gone, the page says where it was written
    import os
    import shutil

    from finrocket_sim.report.html import write_page

    tree = tmp_path / "out"
    shutil.copytree(out, tree)
    run = tree / "run" / "short_pitch"
    video = tmp_path / "elsewhere" / "clip.mp4"
    video.parent.mkdir()
    video.write_bytes(b"\0" * 64)
    summary = json.loads((run / "summary.json").read_text())
    summary["video"] = {"path": str(video), "frames": 3, "fps": 10.0, "camera": "side",
                        "width": 160, "height": 120}
    (run / "summary.json").write_text(json.dumps(summary))
    text = write_page(run).read_text()
    src = re.findall(r'<video src="([^"]+)"', text)
    assert src == [Path(os.path.relpath(video, run)).as_posix()] == ["../../../elsewhere/clip.mp4"]
    assert (run / src[0]).resolve() == video.resolve()
    video.unlink()
    text = write_page(run).read_text()
    assert "<video" not in text and f"to {video}, and is not there now" in text


def test_a_run_with_its_video_outside_out_gets_its_page(tmp_path, capsys):
    # the command itself: --video outside --out, the page written without a warning
    from tests.report.html_pages import short_scenario

    video = tmp_path / "videos" / "v.mp4"
    run = tmp_path / "out" / "run" / "v"
    code = main(["run", str(short_scenario(tmp_path, 0.5)), "--no-plots", "--out", str(run),
                 "--video", str(video), "--width", "96", "--height", "72", "--fps", "10"])
    assert code in (0, 3)  # 3: no OpenGL here, the data written all the same
    assert "report.html not written" not in capsys.readouterr().err
    text = (run / REPORT).read_text()
    if code == 0:
        assert re.findall(r'<video src="([^"]+)"', text) == ["../../../videos/v.mp4"]
    else:
        assert "The video was not made" in text
