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
- ``startup``: wall time of ``python -m finrocket_sim --help`` and ``... params`` next to
  ``python -c pass`` and ``python -c "import numpy"`` (best of 3, fresh processes).

--previous REF also measures that commit's drive loop and render_video.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

import bench_rig_loop  # noqa: E402
import bench_sim  # noqa: E402
import bench_video  # noqa: E402

REPO = Path(__file__).resolve().parent.parent


def _wall(cmd: list[str], repeats: int = 3) -> float:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(REPO)
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        subprocess.run(cmd, cwd=REPO, env=env, capture_output=True, check=True, timeout=300)
        best = min(best, time.perf_counter() - t0)
    return best


def startup() -> dict:
    py = sys.executable
    res = {"loadavg_before": os.getloadavg()[0]}
    res["wall_s"] = {
        "python -c pass": _wall([py, "-c", "pass"]),
        "python -c 'import numpy'": _wall([py, "-c", "import numpy"]),
        "finrocket_sim --help": _wall([py, "-m", "finrocket_sim", "--help"]),
        "finrocket_sim params": _wall([py, "-m", "finrocket_sim", "params"]),
    }
    res["loadavg_after"] = os.getloadavg()[0]
    return res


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
        out["startup"] = startup()
        base = out["startup"]["wall_s"]["python -c pass"]
        for k, v in out["startup"]["wall_s"].items():
            print(f"startup {k:28s} {v * 1e3:7.0f} ms  ({v / base:.1f}x python -c pass)")
    if "loop" not in skip:
        out["rig_loop"] = bench_rig_loop.run(5.0 if a.quick else 20.0, [200.0, 500.0, 1000.0],
                                             a.previous)
    if "video" not in skip:
        out["video"] = bench_video.run(3.0 if a.quick else 10.0, 30.0, 640, 480, a.previous)
        print("\n".join(bench_video.report(out["video"])), flush=True)
    out["loadavg_end"] = os.getloadavg()
    Path(a.out).write_text(json.dumps(out, indent=2) + "\n")
    print(f"wrote {a.out}")
    return out


if __name__ == "__main__":
    main()
