"""Every benchmark in one command and one JSON, each figure beside its baseline.

    python benchmarks/run_all.py [--out benchmarks/results.json] [--quick]
                                 [--previous REF] [--skip loop,video]

Sections (each with the load average, os.getloadavg, before and after it):

- ``simulation``: the 13 s paper pitch scenario in ``ideal`` (and as shipped, ``rig``):
  run rate against the engine stepping the same steps (target >= 0.8), against the
  previous implementation and, in ``ideal``, a hand-written scipy model of the same
  nonlinear rig (benchmarks/bench_sim.py, benchmarks/scipy_rig.py);
- ``rig_loop``: start lateness and missed deadlines of ``rig drive`` against the emulator
  at 200/500/1000 Hz, quiet and beside a busy loop, next to a bare deadline loop
  (benchmarks/bench_rig_loop.py; 20 s each, 5 s with --quick);
- ``video``: renderer limit (1 and 2 processes) and render_video frames/s at 640x480
  (benchmarks/bench_video.py);
- ``startup``: wall time of ``python -m finrocket_sim --help``, ``... params``,
  ``... analyze --json`` and ``... linearize --config rig --json`` next to ``python -c
  pass``, ``import numpy`` and ``import control`` (median of 3 fresh processes,
  benchmarks/bench_startup.py);
- ``engine_loop``: the closed loop inside the engine, a single run and chunks of 64 and
  1024 runs (64 with --quick), with the shipped LQR and, where build/sil holds it, the
  compiled one, against the engine's own rates bracketing each case
  (benchmarks/bench_engine_loop.py; targets >= 0.85 and >= 0.9; BLAS on as many threads
  as this process has, since numpy is loaded before it: run it alone, or this with
  OPENBLAS_NUM_THREADS=1, for its one-thread default);
- ``sweep_wall``: where a 64-run closed-loop sweep's wall and CPU time go, as a user runs
  it, with --previous the plots beside that commit's (benchmarks/bench_sweep_wall.py).

--previous REF also measures that commit's drive loop and render_video.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import bench_engine_loop  # noqa: E402
import bench_rig_loop  # noqa: E402
import bench_sim  # noqa: E402
import bench_startup  # noqa: E402
import bench_sweep_wall  # noqa: E402
import bench_video  # noqa: E402

REPO = Path(__file__).resolve().parent.parent


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(REPO / "benchmarks" / "results.json"))
    ap.add_argument("--quick", action="store_true", help="5 s loop runs, 3 s video")
    ap.add_argument("--previous", default=None, help="git ref to compare the loop and video")
    ap.add_argument("--skip", default="", help="comma-separated sections to leave out")
    a = ap.parse_args(argv)
    skip = set(filter(None, a.skip.split(",")))
    out: dict = {"cpu_count": os.cpu_count(), "loadavg_start": os.getloadavg(),
                 "python": sys.version.split()[0]}
    scen = str(REPO / "scenarios" / "paper_pitch_step.yaml")
    if "simulation" not in skip:
        out["simulation"] = {c: bench_sim.run(scen, c, 3) for c in ("ideal", "rig")}
        for r in out["simulation"].values():
            print("\n".join(bench_sim.report(r)), flush=True)
    if "startup" not in skip:
        out["startup"] = bench_startup.run(3)
        print("\n".join(bench_startup.report(out["startup"])), flush=True)
    if "loop" not in skip:
        out["rig_loop"] = bench_rig_loop.run(5.0 if a.quick else 20.0, [200.0, 500.0, 1000.0],
                                             a.previous)
    if "video" not in skip:
        out["video"] = bench_video.run(3.0 if a.quick else 10.0, 30.0, 640, 480, a.previous)
        print("\n".join(bench_video.report(out["video"])), flush=True)
    if "engine_loop" not in skip:
        sil = REPO / "controllers" / "lqr_sil.yaml"
        built = (REPO / "build" / "sil" / "liblqr_fc.so").is_file()
        runs = [64] if a.quick else [64, 1024]
        out["engine_loop"] = bench_engine_loop.bench(
            runs, 1 if a.quick else 2, min(2, os.cpu_count() or 1),
            str(sil) if built else None, large_repeats=1)
        print("\n".join(bench_engine_loop.report(out["engine_loop"], runs)), flush=True)
    if "sweep_wall" not in skip:
        out["sweep_wall"] = bench_sweep_wall.run(64, 1 if a.quick else 2,
                                                 a.previous)
        print("\n".join(bench_sweep_wall.report(out["sweep_wall"])), flush=True)
    out["loadavg_end"] = os.getloadavg()
    Path(a.out).write_text(json.dumps(out, indent=2) + "\n")
    print(f"wrote {a.out}")
    return out


if __name__ == "__main__":
    main()
