"""Where a 64-run closed-loop sweep's wall time goes, as a user runs it.

    python benchmarks/bench_sweep_wall.py [--runs 64] [--repeats 2]

In one run, interleaved repeat by repeat (best of each kept, load average printed):

- ``sweep``: ``finrocket-sim sweep sweeps/lqr_pitch_robustness.yaml --runs N`` in a fresh
  process, everything included (start-up and imports, sampling, model compiles, the
  chunks, the files, the plots);
- ``--no-plots``: the same without the PNG plots: the difference is what the plots cost;
- ``start-up``: ``finrocket-sim sweep --help`` (the interpreter and the command's imports);
- ``engine``: the same N runs as one chunk in this process (`run_chunk`), with the time
  inside the engine's calls (`mujoco.batch.Batch.rollout` and ``forward``) summed: what
  the simulation itself costs, the rest of the chunk being its Python (model compiles,
  draws, figures).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from mujoco import batch as mj_batch

from finrocket_sim.runs.sweep import load_sweep, run_chunk

ROOT = Path(__file__).resolve().parents[1]
SWEEP = ROOT / "sweeps" / "lqr_pitch_robustness.yaml"


def _cli(*args: str) -> float:
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "finrocket_sim", *args], check=True,
                   capture_output=True, cwd=ROOT)
    return time.perf_counter() - t0


def _engine(runs: int) -> tuple[float, float]:
    """(chunk wall, seconds inside the engine's calls) of the runs as one chunk."""
    spent = [0.0]
    saved = {k: getattr(mj_batch.Batch, k) for k in ("rollout", "forward")}

    def timed(f):
        def call(*a, **kw):
            t0 = time.perf_counter()
            try:
                return f(*a, **kw)
            finally:
                spent[0] += time.perf_counter() - t0
        return call

    sw = load_sweep(SWEEP, runs=runs)
    for k, f in saved.items():
        setattr(mj_batch.Batch, k, timed(f))
    try:
        t0 = time.perf_counter()
        run_chunk(sw, sw.scenario(), np.arange(runs))
        wall = time.perf_counter() - t0
    finally:
        for k, f in saved.items():
            setattr(mj_batch.Batch, k, f)
    return wall, spent[0]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=64)
    ap.add_argument("--repeats", type=int, default=2)
    a = ap.parse_args()
    best = {"sweep": np.inf, "no_plots": np.inf, "startup": np.inf, "chunk": np.inf,
            "engine": np.inf}
    load0 = os.getloadavg()[0]
    for _ in range(a.repeats):
        with tempfile.TemporaryDirectory() as tmp:
            best["sweep"] = min(best["sweep"], _cli("sweep", str(SWEEP), "--runs", str(a.runs),
                                                    "--out", f"{tmp}/a"))
            best["no_plots"] = min(best["no_plots"], _cli(
                "sweep", str(SWEEP), "--runs", str(a.runs), "--out", f"{tmp}/b", "--no-plots"))
        best["startup"] = min(best["startup"], _cli("sweep", "--help"))
        chunk, engine = _engine(a.runs)
        if chunk < best["chunk"]:
            best["chunk"], best["engine"] = chunk, engine
    s = best
    print(f"{a.runs}-run closed-loop sweep, load average {load0:.2f} -> "
          f"{os.getloadavg()[0]:.2f}, best of {a.repeats}")
    print(f"  sweep as a user runs it: {s['sweep']:.1f} s; --no-plots {s['no_plots']:.1f} s: "
          f"the plots {s['sweep'] - s['no_plots']:.1f} s "
          f"({(s['sweep'] - s['no_plots']) / s['sweep']:.0%})")
    print(f"  start-up and imports (sweep --help): {s['startup']:.1f} s")
    print(f"  the runs as one chunk in this process: {s['chunk']:.1f} s, of which "
          f"{s['engine']:.1f} s inside the engine ({s['engine'] / s['chunk']:.0%})")


if __name__ == "__main__":
    main()
