"""Screenshots of each kind of report page for docs/report.md: docs/report_<kind>.png
(the top 1800 px of each page, 1280 px wide).

    python docs/make_report_screenshots.py [--from OUT]

Without --from, the outputs are made first in a temporary folder by the real commands
(the paper's pitch run on both backends and its comparison, the paper table, a 64-run
robustness sweep, the LQR design, the quick envelope, the paper consistency check, the
linearization, the analysis, a two-case regression check: a few minutes); with --from,
the pages of an existing output tree (after `make paper`, say) are shot. `finrocket-sim
report` (re)builds the pages and the index first. Needs Debian's chromium and the playwright
package.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

DOCS = Path(__file__).resolve().parent
REPO = DOCS.parent

# (kind, output folder under OUT, the command that makes it)
PAGES = [
    ("index", ".", None),
    ("run", "run/paper_pitch_step",
     ["run", "scenarios/paper_pitch_step.yaml", "--backend", "linear,nonlinear"]),
    ("compare", "compare/paper_pitch_step",
     ["compare", "out/run/paper_pitch_step/linear.csv", "out/run/paper_pitch_step/nonlinear.csv",
      "--reference", "nonlinear", "--out", "out/compare/paper_pitch_step"]),
    ("paper_table", "compare/paper_table", ["compare", "--paper"]),
    ("sweep", "sweep/lqr_pitch_robustness",
     ["sweep", "sweeps/lqr_pitch_robustness.yaml", "--runs", "64"]),
    ("design", "design/lqr", ["design", "controllers/lqr.yaml", "--out", "out/design/lqr"]),
    ("envelope", "envelope/paper-quick", ["envelope", "--quick"]),
    ("identify", "identify/paper", ["identify", "--paper"]),
    ("linearize", "linearize/paper-rig", ["linearize", "--config", "rig"]),
    ("analyze", "analyze/paper", ["analyze", "--preset", "paper"]),
    ("regress", "regress/lqr", ["regress", "--only", "lqr_pitch_step,paper_pitch_step",
                                "--out", "out/regress/lqr"]),
]


def _cli(args, cwd):
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    r = subprocess.run([sys.executable, "-m", "finrocket_sim", *args], cwd=cwd, env=env,
                       capture_output=True, text=True)
    if r.returncode != 0:
        sys.exit(f"make_report_screenshots: finrocket-sim {' '.join(args)}: {r.stderr}")


def make_tree(work: Path) -> Path:
    """The outputs of PAGES under work/out, the commands run from work (a copy of the
    shipped scenarios, sweeps and controllers beside them, so relative paths hold)."""
    for folder in ("scenarios", "sweeps", "controllers"):
        shutil.copytree(REPO / folder, work / folder, dirs_exist_ok=True)
    for kind, _, args in PAGES:
        if args:
            print(f"making the {kind} output: finrocket-sim {' '.join(args)}", flush=True)
            _cli(args, work)
    return work / "out"


def shoot(out: Path) -> list[Path]:
    from playwright.sync_api import sync_playwright

    exe = (os.environ.get("FINROCKET_CHROMIUM") or shutil.which("chromium")
           or shutil.which("chromium-browser"))
    if exe is None:
        sys.exit("make_report_screenshots: no chromium (apt-get install chromium)")
    _cli(["report", str(out)], out.parent)
    written = []
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=exe, args=["--no-sandbox"])
        for kind, rel, _ in PAGES:
            page_file = out / rel / ("index.html" if kind == "index" else "report.html")
            if not page_file.is_file():
                print(f"skipped {kind}: no {page_file}")
                continue
            page = browser.new_page(viewport={"width": 1280, "height": 900})
            page.goto(page_file.resolve().as_uri())
            page.evaluate("window.finrocketPage && finrocketPage.drawAll()")  # every plot now
            page.wait_for_function("document.body.dataset.ready === '1'", timeout=120_000)
            target = DOCS / f"report_{kind}.png"
            height = min(page.evaluate("document.documentElement.scrollHeight"), 1800)
            page.screenshot(path=str(target), full_page=True,
                            clip={"x": 0, "y": 0, "width": 1280, "height": height})
            page.close()
            written.append(target)
            print(f"wrote {target.relative_to(REPO)}")
        browser.close()
    return written


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--from", dest="tree", type=Path, default=None,
                    help="an existing output tree (default: make one in a temporary folder)")
    args = ap.parse_args()
    if args.tree is not None:
        shoot(args.tree)
        return
    with tempfile.TemporaryDirectory(prefix="report_screenshots-") as tmp:
        shoot(make_tree(Path(tmp)))


if __name__ == "__main__":
    main()
