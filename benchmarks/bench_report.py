"""How fast the report pages open in headless Chromium: a 1024-run sweep's page and a
13 s run sampled at 1 kHz, next to baselines measured in the same browser and run: an
empty page, and a page that loads only the plotting script (BokehJS: bokeh.min.js and
bokeh-api.min.js, the floor of every page with a plot; with ``--before``, plotly.js alone
too, the script of the pages before).

    python benchmarks/bench_report.py [--work DIR] [--runs 1024] [--repeat 5]
                                      [--before PACKAGE_DIR]

The outputs are made by the real commands (``run`` on a copy of the paper's pitch step
with ``sample_rate: 1000 Hz``, ``sweep sweeps/lqr_pitch_robustness.yaml --runs N``), then
``report`` writes the pages; with ``--work DIR`` an output already there is reused (the
sweep takes minutes). ``--before DIR`` also measures the same outputs' pages as another
copy of the package writes them (a folder holding its ``finrocket_sim/``, e.g. from
``git archive COMMIT finrocket_sim``; the plotly pages of before BokehJS need the plotly
package installed), in the same browser and run.

Each page is opened ``--repeat`` times (after one warm-up) in three ways, in rounds (every
page once in each way a round, so that the pages compared see the same load). As opened:
nothing scrolled, times to the first contentful paint (text and tables readable) and to
the end of DOMContentLoaded (the page's own script has run: the tables sort), and the main
thread's long tasks (over 50 ms) in its first 2 s, in all. In view: opened at its first
plot (``report.html#plot1``, as a link to the plots opens it), times to the previews of
the plots in the window on screen (the page's own drawing of them before BokehJS: the
"view-previews" mark, made in the task after their frame, or the first contentful paint
where that came later), to the plotting script having run and
to the interactive plots in the window drawn (the "view-plots" mark).
Every plot: the page asked to draw all its plots at once (``finrocketPage.drawAll()``; a
page that draws them all by itself is left to it), times to the plotting script having
run, to the first plot and to every plot drawn (``document.body.dataset.ready``).
Medians, best in brackets, milliseconds from the navigation's start.

Needs Debian's chromium (or FINROCKET_CHROMIUM) and the playwright package.
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from finrocket_sim.report.html.assets import SCRIPTS  # noqa: E402

CLI = [sys.executable, "-m", "finrocket_sim"]

#: long tasks of the main thread, recorded from the page's start (an init script)
LONG_TASKS_JS = """window.__long = [];
new PerformanceObserver(l => l.getEntries().forEach(e => window.__long.push(
  [e.startTime, e.duration]))).observe({type: 'longtask', buffered: true});"""

OPENED_JS = """() => {
  const at = n => { const e = performance.getEntriesByName(n)[0]; return e ? e.startTime : NaN; };
  const nav = performance.getEntriesByType('navigation')[0];
  const busy = window.__long.filter(t => t[0] < 2000).reduce((s, t) => s + t[1], 0);
  return [at('first-contentful-paint'), nav.domContentLoadedEventEnd, busy];
}"""

# the plotting script's mark: "plot-script" (BokehJS pages), "plotly" (the pages before)
PLOTS_JS = """() => {
  const at = n => { const e = performance.getEntriesByName(n)[0]; return e ? e.startTime : NaN; };
  const script = isNaN(at('plot-script')) ? at('plotly') : at('plot-script');
  return [script, at('first-plot'), performance.now()];
}"""

IN_VIEW_JS = """() => {
  const at = n => { const e = performance.getEntriesByName(n)[0]; return e ? e.startTime : NaN; };
  const script = isNaN(at('plot-script')) ? at('plotly') : at('plot-script');
  // the previews on screen: their mark (made in the task after their frame), or the first
  // contentful paint where that came later (the frame presented: the previews in it, the
  // page's first frame holding them when its body ended before any paint)
  const preview = Math.max(at('view-previews'), at('first-contentful-paint'));
  return [preview, script, at('view-plots')];
}"""

#: the page in view is drawn (or has no plot: nothing to wait for)
VIEW_DONE_JS = """() => !document.querySelector('div.plot') ||
  performance.getEntriesByName('view-plots').length > 0 ||
  document.body.dataset.ready === '1'"""


def _cli(*args, cwd):
    r = subprocess.run([*CLI, *map(str, args)], cwd=cwd, capture_output=True, text=True,
                       env={**os.environ, "PYTHONPATH": str(REPO)})
    if r.returncode != 0:
        sys.exit(f"bench_report: {' '.join(map(str, args))} failed:\n{r.stderr}")


def make_outputs(work: Path, runs: int) -> dict[str, Path]:
    out = work / "out"
    run = out / "run" / "pitch_step_1khz"
    if not (run / "manifest.json").is_file():
        text = (REPO / "scenarios" / "paper_pitch_step.yaml").read_text()
        text = text.replace("sample_rate: {value: 100, unit: Hz}",
                            "sample_rate: {value: 1000, unit: Hz}")
        assert "value: 1000, unit: Hz" in text
        scen = work / "pitch_step_1khz.yaml"
        scen.write_text(text.replace("name: paper_pitch_step", "name: pitch_step_1khz"))
        print(f"making a 13 s, 1 kHz run on both backends -> {run}", flush=True)
        _cli("run", scen, "--backend", "linear,nonlinear", "--no-plots", "--out", run,
             cwd=work)
    sweep = out / "sweep" / f"lqr_pitch_robustness_{runs}"
    if not (sweep / "summary.json").is_file():
        print(f"making a {runs}-run sweep -> {sweep} (minutes)", flush=True)
        _cli("sweep", REPO / "sweeps" / "lqr_pitch_robustness.yaml", "--runs", runs,
             "--out", sweep, cwd=work)
    _cli("report", out, cwd=work)
    base = out / "baseline"
    base.mkdir(exist_ok=True)
    (base / "empty.html").write_text("<!doctype html><html><head><meta charset='utf-8'>"
                                     "</head><body><p>empty</p><script>document.body."
                                     "dataset.ready='1'</script></body></html>\n")
    _script_only(base / "script_only.html", SCRIPTS, "BokehJS")
    return {"empty page (baseline)": base / "empty.html",
            "BokehJS alone (baseline)": base / "script_only.html",
            "run, 13 s at 1 kHz, 2 backends": run / "report.html",
            f"sweep, {runs} runs": sweep / "report.html"}


def _script_only(path: Path, scripts, what: str) -> None:
    """A page that loads the plotting scripts (in the tree's root, ``..``) as the pages load
    them (script elements added once asked, fetched together and run in order), ready once
    they have run."""
    names = ", ".join(f"'../{name}'" for name in scripts)
    path.write_text(
        "<!doctype html><html><head><meta charset='utf-8'><script>document.addEventListener("
        f"'DOMContentLoaded', () => {{ let left = {len(scripts)}; [{names}].forEach(src => {{ "
        "const s = document.createElement('script'); s.src = src; s.async = false; "
        "s.onload = () => { left -= 1; if (!left) { performance.mark('plot-script'); "
        "document.body.dataset.ready = '1'; } }; document.head.appendChild(s); }); });"
        f"</script></head><body><p>{what} only</p></body></html>\n")


def before_pages(work: Path, pages: dict[str, Path], package: Path) -> dict[str, Path]:
    """The run's and the sweep's pages as another copy of the package writes them: the
    outputs copied to WORK/before/out, their pages rebuilt there by that copy."""
    out = work / "out"
    copy = work / "before" / "out"
    for name, path in pages.items():
        if "baseline" in name:
            continue
        folder = path.parent
        target = copy / folder.relative_to(out)
        if not target.is_dir():
            shutil.copytree(folder, target, ignore=shutil.ignore_patterns("chunks"))
    # from the copy's folder: the checkout's own package (the current folder first on the
    # path, or its editable install) must not stand in for it
    r = subprocess.run([*CLI, "report", str(copy)], capture_output=True, text=True,
                       cwd=package, env={**os.environ, "PYTHONPATH": str(package)})
    if r.returncode != 0:
        sys.exit(f"bench_report: report with {package} failed:\n{r.stderr}")
    before = {f"{name} [before]": copy / path.parent.relative_to(out) / path.name
              for name, path in pages.items() if "baseline" not in name}
    if (copy / "plotly.min.js").is_file():  # the script of the pages before, alone
        (copy / "baseline").mkdir(exist_ok=True)
        _script_only(copy / "baseline" / "script_only.html", ["plotly.min.js"], "plotly.js")
        before["plotly.js alone (baseline) [before]"] = copy / "baseline" / "script_only.html"
    return before


def _median_best(times, i):
    values = [t[i] for t in times]
    return statistics.median(values), min(values)


def measure(pages: dict[str, Path], repeat: int) -> None:
    from playwright.sync_api import sync_playwright

    exe = (os.environ.get("FINROCKET_CHROMIUM") or shutil.which("chromium")
           or shutil.which("chromium-browser"))
    if exe is None:
        sys.exit("bench_report: no chromium (apt-get install chromium)")
    times = {name: ([], [], []) for name in pages}  # as opened, in view, every plot
    at_start = os.getloadavg()
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=exe, args=["--no-sandbox"])
        # in rounds, each page once in each way a round: a page and its other version (and
        # the baselines) see the same load, however the machine's other work comes and goes
        for k in range(repeat + 1):  # the first round warms the browser's caches
            for name, path in pages.items():
                opened, viewed, drawn = times[name]
                page = browser.new_page(viewport={"width": 1280, "height": 900})
                page.add_init_script(LONG_TASKS_JS)
                page.goto(path.as_uri())
                page.wait_for_timeout(2000)
                opened.append(page.evaluate(OPENED_JS))
                page.close()
                page = browser.new_page(viewport={"width": 1280, "height": 900})
                page.goto(path.as_uri() + "#plot1")
                page.wait_for_function(VIEW_DONE_JS, timeout=180_000)
                viewed.append(page.evaluate(IN_VIEW_JS))
                page.close()
                page = browser.new_page(viewport={"width": 1280, "height": 900})
                page.goto(path.as_uri())
                page.evaluate("window.finrocketPage && finrocketPage.drawAll()")
                page.wait_for_function("document.body.dataset.ready === '1'",
                                       timeout=180_000)
                drawn.append(page.evaluate(PLOTS_JS))
                page.close()
                if k == 0:
                    for kept in times[name]:
                        kept.clear()
        browser.close()
    rows = [(name, path.stat().st_size,
             *[_median_best(times[name][0], i) for i in range(3)],
             *[_median_best(times[name][1], i) for i in range(3)],
             *[_median_best(times[name][2], i) for i in range(3)])
            for name, path in pages.items()]
    load = os.getloadavg()
    print(f"\nheadless {Path(exe).name}, {repeat} openings per page and way after one "
          f"warm-up, in rounds, {os.cpu_count()} CPUs, load average {at_start[0]:.2f} at the "
          f"start, {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} at the end; ms, median (best)")
    print(f"{'':<46} {'':>9} | {'as opened':^38} | {'in view (#plot1)':^41} | "
          f"{'every plot (drawAll)':^41}")
    print(f"{'page':<46} {'bytes':>9} | {'paint':>12} {'DOM ready':>12} {'busy 2 s':>12} | "
          f"{'preview':>13} {'script run':>13} {'in view':>13} | {'script run':>13} "
          f"{'1st plot':>13} "
          f"{'all plots':>13}")

    def f(v):
        return "-" if v[0] != v[0] else f"{v[0]:.0f} ({v[1]:.0f})"

    for name, size, *cols in rows:
        print(f"{name:<46} {size:>9} | {f(cols[0]):>12} {f(cols[1]):>12} {f(cols[2]):>12} | "
              f"{f(cols[3]):>13} {f(cols[4]):>13} {f(cols[5]):>13} | {f(cols[6]):>13} "
              f"{f(cols[7]):>13} {f(cols[8]):>13}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--work", type=Path, default=None,
                    help="folder for the outputs (kept; reused when there)")
    ap.add_argument("--runs", type=int, default=1024, help="runs of the sweep (1024)")
    ap.add_argument("--repeat", type=int, default=5, help="openings per page (5)")
    ap.add_argument("--before", type=Path, default=None, metavar="PACKAGE_DIR",
                    help="also the pages another copy of the package writes (a folder "
                         "holding its finrocket_sim/)")
    args = ap.parse_args()
    work = args.work or Path(tempfile.mkdtemp(prefix="bench_report-"))
    work.mkdir(parents=True, exist_ok=True)
    pages = make_outputs(work.resolve(), args.runs)
    if args.before is not None:  # each page beside its other version, in turn
        before = before_pages(work.resolve(), pages, args.before.resolve())
        ordered = {}
        for name, path in pages.items():
            ordered[name] = path
            if f"{name} [before]" in before:
                ordered[f"{name} [before]"] = before[f"{name} [before]"]
            plotly = "plotly.js alone (baseline) [before]"
            if name == "BokehJS alone (baseline)" and plotly in before:
                ordered[plotly] = before[plotly]
        pages = ordered
    measure(pages, args.repeat)


if __name__ == "__main__":
    main()
