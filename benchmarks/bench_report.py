"""How fast the report pages open in headless Chromium: a 1024-run sweep's page and a
13 s run sampled at 1 kHz, next to two baselines measured in the same browser and run: an
empty page, and a page that loads only the plotting script (plotly.js, the floor of every
page with a plot).

    python benchmarks/bench_report.py [--work DIR] [--runs 1024] [--repeat 5]

The outputs are made by the real commands (``run`` on a copy of the paper's pitch step
with ``sample_rate: 1000 Hz``, ``sweep sweeps/lqr_pitch_robustness.yaml --runs N``), then
``report`` writes the pages; with ``--work DIR`` an output already there is reused (the
sweep takes minutes). Each page is opened ``--repeat`` times in one browser; printed per
page: its bytes, and the median and best of the time to first contentful paint (the
text and tables readable: the plotting script is deferred), to the first plot drawn, and
to every plot drawn (``document.body.dataset.ready``), from the navigation's start.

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
CLI = [sys.executable, "-m", "finrocket_sim"]

TIMES_JS = """() => {
  const fcp = performance.getEntriesByName('first-contentful-paint')[0];
  const first = performance.getEntriesByName('first-plot')[0];
  return [fcp ? fcp.startTime : NaN, first ? first.startTime : NaN, performance.now()];
}"""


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
    # loaded as the pages load it (deferred), ready once it has run
    (base / "script_only.html").write_text(
        "<!doctype html><html><head><meta charset='utf-8'><script defer "
        "src='../plotly.min.js'></script><script>document.addEventListener("
        "'DOMContentLoaded', () => { document.body.dataset.ready = String(typeof Plotly "
        "=== 'object' ? 1 : 0); });</script></head><body><p>plotly.js only</p></body>"
        "</html>\n")
    return {"empty page (baseline)": base / "empty.html",
            "plotly.js alone (baseline)": base / "script_only.html",
            "run, 13 s at 1 kHz, 2 backends": run / "report.html",
            f"sweep, {runs} runs": sweep / "report.html"}


def measure(pages: dict[str, Path], repeat: int) -> None:
    from playwright.sync_api import sync_playwright

    exe = (os.environ.get("FINROCKET_CHROMIUM") or shutil.which("chromium")
           or shutil.which("chromium-browser"))
    if exe is None:
        sys.exit("bench_report: no chromium (apt-get install chromium)")
    rows = []
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=exe, args=["--no-sandbox"])
        for name, path in pages.items():
            times = []
            for _ in range(repeat + 1):  # the first opening warms the browser's caches
                page = browser.new_page(viewport={"width": 1280, "height": 900})
                page.goto(path.as_uri())
                page.wait_for_function("document.body.dataset.ready === '1'",
                                       timeout=120_000)
                times.append(page.evaluate(TIMES_JS))
                page.close()
            times = times[1:]
            rows.append((name, path.stat().st_size, *[
                (statistics.median(t[i] for t in times), min(t[i] for t in times))
                for i in range(3)]))
        browser.close()
    load = os.getloadavg()
    print(f"\nheadless {Path(exe).name}, {repeat} openings per page after one warm-up, "
          f"{os.cpu_count()} CPUs, load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}")
    print(f"{'page':<34} {'bytes':>10} {'paint ms (best)':>17} {'1st plot ms (best)':>18} "
          f"{'drawn ms (best)':>17}")
    for name, size, fcp, first, drawn in rows:
        print(f"{name:<34} {size:>10} {fcp[0]:>9.0f} ({fcp[1]:>4.0f}) "
              f"{first[0]:>10.0f} ({first[1]:>4.0f}) {drawn[0]:>9.0f} ({drawn[1]:>4.0f})")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--work", type=Path, default=None,
                    help="folder for the outputs (kept; reused when there)")
    ap.add_argument("--runs", type=int, default=1024, help="runs of the sweep (1024)")
    ap.add_argument("--repeat", type=int, default=5, help="openings per page (5)")
    args = ap.parse_args()
    work = args.work or Path(tempfile.mkdtemp(prefix="bench_report-"))
    work.mkdir(parents=True, exist_ok=True)
    measure(make_outputs(work.resolve(), args.runs), args.repeat)


if __name__ == "__main__":
    main()
