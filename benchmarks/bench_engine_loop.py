"""The closed loop inside the engine against the engine's own rate, in one run.

    python benchmarks/bench_engine_loop.py [--runs 64 1024] [--repeats 2] [--threads 2]
                                           [--sil path/to/controller.yaml] [--json]

Measured in this process, interleaved repeat by repeat (the machine may be shared: the best
of each is kept, and the load average is printed with the figures):

- ``bench``: `finrocket_sim.nonlinear.bench.run_bench` on the ``rig`` model: its batch rate
  (64 simulations, 1000 steps per engine call, nothing else) and its single-run rate (one
  simulation stepping alone): the baselines; and the engine alone on 64 simulations with
  a model each (a sweep's runs: their own compiled model and persistent data), held
  commands, to tell the loop's cost from the per-run models';
- ``chunk N``: one closed-loop chunk of N runs of sweeps/lqr_pitch_robustness.yaml
  (`run_chunk`, every run with its own compiled model, as the sweep gives them), simulated
  physics steps per second of wall time, and without the time its model compiles take
  (about a third of a chunk's wall time: the rig's model is compiled once per run);
  ``per sample`` the same chunk sample by sample from Python;
- ``single run``: scenarios/lqr_pitch_step.yaml flown alone (`fly_scenario`), against
  the single-run rate of the bare engine stepping the same number of steps;
- with ``--sil``, the same single run and chunk with that controller file in place of the
  scenario's (a compiled flight controller, docs/sil.md).

Each rate is printed over its baseline; the targets: >= 0.9 of the batch rate for a chunk,
>= 0.85 of the single-run rate for a single run.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import time
from pathlib import Path

import numpy as np

from finrocket_sim.nonlinear import batch as batch_module
from finrocket_sim.nonlinear.bench import run_bench
from finrocket_sim.params import load_preset
from finrocket_sim.runs.closed_loop import fly_scenario
from finrocket_sim.runs.scenario import load_scenario
from finrocket_sim.runs.sweep import load_sweep, run_chunk

ROOT = Path(__file__).resolve().parents[1]
SWEEP = ROOT / "sweeps" / "lqr_pitch_robustness.yaml"
SCENARIO = ROOT / "scenarios" / "lqr_pitch_step.yaml"


def _best(f, repeats: int) -> float:
    return min(f() for _ in range(repeats))


def _timed(f) -> float:
    t0 = time.perf_counter()
    f()
    return time.perf_counter() - t0


def _chunk(runs: int, nthread: int, *, engine: bool, controller: str | None) -> dict:
    sw = load_sweep(SWEEP, runs=runs)
    scen = sw.scenario()
    if controller is not None:
        scen = load_scenario(SCENARIO, overrides={"controller": str(controller)})
    with CompileClock() as compiles:
        t0 = time.perf_counter()
        res = run_chunk(sw, scen, np.arange(runs), nthread=nthread, engine=engine)
        wall = time.perf_counter() - t0
    return {"steps": int(res["steps"]), "wall_s": wall, "steps_per_s": res["steps"] / wall,
            "compile_s": compiles.seconds,
            "steps_per_s_without_compiles": res["steps"] / (wall - compiles.seconds)}


class CompileClock:
    """Wall time spent compiling the rig's models (one per run in this sweep), while
    installed."""

    def __enter__(self):
        self.seconds = 0.0
        self._saved = batch_module._engine_model

        def timed(*a, **kw):
            t0 = time.perf_counter()
            try:
                return self._saved(*a, **kw)
            finally:
                self.seconds += time.perf_counter() - t0

        batch_module._engine_model = timed
        return self

    def __exit__(self, *exc):
        batch_module._engine_model = self._saved


def _single(engine: bool, controller: str | None) -> float:
    overrides = None if controller is None else {"controller": str(controller)}
    sc = load_scenario(SCENARIO, overrides=overrides)
    return _timed(lambda: fly_scenario(sc, "nonlinear", engine=engine))


def _own_models_rate(nsim: int, steps: int, nthread: int) -> float:
    """The engine alone on nsim simulations with a model each (as a sweep's runs have,
    with their persistent data): held commands, 1000 steps a call, steps/s."""
    from finrocket_sim.nonlinear.batch import RigBatch

    p = load_preset("paper")
    own = [dataclasses.replace(p) for _ in range(nsim)]  # distinct objects: a model each
    b = RigBatch(p, "rig", nsim=nsim, nthread=nthread, run_params=own)
    t0 = time.perf_counter()
    for _ in range(steps // 1000):
        b.advance(1000, strict=False)
    return nsim * (steps // 1000) * 1000 / (time.perf_counter() - t0)


def bench(runs: list[int], repeats: int, nthread: int, sil: str | None) -> dict:
    p = load_preset("paper")
    sc = load_scenario(SCENARIO)
    steps = int(round(sc.duration / p.simulation.timestep))
    out: dict = {"nthread": nthread, "cpu_count": os.cpu_count(), "single_steps": steps}
    base = [run_bench(p, "rig", nstep=steps, nsim=64, batch_nstep=1000, nthread=nthread)
            for _ in range(repeats)]
    out["batch_steps_per_s"] = max(b["batch_steps_per_s"] for b in base)
    out["single_engine_steps_per_s"] = max(b["aero_steps_per_s"] for b in base)
    out["own_models_steps_per_s"] = max(_own_models_rate(64, steps, nthread)
                                        for _ in range(repeats))
    cases = [("lqr", None)] + ([("sil", sil)] if sil else [])
    for name, ctl in cases:
        single = _best(lambda c=ctl: _single(True, c), repeats)
        out[f"{name}_single_steps_per_s"] = steps / single
        out[f"{name}_single_per_sample_steps_per_s"] = steps / _single(False, ctl)
        for n in runs:
            best = max((_chunk(n, nthread, engine=True, controller=ctl)
                        for _ in range(repeats)), key=lambda r: r["steps_per_s"])
            out[f"{name}_chunk{n}"] = best
        slow = _chunk(runs[0], nthread, engine=False, controller=ctl)
        out[f"{name}_chunk{runs[0]}_per_sample"] = slow
    out["loadavg"] = os.getloadavg()
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, nargs="+", default=[64, 1024])
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--threads", type=int, default=min(2, os.cpu_count() or 1))
    ap.add_argument("--sil", default=None, help="a kind: sil controller file")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    r = bench(a.runs, a.repeats, a.threads, a.sil)
    if a.json:
        print(json.dumps(r, indent=2))
        return
    batch, single = r["batch_steps_per_s"], r["single_engine_steps_per_s"]
    print(f"engine threads {r['nthread']}, {r['cpu_count']} CPUs, load average "
          f"{r['loadavg'][0]:.2f}")
    own = r["own_models_steps_per_s"]
    print(f"bench: batch {batch:,.0f} steps/s (64 sims), single run {single:,.0f} steps/s; "
          f"64 sims with a model each {own:,.0f} = {own / batch:.2f} x the batch")
    for name in ("lqr", "sil"):
        if f"{name}_single_steps_per_s" not in r:
            continue
        s = r[f"{name}_single_steps_per_s"]
        ps = r[f"{name}_single_per_sample_steps_per_s"]
        print(f"[{name}] single closed-loop run ({r['single_steps']} steps): {s:,.0f} steps/s "
              f"= {s / single:.2f} x the bare engine (target >= 0.85); per sample "
              f"{ps:,.0f} = {ps / single:.2f}")
        for n in a.runs:
            c = r[f"{name}_chunk{n}"]
            e = c["steps_per_s_without_compiles"]
            print(f"[{name}] closed-loop chunk of {n}: {c['steps_per_s']:,.0f} steps/s = "
                  f"{c['steps_per_s'] / batch:.2f} x bench's batch, {c['wall_s']:.1f} s; "
                  f"without its {c['compile_s']:.1f} s of model compiles {e:,.0f} = "
                  f"{e / batch:.2f} x (target >= 0.9)")
        c = r[f"{name}_chunk{a.runs[0]}_per_sample"]
        print(f"[{name}] the chunk of {a.runs[0]} sample by sample: {c['steps_per_s']:,.0f} "
              f"steps/s = {c['steps_per_s'] / batch:.2f} x bench's batch")


if __name__ == "__main__":
    main()
