"""Regenerate the sweep figures under docs/ that docs/sweeps.md shows.

    python docs/make_sweep_figures.py [--runs N] [--out DIR]

Runs the two shipped sweeps on the local batch engine with N runs each (default: each
file's own, 256: about a minute for the open loop and 15 s for the closed loop on 2 cores)
and writes, next to this file:

- ``sweep_paper_pitch_dispersion_hist.png``, ``sweep_paper_pitch_dispersion_envelope.png``:
  the open-loop pitch step of the paper under the assumed parameters' uncertainty;
- ``sweep_lqr_pitch_robustness_hist.png``, ``sweep_lqr_pitch_robustness_envelope.png``: the
  closed-loop LQR 10 deg pitch step under that uncertainty plus servo and delay spread;
- ``sweep_<name>_summary.json``: each sweep's summary (statistics, targets, rates).
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
from pathlib import Path

from finrocket_sim.cli import main

DOCS = Path(__file__).resolve().parent
ROOT = DOCS.parent
SWEEPS = ("paper_pitch_dispersion", "lqr_pitch_robustness")


def make(out: Path = DOCS, *, runs: int | None = None) -> None:
    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        for name in SWEEPS:
            argv = ["sweep", str(ROOT / "sweeps" / f"{name}.yaml"),
                    *(["--runs", str(runs)] if runs else []), "--out", str(Path(tmp) / name)]
            print("$ finrocket-sim " + " ".join(argv), flush=True)
            if main(argv) != 0:
                sys.exit(f"finrocket-sim sweep {name} failed")
            for fig in ("hist", "envelope"):
                shutil.copy(Path(tmp) / name / f"{fig}.png", out / f"sweep_{name}_{fig}.png")
            text = (Path(tmp) / name / "summary.json").read_text()
            for prefix in (tmp + "/", str(ROOT) + "/"):  # paths relative to the repository
                text = text.replace(prefix, "")
            (out / f"sweep_{name}_summary.json").write_text(text)
    big = [p for p in out.glob("sweep_*.png") if p.stat().st_size > 300_000]
    if big:
        sys.exit(f"PNG over 300 KB: {', '.join(map(str, big))}")


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=None, help="runs of each sweep (default: "
                    "the file's)")
    ap.add_argument("--out", default=str(DOCS), help="output folder (default docs/)")
    a = ap.parse_args()
    make(Path(a.out), runs=a.runs)
