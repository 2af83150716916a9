"""The pages in a real browser (Debian's chromium, driven by playwright): a run, the same
run with its video outside its folder, its comparison, a sweep, the quick envelope, a
controller design, the linear analysis, a regression check, a rig drive against the
emulator and the index, each opened from
file:// with no console error, no failed request and no request but files, every image
loads, every plot is drawn, the runs table sorts, and the numbers in the live DOM are the
ones in the output's files. Screenshots go to the test's tmp folder.

Without chromium or playwright the tests are skipped with one line saying why (``make
test`` installs chromium when it can); under CI (CI=true) they fail instead.
"""

from __future__ import annotations

import os
import shutil

import pytest

from finrocket_sim.cli.entry import main
from finrocket_sim.report.html import INDEX, REPORT
from finrocket_sim.report.html.assets import SCRIPTS
from tests.report.html_pages import (
    REPO,
    assert_cells_show_files,
    make_outputs,
    plot_specs,
    value_at,
)
from tests.rig.test_rig_drive import ROBUST_ARGS, EmulatorThread

pytestmark = pytest.mark.slow


def _chromium() -> str | None:
    return (os.environ.get("FINROCKET_CHROMIUM") or shutil.which("chromium")
            or shutil.which("chromium-browser"))


def _unavailable(reason: str):
    if os.environ.get("CI") == "true":
        pytest.fail(f"browser tests must run under CI: {reason}")
    pytest.skip(f"browser tests skipped: {reason}")


@pytest.fixture(scope="module")
def browser():
    exe = _chromium()
    if exe is None:
        _unavailable("no chromium on PATH (apt-get install chromium, or make test as root)")
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        _unavailable("the playwright package is not installed (pip install -e '.[test]')")
    with sync_playwright() as pw:
        b = pw.chromium.launch(executable_path=exe, args=["--no-sandbox"])
        yield b
        b.close()


@pytest.fixture(scope="module")
def out(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("browser")
    out = make_outputs(tmp, video=True)
    sweep = out / "sweep" / "lqr_pitch_robustness"
    assert main(["sweep", str(REPO / "sweeps" / "lqr_pitch_robustness.yaml"), "--runs", "4",
                 "--out", str(sweep)]) == 0
    assert main(["envelope", "--quick", "--jobs", "2", "--out",
                 str(out / "envelope" / "quick")]) == 0
    assert main(["design", str(REPO / "controllers" / "lqr.yaml"), "--plant", "analytic",
                 "--out", str(out / "design" / "lqr")]) == 0
    assert main(["analyze", "--preset", "paper", "--out", str(out / "analyze" / "paper")]) == 0
    assert main(["regress", "--only", "pitch_step_30deg", "--out",
                 str(out / "regress" / "check")]) == 0
    _video_outside(out, tmp)
    # a drive run against the emulator (in a thread, on a pty): its log and summary
    from finrocket_sim.params import load_preset
    from finrocket_sim.rig.emulator import EmulatorOptions

    emu = EmulatorThread(load_preset("paper"), EmulatorOptions())
    try:
        assert main(["rig", "drive", "paper:pitch", "--device", emu.device, "--log",
                     str(out / "rig-drive" / "pitch.csv"), "--duration", "2", "--quiet",
                     "--no-nonlinear", *ROBUST_ARGS]) == 0
    finally:
        emu.stop()
    assert main(["report", str(out)]) == 0
    return out


def _video_outside(out, tmp):
    """A copy of the run whose video lies outside its folder (where a video was made):
    its page links it by a relative path."""
    import json

    run = out / "run" / "short_pitch"
    if not (run / "run.mp4").is_file():
        return
    copy = out / "run" / "video_outside"
    shutil.copytree(run, copy)
    video = tmp / "videos" / "run.mp4"
    video.parent.mkdir()
    (copy / "run.mp4").rename(video)
    summary = json.loads((copy / "summary.json").read_text())
    summary["video"]["path"] = str(video)
    (copy / "summary.json").write_text(json.dumps(summary))


def _open(browser, path, shots, name):
    """Open a page; (the page, what went wrong while it loaded)."""
    from playwright.sync_api import TimeoutError as PlaywrightTimeout

    page = browser.new_page(viewport={"width": 1280, "height": 900})
    trouble, requests = [], []
    page.on("console", lambda m: trouble.append(f"console {m.type}: {m.text}")
            if m.type in ("error", "warning") else None)
    page.on("pageerror", lambda e: trouble.append(f"page error: {e}"))
    page.on("requestfailed", lambda r: trouble.append(f"request failed: {r.url}"))
    page.on("request", requests.append)
    page.goto(path.as_uri())
    # the plots load as they come into view; every one of them now
    page.evaluate("window.finrocketPage && finrocketPage.drawAll()")
    page.wait_for_function("document.body.dataset.ready === '1'", timeout=120_000)
    trouble += [f"not a file: {r.url}" for r in requests if not r.url.startswith("file://")]
    images = page.evaluate("Array.from(document.images).map(i => [i.src, i.complete && "
                           "i.naturalWidth > 0])")
    trouble += [f"image not loaded: {src}" for src, ok in images if not ok]
    videos = page.evaluate("Array.from(document.querySelectorAll('video')).map(v => [v.src, "
                           "v.readyState >= 1 && !v.error])")
    trouble += [f"video not loaded: {src}" for src, ok in videos if not ok]
    try:  # every plot's canvas painted (at once, as a rule: the page is ready)
        page.wait_for_function(f"({DRAWN_JS}).every(d => d)", timeout=10_000)
    except PlaywrightTimeout:
        drawn = page.evaluate(DRAWN_JS)
        trouble.append(f"{drawn.count(False)} of {len(drawn)} plots not drawn")
    shot = shots / f"{name}.png"
    page.screenshot(path=str(shot))
    assert shot.stat().st_size > 10_000  # a picture of the page, not an empty frame
    return page, trouble


#: per plot (div.plot), whether BokehJS drew it: a figure in it whose canvas (inside its
#: shadow roots) is at least 100 x 100 pixels and holds non-white pixels
DRAWN_JS = """Array.from(document.querySelectorAll('div.plot')).map(d => {
  const canvases = root => Array.from(root.querySelectorAll('*')).reduce((all, e) =>
    e.shadowRoot ? all.concat(canvases(e.shadowRoot)) : all,
    Array.from(root.querySelectorAll('canvas')));
  return d.querySelector('.bk-Figure') !== null && canvases(d).some(c => {
    if (c.width < 100 || c.height < 100) { return false; }
    const px = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
    for (let i = 0; i < px.length; i += 4) {
      if (px[i + 3] > 0 && Math.min(px[i], px[i + 1], px[i + 2]) < 200) { return true; } }
    return false; }); })"""


def _dom_numbers(page):
    return page.evaluate("Array.from(document.querySelectorAll('[data-key]')).map(e => "
                         "[e.dataset.key, e.dataset.value === undefined ? null : "
                         "e.dataset.value, e.textContent])")


@pytest.mark.parametrize("output, least", [("run/short_pitch/report.html", 30),
                                           ("compare/short_pitch/report.html", 9),
                                           ("sweep/lqr_pitch_robustness/report.html", 40),
                                           ("envelope/quick/report.html", 8),
                                           ("design/lqr/report.html", 30),
                                           ("analyze/paper/report.html", 40),
                                           ("regress/check/report.html", 54),
                                           ("run/video_outside/report.html", 30),
                                           ("rig-drive/pitch.csv.report.html", 20)])
def test_a_page_opens_clean_and_shows_the_files_numbers(browser, out, tmp_path, output,
                                                         least):
    folder = (out / output).parent
    if output.startswith("run/video_outside") and not folder.is_dir():
        pytest.skip("no video was made here (no OpenGL): nothing outside the folder to link")
    page, trouble = _open(browser, out / output, tmp_path, output.replace("/", "_"))
    assert trouble == []  # (a video, where the run made one, loaded: _open checks it)
    if output.startswith("run/video_outside"):
        assert page.evaluate("Array.from(document.querySelectorAll('video')).map(v => "
                             "v.getAttribute('src'))") == ["../../../videos/run.mp4"]
    elif output.startswith("run/"):
        video = value_at(folder, "summary.json#/video")
        made = "error" not in video
        assert page.evaluate("document.querySelectorAll('video').length") == int(made)
    assert_cells_show_files(folder, _dom_numbers(page), least)
    page.close()


def test_the_index_links_every_output_and_the_runs_table_sorts(browser, out, tmp_path):
    page, trouble = _open(browser, out / INDEX, tmp_path, "index")
    assert trouble == []
    links = page.evaluate("Array.from(document.querySelectorAll('td a')).map(a => "
                          "a.getAttribute('href'))")
    assert sorted(links) == sorted([*(f"{o}/{REPORT}" for o in
                                      ("run/short_pitch", "compare/short_pitch",
                                       "sweep/lqr_pitch_robustness", "envelope/quick",
                                       "design/lqr", "analyze/paper", "regress/check",
                                       *(["run/video_outside"] if (out / "run" /
                                         "video_outside").is_dir() else []))),
                                    "rig-drive/pitch.csv.report.html"])
    page.close()
    page, trouble = _open(browser, out / "sweep" / "lqr_pitch_robustness" / REPORT,
                          tmp_path, "sweep_sorted")
    column = "pitch_overshoot_pct"
    header = page.locator("table.sortable th", has_text=column)
    for order in (sorted, lambda v: sorted(v, reverse=True)):
        header.click()
        shown = page.evaluate(
            "(col) => { const t = document.querySelector('table.sortable'); "
            "const i = Array.from(t.tHead.rows[0].cells).findIndex(c => c.textContent === col);"
            " return Array.from(t.tBodies[0].rows).map(r => parseFloat(r.cells[i].dataset"
            ".value)); }", column)
        assert len(shown) == 4 and shown == order(shown)
    page.close()


def test_the_plots_load_as_they_come_into_view(browser, out):
    # the sweep's page opened at the top: its tables sort, and no plotting script is
    # loaded until a plot is scrolled into view; then the plots in view are drawn
    page = browser.new_page(viewport={"width": 1280, "height": 600})
    requests = []
    page.on("request", lambda r: requests.append(r.url))
    page.goto((out / "sweep" / "lqr_pitch_robustness" / REPORT).as_uri())
    page.wait_for_timeout(1000)
    top = page.evaluate("document.querySelector('div.plot').getBoundingClientRect().top")
    assert top > 600  # below the window at first (the tables come first)
    assert not [u for u in requests if u.endswith(SCRIPTS)]
    page.locator("table.sortable th", has_text="pitch_overshoot_pct").click()
    assert page.evaluate("document.querySelector('table.sortable th.sort[data-dir]') "
                         "!== null")
    page.evaluate("document.querySelector('div.plot').scrollIntoView()")
    page.wait_for_function(f"({DRAWN_JS})[0]", timeout=120_000)
    loaded = sorted(u.rsplit("/", 1)[-1] for u in requests if u.endswith(SCRIPTS))
    assert loaded == sorted(SCRIPTS)  # BokehJS and its plotting API, once each
    page.close()


def test_a_page_opened_at_a_plot_asks_for_its_scripts_as_its_body_ends(browser, out):
    # a link to #plotN: the scripts are requested by the page's script at the end of the
    # body (before DOMContentLoaded), not once the observer reports, a frame later; opened
    # at its top with no plot in the window, they are not requested at all (the test above)
    page = browser.new_page(viewport={"width": 1280, "height": 600})
    page.goto((out / "sweep" / "lqr_pitch_robustness" / REPORT).as_uri() + "#plot1")
    page.wait_for_function(f"({DRAWN_JS})[0]", timeout=120_000)
    asked, parsed = page.evaluate(
        "[performance.getEntriesByName('plot-script-requested')[0].startTime, "
        "performance.getEntriesByType('navigation')[0].domContentLoadedEventStart]")
    assert asked < parsed
    page.close()


#: the text of every hover tooltip shown (BokehJS draws them inside its shadow roots)
TOOLTIPS_JS = """() => {
  const text = root => Array.from(root.childNodes).map(n => n.nodeType === 3 ? n.textContent
    : (n.shadowRoot ? text(n.shadowRoot) : '') + (n.nodeType === 1 && n.tagName !== 'STYLE'
       ? text(n) : '')).join(' ');
  const tips = root => Array.from(root.querySelectorAll('*')).reduce((all, e) =>
    e.shadowRoot ? all.concat(tips(e.shadowRoot)) : all,
    Array.from(root.querySelectorAll('.bk-Tooltip')));
  return tips(document).map(t => text(t.shadowRoot || t).replace(/\\s+/g, ' ').trim())
    .filter(t => t); }"""

#: the first drawn figure's x range and its tools
X_RANGE_JS = """() => { const f = Bokeh.documents[0].roots()[0];
  return [f.x_range.start, f.x_range.end, f.toolbar.tools.map(t => t.type)]; }"""


def test_a_plot_shows_the_values_under_the_pointer_pans_and_resets(browser, out):
    # the run's first plot, opened at it: the pointer over it shows each line's name and
    # its sample at that time (the page's own numbers, 5 significant digits); a drag pans
    # the time axis, the toolbar's reset puts it back
    import re

    import numpy as np

    path = out / "run" / "short_pitch" / REPORT
    spec = plot_specs(path)[0]
    page = browser.new_page(viewport={"width": 1280, "height": 900})
    page.goto(path.as_uri() + "#plot1")
    page.wait_for_function("document.querySelector('#plot1[data-drawn]') !== null",
                           timeout=120_000)
    box = page.locator("#plot1 .fig").bounding_box()
    page.mouse.move(box["x"] + 0.4 * box["width"], box["y"] + 0.4 * box["height"])
    page.wait_for_function(f"({TOOLTIPS_JS})().length > 0", timeout=10_000)
    shown = page.evaluate(TOOLTIPS_JS)
    lines = {s["name"]: s for s in spec["series"]}
    x_title, y_title = spec["x"]["title"], spec["y"]["title"]
    assert len(shown) >= 1
    for tip in shown:
        m = re.fullmatch(rf"(.+) {re.escape(x_title)}: (\S+) {re.escape(y_title)}: (\S+)", tip)
        assert m, tip
        line = lines[m[1]]
        i = int(np.argmin(np.abs(np.array(line["x"], dtype=float) - float(m[2]))))
        assert f"{line['x'][i]:.5g}" == m[2] and f"{line['y'][i]:.5g}" == m[3], tip
    start, end, tools = page.evaluate(X_RANGE_JS)
    assert {"PanTool", "BoxZoomTool", "WheelZoomTool", "ResetTool", "HoverTool"} <= set(tools)
    page.mouse.move(box["x"] + 300, box["y"] + 150)
    page.mouse.down()
    page.mouse.move(box["x"] + 200, box["y"] + 150, steps=5)
    page.mouse.up()
    moved = page.evaluate(X_RANGE_JS)
    assert moved[0] > start + 0.05 * (end - start) and moved[1] > end  # panned later in time
    page.locator("#plot1 .bk-tool-icon-reset").first.click()
    page.wait_for_function(f"({X_RANGE_JS})()[0] === {start!r}", timeout=10_000)
    page.close()


def test_a_page_without_its_plotting_script_says_so_and_keeps_its_tables(browser, out,
                                                                          tmp_path):
    # a copy of the run's folder whose tree lacks BokehJS's plotting API: the page still
    # becomes ready, names the missing script, and shows its tables
    tree = tmp_path / "out"
    shutil.copytree(out / "run" / "short_pitch", tree / "run" / "short_pitch")
    shutil.copy(out / SCRIPTS[0], tree / SCRIPTS[0])  # the library, not its API
    page = browser.new_page(viewport={"width": 1280, "height": 900})
    errors = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.goto((tree / "run" / "short_pitch" / REPORT).as_uri())
    page.evaluate("finrocketPage.drawAll()")
    page.wait_for_function("document.body.dataset.ready === '1'", timeout=60_000)
    note = page.locator("#noscript")
    assert note.is_visible() and SCRIPTS[1] in note.text_content()
    assert page.evaluate("document.querySelectorAll('td[data-key]').length") >= 30
    assert page.evaluate("document.querySelectorAll('div.plot[data-drawn]').length") == 0
    assert errors == []
    page.close()


#: per plot in the window (div.plot), [its id, whether it holds the page's own preview, the
#: preview's size against its figure box's, pixels of the first and second series' colours]
PREVIEWS_JS = """() => Array.from(document.querySelectorAll('div.plot')).filter(d => {
    const r = d.getBoundingClientRect(); return r.bottom > 0 && r.top < innerHeight; })
  .map(d => { const c = d.querySelector('.fig > canvas.preview'), f = d.querySelector('.fig');
    if (!c) { return [d.id, false]; }
    const px = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
    const near = (i, rgb) => Math.abs(px[i] - rgb[0]) < 12 && Math.abs(px[i + 1] - rgb[1]) < 12
      && Math.abs(px[i + 2] - rgb[2]) < 12;
    let blue = 0, orange = 0;
    for (let i = 0; i < px.length; i += 4) {
      if (near(i, [0x1f, 0x77, 0xb4])) { blue += 1; } else if (near(i, [0xff, 0x7f, 0x0e])) {
        orange += 1; } }
    return [d.id, true, [c.clientWidth, c.clientHeight], [f.clientWidth, f.clientHeight],
            blue, orange, d.querySelector('.title').textContent,
            Array.from(d.querySelectorAll('.legend span')).map(s => s.textContent)]; })"""


def test_a_page_opened_at_its_plots_paints_previews_until_bokehjs_draws(browser, out,
                                                                        tmp_path):
    # the plots in the page's first window are painted by the page's own script from its
    # data (each line in its figure's colour, in a canvas of the figure's size, the title
    # and legend as HTML) as its body ends, before BokehJS has run: seen in a copy of the
    # run whose tree has no BokehJS at all, so that nothing else could have drawn them
    tree = tmp_path / "out"
    shutil.copytree(out / "run" / "short_pitch", tree / "run" / "short_pitch")
    path = tree / "run" / "short_pitch" / REPORT
    specs = {f"plot{i + 1}": s for i, s in enumerate(plot_specs(path))}
    page = browser.new_page(viewport={"width": 1280, "height": 900})
    errors = []
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.goto(path.as_uri() + "#plot1")
    page.wait_for_function("document.body.dataset.ready === '1'", timeout=60_000)
    page.wait_for_function("performance.getEntriesByName('view-previews').length > 0",
                           timeout=10_000)
    shown = page.evaluate(PREVIEWS_JS)
    assert len(shown) >= 4 and shown[0][0] == "plot1"
    for ident, preview, size, box, blue, orange, title, keys in shown:
        spec = specs[ident]
        assert preview and size == box and box[0] > 300 and box[1] > 200, ident
        assert blue > 30 and orange > 30 and blue + orange > 300, ident  # both lines
        assert title == spec["title"]
        assert keys == [s["name"] for s in spec["series"]]
    assert page.evaluate("document.querySelectorAll('canvas.preview').length") == len(shown)
    # a plot scrolled to later is previewed as it comes into view
    last = f"plot{len(specs)}"
    assert last not in [s[0] for s in shown]
    page.evaluate(f"document.getElementById('{last}').scrollIntoView()")
    page.wait_for_function(f"document.querySelector('#{last} canvas.preview') !== null",
                           timeout=10_000)
    assert errors == []
    page.close()
    # with BokehJS there: the previews are on screen before it has run, and each gives its
    # place to the interactive figure (no preview left once the plots in view are drawn)
    page = browser.new_page(viewport={"width": 1280, "height": 900})
    trouble = []
    page.on("console", lambda m: trouble.append(m.text) if m.type in ("error", "warning")
            else None)
    page.on("pageerror", lambda e: trouble.append(str(e)))
    page.goto((out / "run" / "short_pitch" / REPORT).as_uri() + "#plot1")
    page.wait_for_function("performance.getEntriesByName('view-plots').length > 0",
                           timeout=120_000)
    previewed, script = page.evaluate(
        "['view-previews', 'plot-script'].map(n => performance.getEntriesByName(n)[0]"
        ".startTime)")
    assert previewed < script
    drawn = page.evaluate(PREVIEWS_JS)
    assert [d[0] for d in drawn] == [s[0] for s in shown]
    assert not any(d[1] for d in drawn)
    assert all(page.evaluate(DRAWN_JS)[:len(drawn)])
    assert trouble == []
    page.close()


def _previewable(spec: dict) -> bool:
    """A plot the page previews: heat maps and axes over categories wait for BokehJS."""
    return (not any(s["kind"] == "heatmap" for s in spec["series"])
            and not (spec.get("x") or {}).get("categories")
            and not (spec.get("y") or {}).get("categories"))


#: how many pixels of a plot's preview are in colour: its axes, grid, ticks and labels are
#: grey (equal channels), so these are its data (lines, markers, bars, marker lines)
COLOURED_JS = """id => { const c = document.querySelector('#' + id + ' canvas.preview');
  const px = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
  let n = 0; for (let i = 0; i < px.length; i += 4) {
    const hi = Math.max(px[i], px[i + 1], px[i + 2]), lo = Math.min(px[i], px[i + 1], px[i + 2]);
    if (hi - lo > 40) { n += 1; } }
  return n; }"""


@pytest.mark.parametrize("folder", ["sweep/lqr_pitch_robustness", "design/lqr"])
def test_every_kind_of_plot_is_previewed_without_an_error(browser, out, tmp_path, folder):
    # the sweep's histograms with their target lines and the design's z-plane (x markers,
    # the unit circle, equal aspect) and loop plots: each previewable plot, scrolled to in
    # a tree without BokehJS, gets a preview with something painted in it, and no preview
    # fails (the page's script says so on the console when one does)
    tree = tmp_path / "out"
    shutil.copytree(out / folder, tree / folder)
    path = tree / folder / REPORT
    specs = {f"plot{i + 1}": s for i, s in enumerate(plot_specs(path))}
    assert any(_previewable(s) for s in specs.values())
    page = browser.new_page(viewport={"width": 1280, "height": 900})
    trouble = []
    page.on("console", lambda m: trouble.append(m.text) if "not previewed" in m.text else None)
    page.on("pageerror", lambda e: trouble.append(str(e)))
    page.goto(path.as_uri() + "#plot1")
    page.wait_for_function("document.body.dataset.ready === '1'", timeout=60_000)
    counts = []
    for ident, spec in specs.items():
        page.evaluate(f"document.getElementById('{ident}').scrollIntoView()")
        if not _previewable(spec):
            continue
        page.wait_for_function(f"document.querySelector('#{ident} canvas.preview') !== null",
                               timeout=10_000)
        coloured = page.evaluate(COLOURED_JS, ident)
        counts.append(coloured)
        assert coloured > 100, (ident, coloured)  # a thin line across the plot: ~500
    assert trouble == []
    page.close()
