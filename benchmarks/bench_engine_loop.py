"""The closed loop inside the engine against the engine's own rate, in one run.

    python benchmarks/bench_engine_loop.py [--runs 64 1024] [--repeats 2] [--large-repeats 1]
                                           [--threads 2] [--sil path/to/controller.yaml]
                                           [--json] [--out results.json]

Measured in this process; the machine may be shared and its load moves from minute to
minute, so every case is bracketed by its baselines, measured just before and just after
it, and reported as a ratio to their mean, of steps per wall second and of steps per CPU
second of this process (which the machine's other users do not add to). The repeats'
median is reported with their range: on this shared machine the engine's own rate moves by
up to a fifth between seconds, so the best of a few ratios is the luckiest bracket, not the
loop (the load average is printed too):

- the baselines, `finrocket_sim.nonlinear.bench`'s on the ``rig`` model: the batch rate
  (64 simulations, 1000 steps per engine call, nothing else: ``bench``'s) and the
  single-run rate (one simulation stepping alone); and once the engine alone on 64
  simulations with a model each (a sweep's runs: their own compiled model and persistent
  data), held commands, to tell the loop's cost from the per-run models';
- ``chunk N``: one closed-loop chunk of N runs of sweeps/lqr_pitch_robustness.yaml
  (`run_chunk`, every run with its own compiled model, as the sweep gives them), simulated
  physics steps per second of wall time, and without the time its model compiles take
  (about a third of a chunk's wall time: the rig's model is compiled once per run);
  ``per sample`` the same chunk sample by sample from Python;
- ``single run``: scenarios/lqr_pitch_step.yaml flown alone (`fly_scenario`), against
  the single-run rate of the bare engine stepping the same number of steps;
- with ``--sil``, the same single run and chunk with that controller file in place of the
  scenario's (a compiled flight controller, docs/sil.md);
- every chunk with the wall and CPU seconds inside its engine calls (`Batch.rollout`): on
  the per-sample path those calls are the bare engine stepping the chunk's own flown steps
  on its own models, no controller plugin, which tells what the loop costs from what the
  flown physics and the per-run models cost against ``bench``'s free swing.

Each rate is printed over its baseline (the median repeat, and the range of the repeats'
CPU ratios); the targets: >= 0.9 of the batch rate for a chunk,
>= 0.85 of the single-run rate for a single run.

BLAS runs on one thread unless OPENBLAS_NUM_THREADS says otherwise: OpenBLAS's workers
spin for a while after a call, and after the LQR's design (when a scenario loads, outside
the timed block) that spin counted as up to half a single run's CPU seconds on the quiet
machine. The runs' bits do not depend on it (docs/loop.md).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # before numpy: see the docstring

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
from mujoco import batch as mj_batch  # noqa: E402

from finrocket_sim.nonlinear import batch as batch_module  # noqa: E402
from finrocket_sim.nonlinear.model import build_model  # noqa: E402
from finrocket_sim.params import load_preset  # noqa: E402
from finrocket_sim.runs.closed_loop import fly_scenario  # noqa: E402
from finrocket_sim.runs.scenario import load_scenario  # noqa: E402
from finrocket_sim.runs.sweep import load_sweep, run_chunk  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SWEEP = ROOT / "sweeps" / "lqr_pitch_robustness.yaml"
SCENARIO = ROOT / "scenarios" / "lqr_pitch_step.yaml"


class Clock:
    """Wall and CPU seconds (this process's, all its threads: what the other users of a
    shared machine do not add to) of a block."""

    def __enter__(self):
        self._w, self._c = time.perf_counter(), time.process_time()
        return self

    def __exit__(self, *exc):
        self.wall = time.perf_counter() - self._w
        self.cpu = time.process_time() - self._c


def _rates(steps: int, clock: Clock) -> dict:
    return {"steps_per_s": steps / clock.wall, "steps_per_cpu_s": steps / clock.cpu,
            "wall_s": clock.wall, "cpu_s": clock.cpu}


def _chunk(runs: int, nthread: int, *, engine: bool, controller: str | None) -> dict:
    sw = load_sweep(SWEEP, runs=runs)
    scen = sw.scenario()
    if controller is not None:
        scen = load_scenario(SCENARIO, overrides={"controller": str(controller)})
    with CompileClock() as compiles, EngineClock() as calls, Clock() as clock:
        res = run_chunk(sw, scen, np.arange(runs), nthread=nthread, engine=engine)
    steps = int(res["steps"])
    return {**_rates(steps, clock), "compile_s": compiles.seconds,
            "engine_wall_s": calls.wall, "engine_cpu_s": calls.cpu,
            "engine_steps_per_cpu_s": steps / calls.cpu}


class EngineClock:
    """Wall and CPU seconds spent inside the batch engine's rollouts, while installed: on
    the per-sample path, the bare engine stepping the chunk's own flown steps on its own
    models (no controller plugin), 10 steps a call."""

    def __enter__(self):
        self.wall = self.cpu = 0.0
        self._saved = saved = mj_batch.Batch.rollout

        def timed(*a, **kw):
            w, c = time.perf_counter(), time.process_time()
            try:
                return saved(*a, **kw)
            finally:
                self.wall += time.perf_counter() - w
                self.cpu += time.process_time() - c

        mj_batch.Batch.rollout = timed
        return self

    def __exit__(self, *exc):
        mj_batch.Batch.rollout = self._saved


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


def _single(engine: bool, controller: str | None, steps: int) -> dict:
    overrides = None if controller is None else {"controller": str(controller)}
    sc = load_scenario(SCENARIO, overrides=overrides)
    with Clock() as clock:
        fly_scenario(sc, "nonlinear", engine=engine)
    return _rates(steps, clock)


class Baseline:
    """The engine's own rates on the rig model, measured just before and just after each
    case (the machine's load moves between minutes; a ratio to its own brackets holds):
    bench's batch (64 simulations, 1000 steps a call: `mujoco.batch.Batch.step`, `calls`
    calls, about a second each side on the quiet machine) and a single run
    (`mujoco.mj_step` on one MjData), in steps per wall and per CPU second."""

    def __init__(self, nthread: int, steps: int, calls: int = 3):
        self.model = build_model(load_preset("paper"), "rig")
        self.nthread, self.steps, self.calls = nthread, steps, calls

    def rates(self) -> tuple[dict, dict]:
        b = mj_batch.Batch(self.model, nsim=64, nthread=self.nthread)
        b.bind("qpos")[:, :3] = np.linspace(0.01, 0.1, 64)[:, None]  # off trim, as bench
        with Clock() as batch:
            for _ in range(self.calls):
                b.step(nstep=1000)
        d = mujoco.MjData(self.model)
        mujoco.mj_resetDataKeyframe(self.model, d, 0)
        d.qpos[:3] = (0.05, 0.1, 0.02)
        with Clock() as single:
            mujoco.mj_step(self.model, d, self.steps)
        return _rates(64 * 1000 * self.calls, batch), _rates(self.steps, single)

    def around(self, f):
        """f()'s result and the baseline rates (batch, single) around it, averaged."""
        b0 = self.rates()
        value = f()
        b1 = self.rates()
        return value, tuple({k: 0.5 * (x[k] + y[k]) for k in x} for x, y in zip(b0, b1,
                                                                               strict=True))


def _over(case: dict, base: dict) -> dict:
    return {**case, "over_wall": case["steps_per_s"] / base["steps_per_s"],
            "over_cpu": case["steps_per_cpu_s"] / base["steps_per_cpu_s"]}


def _own_models(nsim: int, steps: int, nthread: int) -> dict:
    """The engine alone on nsim simulations with a model each (as a sweep's runs have,
    with their persistent data): held commands, 1000 steps a call."""
    from finrocket_sim.nonlinear.batch import RigBatch

    p = load_preset("paper")
    own = [dataclasses.replace(p) for _ in range(nsim)]  # distinct objects: a model each
    b = RigBatch(p, "rig", nsim=nsim, nthread=nthread, run_params=own)
    with Clock() as clock:
        for _ in range(steps // 1000):
            b.advance(1000, strict=False)
    return _rates(nsim * (steps // 1000) * 1000, clock)


def _first_and(measured: tuple, which: int) -> tuple[dict, dict]:
    """(the case, baseline `which` of its bracket: 0 batch, 1 single) of `Baseline.around`."""
    value, baselines = measured
    return value, baselines[which]


def _median_of(cases: list[dict]) -> dict:
    """The repeat of median CPU ratio, with every repeat's ratios beside it."""
    ordered = sorted(cases, key=lambda c: c["over_cpu"])
    return {**ordered[(len(ordered) - 1) // 2],
            "repeats_over_cpu": [c["over_cpu"] for c in cases],
            "repeats_over_wall": [c["over_wall"] for c in cases]}


def _note(key: str, x: dict) -> None:
    """A case's figures as soon as they are measured (a long run leaves what it measured)."""
    print(f"# {key}: {x['over_wall']:.3f} / {x['over_cpu']:.3f} (wall / CPU ratio, median; "
          f"CPU {_spread(x)}), {x['wall_s']:.1f} s, load {os.getloadavg()[0]:.1f}",
          file=sys.stderr, flush=True)


def _spread(x: dict) -> str:
    """The repeats' CPU ratios as 'lo-hi of n' (or the one)."""
    r = x.get("repeats_over_cpu") or [x["over_cpu"]]
    return f"{min(r):.2f}-{max(r):.2f} of {len(r)}" if len(r) > 1 else f"{r[0]:.2f}, one run"


def bench(runs: list[int], repeats: int, nthread: int, sil: str | None,
          large_repeats: int | None = None, single: bool = True,
          per_sample: bool = True) -> dict:
    p = load_preset("paper")
    sc = load_scenario(SCENARIO)
    steps = int(round(sc.duration / p.simulation.timestep))
    base = Baseline(nthread, steps)
    out: dict = {"nthread": nthread, "cpu_count": os.cpu_count(), "single_steps": steps,
                 "openblas_threads": os.environ.get("OPENBLAS_NUM_THREADS"),
                 "loadavg_start": os.getloadavg()}
    own, (batch, _) = base.around(lambda: _own_models(64, steps, nthread))
    out["own_models"] = _over(own, batch)
    _note("own_models", out["own_models"])
    cases = [("lqr", None)] + ([("sil", sil)] if sil else [])
    for name, ctl in cases:
        for engine in (True, False) if single else ():
            key = f"{name}_single{'' if engine else '_per_sample'}"
            out[key] = _median_of([
                _over(*_first_and(base.around(lambda c=ctl, e=engine: _single(e, c, steps)), 1))
                for _ in range(repeats)])
            _note(key, out[key])
        for n in runs:
            for engine in ((True, False) if n == runs[0] and per_sample else (True,)):
                key = f"{name}_chunk{n}{'' if engine else '_per_sample'}"
                reps = repeats if n == runs[0] or large_repeats is None else large_repeats
                def case(n=n, c=ctl, e=engine):
                    return _chunk(n, nthread, engine=e, controller=c)

                out[key] = _median_of([_over(*_first_and(base.around(case), 0))
                                       for _ in range(reps if engine else 1)])
                _note(key, out[key])
    out["loadavg_end"] = os.getloadavg()
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, nargs="+", default=[64, 1024])
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--threads", type=int, default=min(2, os.cpu_count() or 1))
    ap.add_argument("--sil", default=None, help="a kind: sil controller file")
    ap.add_argument("--large-repeats", type=int, default=None,
                    help="repeats of the chunks after the first size (default: --repeats)")
    ap.add_argument("--no-single", action="store_true", help="chunks only")
    ap.add_argument("--no-per-sample", action="store_true",
                    help="no chunk sample by sample (otherwise: the first size's)")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--out", default=None, help="also write the figures as JSON there")
    a = ap.parse_args()
    r = bench(a.runs, a.repeats, a.threads, None if a.sil is None else str(Path(a.sil).resolve()),
              a.large_repeats, not a.no_single, not a.no_per_sample)
    if a.out:
        Path(a.out).write_text(json.dumps(r, indent=2) + "\n")
    if a.json:
        print(json.dumps(r, indent=2))
        return
    print("\n".join(report(r, a.runs)))


def report(r: dict, runs: list[int]) -> list[str]:
    """The figures as printed lines."""
    lines = []
    lines.append(f"engine threads {r['nthread']}, {r['cpu_count']} CPUs, load average "
                 f"{r['loadavg_start'][0]:.2f} -> {r['loadavg_end'][0]:.2f}; every ratio is to the "
                 "baselines measured just before and after it, per wall second / per CPU second")
    o = r["own_models"]
    lines.append(f"64 simulations with a model each, engine alone: {o['over_wall']:.2f} / "
                 f"{o['over_cpu']:.2f} x bench's batch")
    for name in ("lqr", "sil"):
        for key, what in (("single", "inside the engine"), ("single_per_sample",
                                                                    "sample by sample")):
            x = r.get(f"{name}_{key}")
            if x is None:
                continue
            lines.append(f"[{name}] single closed-loop run ({r['single_steps']} steps), {what}: "
                         f"{x['steps_per_s']:,.0f} steps/s = {x['over_wall']:.2f} / "
                         f"{x['over_cpu']:.2f} x the bare engine (median; CPU {_spread(x)}; "
                         "target >= 0.85)")
        for n in runs:
            for suffix, what in (("", "inside the engine"), ("_per_sample", "sample by sample")):
                c = r.get(f"{name}_chunk{n}{suffix}")
                if c is None:
                    continue
                lines.append(
                    f"[{name}] closed-loop chunk of {n}, {what}: {c['steps_per_s']:,.0f} "
                    f"steps/s = {c['over_wall']:.2f} / {c['over_cpu']:.2f} x bench's batch "
                    f"(median; CPU {_spread(c)}; target >= 0.9), {c['wall_s']:.1f} s "
                    f"({c['compile_s']:.1f} s of model compiles)")
        ps = r.get(f"{name}_chunk{runs[0]}_per_sample") or {}
        for n in runs if "engine_steps_per_cpu_s" in ps else ():
            c, bare = r.get(f"{name}_chunk{n}"), ps["engine_steps_per_cpu_s"]
            lines.append(f"[{name}] chunk of {n} inside the engine, per CPU second: "
                         f"{c['steps_per_cpu_s'] / bare:.2f} x the bare engine's calls "
                         f"stepping the same flown steps (the per-sample chunk's); its own "
                         f"engine calls {c['engine_steps_per_cpu_s'] / bare:.2f} x")
    return lines


if __name__ == "__main__":
    main()
