"""Sweep and envelope throughput against the batch engine's own rate, in one run.

    python benchmarks/bench_sweep.py [--runs 128] [--repeats 3] [--threads 2]
                                     [--envelope-duration 4] [--no-cluster] [--json]

Measured in this process, interleaved repeat by repeat (the machine is shared: the best of
each is kept, and the load average is printed with the figures):

- ``bench``: `finrocket_sim.nonlinear.bench.run_bench`'s batch rate on the ``rig`` model
  (64 simulations, 1000 steps per engine call, nothing else): the baseline;
- ``open``: the open-loop dispersion sweeps/paper_pitch_dispersion.yaml (``--runs``
  runs, the file's chunks) through `execute` as ``finrocket-sim sweep`` runs it, in
  simulated physics steps per second of wall time, everything included (sampling, model
  compiles, metrics, files);
- ``closed``: the closed-loop sweeps/lqr_pitch_robustness.yaml the same way: its chunks
  side by side in worker processes, one engine thread each;
- ``closed_threads``: the same with the chunks side by side in threads of this process
  (where the platform cannot fork), which take turns at the interpreter lock;
- ``closed_one_batch``: every run in one chunk, one batch on all engine threads, whose
  threads meet at every controller sample;
- ``closed_shared``: ``closed`` with only the variations that leave the model alone
  (aerodynamic scales, fin bias, computation delay): every run on one model, as in
  ``bench``, where the file's other variations give each run a model of its own;
- ``envelope``: `run_envelope` on 9 amplitudes x 5 speeds x 2 channels x 2 configurations
  of ``--envelope-duration`` seconds (its linear runs included).

And the engine alone, one thread, 64 simulations advanced 10 physics steps a call as a
closed loop does: on one model, on 64 models of their own with the batch's shared data,
and with one data per simulation (``persistent``, what `RigBatch` uses for per-run models).

Each rate is reported over ``bench``'s (target >= 0.8); for the in-process cases with the
share of the wall time spent inside the engine calls (`mujoco.batch.Batch.rollout` and
``forward``): the rest is the per-sample Python of the sweep. Then the same open-loop sweep
cut into 4 chunks on the local batch engine and on an embedded Dask LocalCluster of 2
workers (start-up included): which is faster decides the default of ``finrocket-sim sweep``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import tempfile
import time
from pathlib import Path

import numpy as np
from mujoco import batch as mj_batch

from finrocket_sim.nonlinear.bench import run_bench
from finrocket_sim.params import load_preset
from finrocket_sim.runs import envelope as E
from finrocket_sim.runs.sweep import execute, execution, load_sweep

SWEEPS = Path(__file__).resolve().parents[1] / "sweeps"


class EngineClock:
    """Wall time spent inside the batch engine's calls, while installed."""

    def __init__(self):
        self.seconds = 0.0
        self._saved = {}

    def __enter__(self):
        for name in ("rollout", "forward"):
            original = getattr(mj_batch.Batch, name)
            self._saved[name] = original

            def timed(*a, _f=original, **kw):
                t0 = time.perf_counter()
                try:
                    return _f(*a, **kw)
                finally:
                    self.seconds += time.perf_counter() - t0

            setattr(mj_batch.Batch, name, timed)
        return self

    def __exit__(self, *exc):
        for name, f in self._saved.items():
            setattr(mj_batch.Batch, name, f)


def _sweep_rate(path: Path, runs: int, nthread: int, *, chunk: int | None = None,
                processes: bool | None = None, **kw) -> dict:
    """A sweep file through `execute` (chunk: the file's unless given; processes: worker
    processes or threads, default the platform's); the engine share only where the
    chunks run in this process."""
    sw = load_sweep(path, runs=runs)
    sw = dataclasses.replace(sw, chunk=chunk or sw.chunk)
    saved = execution.WORKER_PROCESSES
    execution.WORKER_PROCESSES = saved if processes is None else processes
    try:
        with tempfile.TemporaryDirectory() as tmp, EngineClock() as clock:
            s = execute(sw, sw.scenario(), Path(tmp), nthread=nthread, **kw)
    finally:
        execution.WORKER_PROCESSES = saved
    in_process = "worker processes" not in s["where"] and "Dask" not in s["where"]
    return {"steps_per_s": s["steps_per_s"], "wall_s": s["wall_s"], "where": s["where"],
            "engine_share": clock.seconds / s["wall_s"] if in_process else None}


def _shared_model_sweep(tmp: Path) -> Path:
    """The closed-loop sweep file with only the variations that leave the model alone."""
    import yaml

    raw = yaml.safe_load((SWEEPS / "lqr_pitch_robustness.yaml").read_text())
    raw["scenario"] = str((SWEEPS / raw["scenario"]).resolve())
    raw["vary"] = {k: v for k, v in raw["vary"].items()
                   if k.split(".")[0] in ("scale", "fin", "controller")}
    path = tmp / "lqr_shared_model.yaml"
    path.write_text(yaml.safe_dump(raw, sort_keys=False))
    return path


def _engine_models(repeats: int) -> dict:
    """Engine-only steps/s of 64 simulations, 10 steps a call, one thread: one model,
    64 models (shared data), 64 models (persistent data); best of repeats."""
    import mujoco

    from finrocket_sim.nonlinear.model import build_model

    p = load_preset("paper")
    m = build_model(p, "rig")
    models = [build_model(p, "rig") for _ in range(64)]

    def rate(own_models: bool, persistent: bool) -> float:
        b = mj_batch.Batch(m, nsim=64, nthread=1, persistent=persistent)
        if own_models:
            b.set_models(models)
        ctrl = np.zeros((64, 10, m.nu))
        t0 = time.perf_counter()
        for _ in range(300):
            b.rollout(10, control=ctrl, control_spec=mujoco.mjtState.mjSTATE_CTRL,
                      record=[mujoco.mjtState.mjSTATE_TIME])
        return 64 * 3000 / (time.perf_counter() - t0)

    cases = {"one_model": (False, False), "own_models_shared_data": (True, False),
             "own_models_persistent": (True, True)}
    out = {k: 0.0 for k in cases}
    for _ in range(repeats):
        for k, args in cases.items():
            out[k] = max(out[k], rate(*args))
    return out


def _envelope_rate(duration: float, nthread: int) -> dict:
    with EngineClock() as clock:
        env = E.run_envelope(duration_s=duration, jobs=nthread)
    return {"steps_per_s": env["steps"] / env["elapsed_s"], "wall_s": env["elapsed_s"],
            "engine_share": clock.seconds / env["elapsed_s"], "runs": env["runs"]}


def bench(runs: int, repeats: int, nthread: int, env_duration: float, cluster: bool) -> dict:
    p = load_preset("paper")
    out: dict = {"load_before": os.getloadavg(), "cpu_count": os.cpu_count(),
                 "threads": nthread, "runs": runs, "repeats": repeats}
    best: dict = {}
    with tempfile.TemporaryDirectory() as tmp:  # the model-free variant of the file
        shared = _shared_model_sweep(Path(tmp))
        closed = SWEEPS / "lqr_pitch_robustness.yaml"
        for _ in range(repeats):
            trial = {
                "bench": {"steps_per_s": run_bench(p, "rig", nstep=2000, nsim=64,
                                                   batch_nstep=1000,
                                                   nthread=nthread)["batch_steps_per_s"]},
                "open": _sweep_rate(SWEEPS / "paper_pitch_dispersion.yaml", runs, nthread),
                "closed": _sweep_rate(closed, runs, nthread),
                "closed_threads": _sweep_rate(closed, runs, nthread, processes=False),
                "closed_one_batch": _sweep_rate(closed, runs, nthread, chunk=runs),
                "closed_shared": _sweep_rate(shared, runs, nthread),
                "envelope": _envelope_rate(env_duration, nthread),
            }
            for k, v in trial.items():
                if k not in best or v["steps_per_s"] > best[k]["steps_per_s"]:
                    best[k] = v
    base = best["bench"]["steps_per_s"]
    for k in ("open", "closed", "closed_threads", "closed_one_batch", "closed_shared",
              "envelope"):
        best[k]["over_bench"] = best[k]["steps_per_s"] / base
    out["rates"] = best
    out["engine_alone"] = _engine_models(repeats)
    if cluster:
        path = SWEEPS / "paper_pitch_dispersion.yaml"
        chunk = max(1, runs // 4)
        local = _sweep_rate(path, runs, nthread, chunk=chunk)
        dask = _sweep_rate(path, runs, nthread, chunk=chunk, workers=2)
        out["local_vs_cluster"] = {
            "chunk": chunk, "local_wall_s": local["wall_s"], "cluster_wall_s": dask["wall_s"],
            "local_steps_per_s": local["steps_per_s"], "cluster_steps_per_s": dask["steps_per_s"],
            "faster": "local batch engine" if local["wall_s"] <= dask["wall_s"]
            else "Dask LocalCluster (2 workers)"}
    out["load_after"] = os.getloadavg()
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=128)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--threads", type=int, default=min(2, os.cpu_count() or 1))
    ap.add_argument("--envelope-duration", type=float, default=4.0)
    ap.add_argument("--no-cluster", action="store_true")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    r = bench(a.runs, a.repeats, a.threads, a.envelope_duration, not a.no_cluster)
    if a.json:
        print(json.dumps(r, indent=2))
        return
    print(f"load average before {', '.join(f'{x:.2f}' for x in r['load_before'])}, after "
          f"{', '.join(f'{x:.2f}' for x in r['load_after'])} ({r['cpu_count']} CPUs, "
          f"{r['threads']} engine threads, best of {r['repeats']})")
    rates = r["rates"]
    print(f"  bench batch rate (rig, 64 sims)  {rates['bench']['steps_per_s']:>9.0f} steps/s")
    for k, label in (("open", f"open-loop sweep ({r['runs']} runs)"),
                     ("closed", f"closed-loop sweep ({r['runs']} runs)"),
                     ("closed_threads", "  ... chunks in threads"),
                     ("closed_one_batch", "  ... one batch, all threads"),
                     ("closed_shared", "  ... one model for all runs"),
                     ("envelope", "envelope (180 runs)")):
        v = rates[k]
        share = ("" if v["engine_share"] is None
                 else f"; in the engine {100 * v['engine_share']:.0f} %")
        print(f"  {label:<32} {v['steps_per_s']:>9.0f} steps/s  = {v['over_bench']:.2f} x "
              f"bench (target >= 0.8){share}  [{v.get('where', 'local batch engine')}]")
    e = r["engine_alone"]
    print(f"  engine alone, 64 sims, 10 steps a call, 1 thread: one model "
          f"{e['one_model']:.0f}, 64 models {e['own_models_shared_data']:.0f} (shared data), "
          f"{e['own_models_persistent']:.0f} (persistent) steps/s")
    if "local_vs_cluster" in r:
        c = r["local_vs_cluster"]
        print(f"  {r['runs']} runs in chunks of {c['chunk']}: local batch engine "
              f"{c['local_wall_s']:.1f} s, Dask LocalCluster(2 workers) {c['cluster_wall_s']:.1f} s"
              f" (start-up included): faster: {c['faster']}")


if __name__ == "__main__":
    main()
