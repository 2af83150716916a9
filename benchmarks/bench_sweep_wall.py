"""Where a 64-run closed-loop sweep's wall time goes, as a user runs it.

    python benchmarks/bench_sweep_wall.py [--runs 64] [--repeats 2] [--previous REF]
                                          [--out results.json]

In one run, interleaved repeat by repeat (best of each kept, load average printed), every
figure in wall seconds and in CPU seconds of the process that did the work (a child's
from its resource usage: what the shared machine's other users do not add to):

- ``sweep``: ``finrocket-sim sweep sweeps/lqr_pitch_robustness.yaml --runs N`` in a fresh
  process, everything included (start-up and imports, sampling, model compiles, the
  chunks, the files, the report page, the plots);
- ``--no-plots``: the same without the PNG plots: the difference is what the plots cost;
- ``start-up``: ``finrocket-sim sweep --help`` (the interpreter and the command's imports);
- ``chunk``: the same N runs as one chunk in this process (`run_chunk`), with the time
  inside the engine's calls (`mujoco.batch.Batch.rollout` and ``forward``) summed: what
  the simulation itself costs, the rest of the chunk being its Python (sampling, model
  compiles, the record read-out, figures);
- ``plots``: `sweep_figures` alone in a fresh process on the sweep's own folder, less a
  fresh process that only loads the sweep (the baseline; loading it imports python-control
  and with it matplotlib): this tree's
  and, with ``--previous REF``, that commit's finrocket_sim/report/sweep_plots.py (taken
  with ``git show``) in the same rounds, on the same folder.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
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
#: a fresh process that loads the sweep, then (with a module) draws a folder's plots
PLOTS = """import importlib, sys
from finrocket_sim.runs.sweep import load_sweep
sweep = load_sweep(sys.argv[1], runs=int(sys.argv[2]))
if len(sys.argv) > 4:
    sys.path.insert(0, sys.argv[4])
    importlib.import_module(sys.argv[5]).sweep_figures(sweep, sys.argv[3])
"""


def _child(*cmd: str) -> tuple[float, float]:
    """(wall, CPU seconds of the child) of a fresh process."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run([sys.executable, *cmd], check=True, capture_output=True, cwd=ROOT)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def _cli(*args: str) -> tuple[float, float]:
    return _child("-m", "finrocket_sim", *args)


def _engine(runs: int) -> tuple[float, float, float]:
    """(chunk wall, chunk CPU, wall seconds inside the engine's calls) of the runs as one
    chunk in this process."""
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
        t0, c0 = time.perf_counter(), time.process_time()
        run_chunk(sw, sw.scenario(), np.arange(runs))
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    finally:
        for k, f in saved.items():
            setattr(mj_batch.Batch, k, f)
    return wall, cpu, spent[0]


def _previous_module(ref: str, folder: Path) -> str:
    """That commit's sweep_plots.py, written into folder as a module; its name."""
    text = subprocess.run(["git", "show", f"{ref}:finrocket_sim/report/sweep_plots.py"],
                          check=True, capture_output=True, text=True, cwd=ROOT).stdout
    (folder / "previous_sweep_plots.py").write_text(text)
    return "previous_sweep_plots"


def _keep(best: dict, key: str, value: tuple) -> None:
    """Keep the repeat of the least CPU (the figure least touched by the machine's load)."""
    if key not in best or value[1] < best[key][1]:
        best[key] = value


def run(runs: int, repeats: int, previous: str | None) -> dict:
    best: dict = {}
    load0 = os.getloadavg()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        prev = _previous_module(previous, tmp) if previous else None
        for r in range(repeats):
            out = tmp / f"sweep{r}"
            _keep(best, "sweep", _cli("sweep", str(SWEEP), "--runs", str(runs), "--out",
                                      str(out)))
            _keep(best, "no_plots", _cli("sweep", str(SWEEP), "--runs", str(runs), "--out",
                                         str(tmp / f"b{r}"), "--no-plots"))
            _keep(best, "startup", _cli("sweep", "--help"))
            args = ("-c", PLOTS, str(SWEEP), str(runs), str(out))
            _keep(best, "plots_base", _child(*args))
            _keep(best, "plots", _child(*args, str(ROOT), "finrocket_sim.report.sweep_plots"))
            if prev:
                _keep(best, "plots_previous", _child(*args, str(tmp), prev))
            wall, cpu, engine = _engine(runs)
            _keep(best, "chunk", (wall, cpu, engine))
    best["loadavg"] = (load0, os.getloadavg())
    best["runs"], best["repeats"], best["previous"] = runs, repeats, previous
    return best


def report(b: dict) -> list[str]:
    def wc(key, minus=None):
        w, c = b[key][0], b[key][1]
        if minus is not None:
            w, c = w - b[minus][0], c - b[minus][1]
        return w, c

    s, n = wc("sweep"), wc("no_plots")
    lines = [f"{b['runs']}-run closed-loop sweep, load average {b['loadavg'][0][0]:.2f} -> "
             f"{b['loadavg'][1][0]:.2f} on {os.cpu_count()} CPUs, the repeat of least CPU "
             f"of {b['repeats']}; wall s / CPU s",
             f"  sweep as a user runs it: {s[0]:.1f} / {s[1]:.1f}; --no-plots {n[0]:.1f} / "
             f"{n[1]:.1f}: the plots {s[0] - n[0]:.1f} / {s[1] - n[1]:.1f}",
             f"  start-up and imports (sweep --help): {b['startup'][0]:.1f} / "
             f"{b['startup'][1]:.1f}"]
    cw, cc, eng = b["chunk"]
    lines.append(f"  the runs as one chunk in this process: {cw:.1f} / {cc:.1f}, of which "
                 f"{eng:.1f} s wall inside the engine ({eng / cw:.0%}); outside the engine "
                 f"{cw - eng:.1f} s")
    lines.append(f"  the rest of --no-plots (the command's imports past --help, loading and "
                 f"sampling, the files, the report page): {n[1] - b['startup'][1] - cc:.1f} "
                 "CPU s")
    p = wc("plots", "plots_base")
    lines.append(f"  plots alone (fresh process, less one loading the sweep): "
                 f"{p[0]:.1f} / {p[1]:.1f}; the simulation they show (engine) {eng:.1f} s wall,"
                 f" chunk CPU {cc:.1f}")
    if "plots_previous" in b:
        q = wc("plots_previous", "plots_base")
        lines.append(f"  plots alone, {b['previous']}'s sweep_plots.py, same rounds: "
                     f"{q[0]:.1f} / {q[1]:.1f} ({q[1] / max(p[1], 1e-9):.1f}x the CPU)")
    return lines


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=64)
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--previous", default=None,
                    help="a commit whose sweep_plots.py to time beside this tree's")
    ap.add_argument("--out", default=None, help="also write the figures as JSON there")
    a = ap.parse_args()
    b = run(a.runs, a.repeats, a.previous)
    print("\n".join(report(b)))
    if a.out:
        Path(a.out).write_text(json.dumps(b, indent=2) + "\n")


if __name__ == "__main__":
    main()
