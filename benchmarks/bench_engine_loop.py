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

- the baselines: `bench`'s batch rate on the ``rig`` model (`finrocket_sim.nonlinear.bench`:
  64 simulations, 1000 steps per engine call, a free swing from off trim, nothing else),
  and the bare engine stepping the case's own steps again (`Flown`, `replay`): every
  engine call of the case, flown once untimed with its controls recorded, stepped again
  from the same state rows with the controller plugin disarmed and the recorded controls
  applied. That the replay ends every call in the flown state, bit for bit, is checked and
  printed ("same steps");
- ``chunk N``: one closed-loop chunk of N runs of sweeps/lqr_pitch_robustness.yaml
  (`run_chunk`, every run with its own compiled model, as the sweep gives them), simulated
  physics steps per second, over `bench`'s batch (the target) and over the same steps,
  with the seconds of its model compiles and the share of its CPU seconds outside the
  engine's calls (`Batch.rollout`); ``per sample`` the same chunk sample by sample from
  Python, over `bench`'s batch;
- ``single run``: scenarios/lqr_pitch_step.yaml flown alone (`fly_scenario`), inside the
  engine and sample by sample (the same bits), over the bare engine stepping the engine
  path's steps;
- with ``--sil``, the same single run and chunk with that controller file in place of the
  scenario's (a compiled flight controller, docs/sil.md).

Each rate is printed over its baseline (the median repeat, and the range of the repeats'
CPU ratios); the targets: >= 0.9 of `bench`'s batch rate for a chunk, >= 0.85 of the bare
engine stepping the same steps for a single run.

BLAS runs on one thread unless OPENBLAS_NUM_THREADS says otherwise: OpenBLAS's workers
spin for a while after a call, and after the LQR's design (when a scenario loads, outside
the timed block) that spin counted as up to half a single run's CPU seconds on the quiet
machine. The runs' bits do not depend on it (docs/loop.md).
"""

from __future__ import annotations

import argparse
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
CTRL = mujoco.mjtState.mjSTATE_CTRL.value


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
            "engine_wall_s": calls.wall, "engine_cpu_s": calls.cpu}


class EngineClock:
    """Wall and CPU seconds spent inside the batch engine's rollouts, while installed (what
    is left of a chunk is Python: its models' builds, the draws, the records)."""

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


class Flown:
    """Every engine call of a case (`Batch.rollout`), kept while installed, so that the bare
    engine can step the same steps again (`replay`): the batch (its models and data), the
    call's steps and simulations, its state rows before and after, and the controls the
    engine applied at each of its steps (``ctrl``, recorded after each). The calls of the
    engine-side loop take user data, and the loop writes ``ctrl`` after a step for the next
    one; a call that took ``ctrl`` itself would not replay as flown, and `replay` says so."""

    def __enter__(self):
        self.calls = []
        self._saved = saved = mj_batch.Batch.rollout

        def kept(batch, nstep, control=None, control_spec=CTRL, record=("qpos",), ids=None,
                 out=None):
            start = batch.state.copy()
            asked = "ctrl" in record
            rec = saved(batch, nstep, control, control_spec,
                        [*record] if asked else [*record, "ctrl"], ids, out)
            ctrl = rec["ctrl"].copy() if asked else rec.pop("ctrl")
            self.calls.append((batch, nstep, ids, start, ctrl, batch.state.copy()))
            return rec

        mj_batch.Batch.rollout = kept
        return self

    def __exit__(self, *exc):
        mj_batch.Batch.rollout = self._saved


def _flown(f) -> list:
    """The engine calls of f() (`Flown`), f run once untimed."""
    with Flown() as flown:
        f()
    return flown.calls


def replay(calls: list) -> dict:
    """The bare engine stepping the same steps as `calls` (`Flown`): each call again from
    its state before, with the engine-side loop disarmed (its plugin then returns at once
    and writes nothing) and the recorded controls applied, one call for one call,
    recording only the clock. Rates per simulated step of the calls; ``same``: whether
    every call ended in its flown state, qpos and qvel bit for bit (the check that these
    are the same steps)."""
    same, wall, cpu, steps = True, 0.0, 0.0, 0
    for batch, nstep, ids, start, ctrl, end in calls:
        steps += nstep * (batch.nsim if ids is None else len(ids))
        m = batch.model
        rows = slice(None) if ids is None else np.asarray(ids)
        batch.state[rows] = start[rows]
        law = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_PLUGIN, "controller")
        if law >= 0:
            batch.bind("plugin_state")[rows, m.plugin_stateadr[law]] = 0.0  # LAW_ARMED
        # the control of step k is what the step before it left (the first: the state's)
        control = np.concatenate([batch.bind("ctrl")[rows][:, None], ctrl[:, :-1]], axis=1)
        with Clock() as clock:
            mj_batch.Batch.rollout(batch, nstep, control, CTRL, [mujoco.mjtState.mjSTATE_TIME],
                                   ids)
        wall, cpu = wall + clock.wall, cpu + clock.cpu
        physics = slice(1, 1 + m.nq + m.nv)  # after the clock: qpos, qvel
        same &= np.array_equal(batch.state[rows, physics], end[rows, physics])
    return {"steps_per_s": steps / wall, "steps_per_cpu_s": steps / cpu, "wall_s": wall,
            "cpu_s": cpu, "same": bool(same)}


class Baseline:
    """`bench`'s batch rate on the rig model, measured just before and just after each
    case (the machine's load moves between minutes; a ratio to its own brackets holds): 64
    simulations, 1000 steps a call (`mujoco.batch.Batch.step`, `calls` calls, about a
    second each side on the quiet machine), in steps per wall and per CPU second."""

    def __init__(self, nthread: int, calls: int = 3):
        self.model = build_model(load_preset("paper"), "rig")
        self.nthread, self.calls = nthread, calls

    def rates(self) -> dict:
        b = mj_batch.Batch(self.model, nsim=64, nthread=self.nthread)
        b.bind("qpos")[:, :3] = np.linspace(0.01, 0.1, 64)[:, None]  # off trim, as bench
        with Clock() as batch:
            for _ in range(self.calls):
                b.step(nstep=1000)
        return _rates(64 * 1000 * self.calls, batch)


def _mean(x: dict, y: dict) -> dict:
    return {k: (0.5 * (x[k] + y[k]) if k != "same" else x[k] and y[k]) for k in x}


def _over(case: dict, base: dict, name: str = "") -> dict:
    """The case's rates over a baseline's, as ``over_wall`` and ``over_cpu`` (with a name:
    ``over_NAME_wall``, ``over_NAME_cpu``)."""
    at = f"over_{name}_" if name else "over_"
    return {**case, at + "wall": case["steps_per_s"] / base["steps_per_s"],
            at + "cpu": case["steps_per_cpu_s"] / base["steps_per_cpu_s"]}


def _bracketed(case, base: Baseline | None, calls: list | None) -> dict:
    """One repeat of case(): its rates over `bench`'s batch (``over_*``, with `base`) and over
    the bare engine stepping its own steps again (``over_same_*``, with the `calls` `Flown`
    kept of it; the bare engine's over `bench`'s as ``same_over_bench_cpu``), each baseline
    measured just before and just after it."""
    b0 = base.rates() if base else None
    s0 = replay(calls) if calls else None
    value = case()
    s1 = replay(calls) if calls else None
    b1 = base.rates() if base else None
    if calls:
        same = _mean(s0, s1)
        value = {**_over(value, same, "same"), "same_steps": same["same"]}
    if base:
        bench_rate = _mean(b0, b1)
        value = _over(value, bench_rate)
        if calls:
            value["same_over_bench_cpu"] = same["steps_per_cpu_s"] / bench_rate["steps_per_cpu_s"]
    return value


def _median_of(cases: list[dict], key: str = "over_cpu") -> dict:
    """The repeat of median `key` ratio, with every repeat's CPU and wall ratios beside it."""
    ordered = sorted(cases, key=lambda c: c[key])
    at = key[:-len("cpu")]
    return {**ordered[(len(ordered) - 1) // 2], "median_of": key,
            "repeats_over_cpu": [c[key] for c in cases],
            "repeats_over_wall": [c[at + "wall"] for c in cases]}


def _note(key: str, x: dict) -> None:
    """A case's figures as soon as they are measured (a long run leaves what it measured)."""
    at = x["median_of"][:-len("cpu")]
    print(f"# {key}: {x[at + 'wall']:.3f} / {x[at + 'cpu']:.3f} ({at}wall / cpu, median; "
          f"CPU {_spread(x)}), {x['wall_s']:.1f} s, load {os.getloadavg()[0]:.1f}",
          file=sys.stderr, flush=True)


def _spread(x: dict) -> str:
    """The repeats' CPU ratios as 'lo-hi of n' (or the one)."""
    r = x["repeats_over_cpu"]
    return f"{min(r):.2f}-{max(r):.2f} of {len(r)}" if len(r) > 1 else f"{r[0]:.2f}, one run"


def bench(runs: list[int], repeats: int, nthread: int, sil: str | None,
          large_repeats: int | None = None, single: bool = True,
          per_sample: bool = True) -> dict:
    p = load_preset("paper")
    sc = load_scenario(SCENARIO)
    steps = int(round(sc.duration / p.simulation.timestep))
    base = Baseline(nthread)
    out: dict = {"nthread": nthread, "cpu_count": os.cpu_count(), "single_steps": steps,
                 "openblas_threads": os.environ.get("OPENBLAS_NUM_THREADS"),
                 "loadavg_start": os.getloadavg()}
    cases = [("lqr", None)] + ([("sil", sil)] if sil else [])
    for name, ctl in cases:
        if single:
            # the single run's baseline: the bare engine stepping the engine path's steps
            # (the per-sample path flies the same bits, tests/runs/test_engine_loop.py)
            flown = _flown(lambda c=ctl: _single(True, c, steps))
        for engine in (True, False) if single else ():
            key = f"{name}_single{'' if engine else '_per_sample'}"
            out[key] = _median_of([
                _bracketed(lambda c=ctl, e=engine: _single(e, c, steps), None, flown)
                for _ in range(repeats)], "over_same_cpu")
            _note(key, out[key])
        for n in runs:
            for engine in ((True, False) if n == runs[0] and per_sample else (True,)):
                key = f"{name}_chunk{n}{'' if engine else '_per_sample'}"
                reps = repeats if n == runs[0] or large_repeats is None else large_repeats

                def case(n=n, c=ctl, e=engine):
                    return _chunk(n, nthread, engine=e, controller=c)

                flown = _flown(case) if engine else None
                out[key] = _median_of([_bracketed(case, base, flown)
                                       for _ in range(reps if engine else 1)])
                del flown  # a chunk's models and controls: 0.4 GB at 1024 runs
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
    lines = [f"engine threads {r['nthread']}, {r['cpu_count']} CPUs, load average "
             f"{r['loadavg_start'][0]:.2f} -> {r['loadavg_end'][0]:.2f}; every ratio is to the "
             "baselines measured just before and after it, per wall second / per CPU second; "
             "'the same steps': the bare engine stepping the case's own steps again"]
    for name in ("lqr", "sil"):
        for key, what in (("single", "inside the engine"), ("single_per_sample",
                                                                    "sample by sample")):
            x = r.get(f"{name}_{key}")
            if x is None:
                continue
            lines.append(f"[{name}] single closed-loop run ({r['single_steps']} steps), {what}: "
                         f"{x['steps_per_s']:,.0f} steps/s = {x['over_same_wall']:.2f} / "
                         f"{x['over_same_cpu']:.2f} x the bare engine stepping the same steps "
                         f"(median; CPU {_spread(x)}; target >= 0.85; same steps: "
                         f"{_yes(x['same_steps'])})")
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
                if "over_same_cpu" in c:
                    lines.append(
                        f"    {c['over_same_wall']:.2f} / {c['over_same_cpu']:.2f} x the bare "
                        f"engine stepping the same steps (same steps: {_yes(c['same_steps'])}), "
                        f"which itself runs at {c['same_over_bench_cpu']:.2f} x bench's batch "
                        "per CPU second")
                lines.append(f"    {1 - c['engine_cpu_s'] / c['cpu_s']:.0%} of its CPU seconds "
                             "outside the engine's calls")
    return lines


def _yes(flag: bool) -> str:
    return "yes" if flag else "NO"


if __name__ == "__main__":
    main()
