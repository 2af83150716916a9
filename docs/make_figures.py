"""Regenerate the figures and tables under docs/ that README.md links to.

    python docs/make_figures.py [--quick]

Writes (next to this file):

- ``paper_table.md|csv|json``: our models against the paper's published experiment
  numbers (no experimental time series is public), and Table 1 recomputed against the
  nonlinear rig simulator (``finrocket-sim compare --paper``);
- ``paper_table_fig7_{pitch,yaw,roll}.png``: Fig. 7-style overlays and errors of the
  paper's three inputs, ``paper_bode_pitch.png``: pitch chirp estimates over the linear
  Bode diagram;
- ``envelope.png|json``: the linear-validity envelope (``finrocket-sim envelope``);
- ``synthetic_pitch_table.md``, ``synthetic_pitch_fig7_pitch.png``: the compare tool on a
  SYNTHETIC rig log (``finrocket-sim synth-log``), labelled as such.

--quick: the envelope's quick grid (for a smoke test); the shipped figures use the full one.
Takes about 2 minutes on 2 cores.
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


def _run(argv: list[str]) -> None:
    print("$ finrocket-sim " + " ".join(argv), flush=True)
    code = main(argv)
    if code != 0:
        sys.exit(f"finrocket-sim {argv[0]} failed with exit code {code}")


def make(out: Path = DOCS, *, quick: bool = False) -> None:
    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        # a command replaces its own output folder as a whole and never writes into a
        # folder of other files (docs/reliability.md): each writes its own, copied here
        _run(["compare", "--paper", "--out", str(tmp / "paper")])
        _run(["envelope", "--out", str(tmp / "envelope"), *(["--quick"] if quick else [])])
        for folder in ("paper", "envelope"):
            for f in (tmp / folder).iterdir():
                if f.name != "manifest.json":
                    shutil.copy(f, out / f.name)
        scenario = str(ROOT / "scenarios" / "paper_pitch_step.yaml")
        _run(["run", scenario, "--out", str(tmp / "run"), "--no-plots"])
        _run(["synth-log", scenario, "--out", str(tmp / "synthetic_rig.csv")])
        _run(["compare", str(tmp / "run" / "linear.csv"), str(tmp / "run" / "nonlinear.csv"),
              str(tmp / "synthetic_rig.csv"), "--reference", "synthetic_rig",
              "--out", str(tmp / "cmp")])
        text = (tmp / "cmp" / "table.md").read_text().replace(str(tmp) + "/", "")
        (out / "synthetic_pitch_table.md").write_text(text)
        shutil.copy(tmp / "cmp" / "fig7_pitch.png", out / "synthetic_pitch_fig7_pitch.png")
    big = [p for p in out.glob("*.png") if p.stat().st_size > 300_000]
    if big:
        sys.exit(f"PNG over 300 KB: {', '.join(map(str, big))}")


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="quick envelope grid")
    ap.add_argument("--out", default=str(DOCS), help="output folder (default docs/)")
    a = ap.parse_args()
    make(Path(a.out), quick=a.quick)
