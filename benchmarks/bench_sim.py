"""Simulation speed of a scenario run, against the engine's floor, in one process.

    python benchmarks/bench_sim.py [--scenario scenarios/paper_pitch_step.yaml]
                                   [--config ideal] [--repeats 3] [--json OUT]

Best-of-`repeats` wall times, all measured here in turn (so `import mujoco`'s profiler
hook and the machine's load act on all alike; the load average is printed):

- ``run``: `NonlinearBackend.run` of the scenario (the engine steps the whole run);
- ``engine``: `mj_step(model, data, N)` on the model the run steps (built as the rig's
  engine builds it: its sensors off, the read-outs come from the state), from the same
  state, for the same N physics steps: the floor for this physics (target: run / engine
  >= 0.8 in rate);
- ``engine_no_aero``: the same without the aerodynamics plugin (the engine alone);
- ``previous``: the previous implementation (benchmarks/previous_runner.py: a Python
  call per sample and per physics step);
- ``scipy``, ``scipy_tight`` (``ideal`` only): a hand-written scipy model of the same
  nonlinear rig (benchmarks/scipy_rig.py: the gimbal's rigid-body dynamics, the plugin's
  forces per fin and per body strip in numpy) integrated by solve_ivp (DOP853) at the
  project's stated accuracy (rtol = atol = 1e-8) and at the engine's accuracy on this run
  (1e-13); with the agreement of each, and of the run, with the tight solution.

Rates are simulated seconds per wall second; ratios are against the run (target: the run
>= 60x faster than the scipy model). Reported, never asserted.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import mujoco
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))  # the benchmark helpers beside

from previous_runner import previous_run  # noqa: E402
from scipy_rig import ATOL, METHOD, RTOL, TIGHT, scipy_run  # noqa: E402

from finrocket_sim.nonlinear.layout import RigLayout  # noqa: E402
from finrocket_sim.nonlinear.model import build_model  # noqa: E402
from finrocket_sim.runs.runner import run_scenario  # noqa: E402
from finrocket_sim.runs.scenario import load_scenario  # noqa: E402

REPO = Path(__file__).resolve().parent.parent


def _best(fn, repeats: int) -> float:
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def _engine(scenario, aero: bool):
    """mj_step over the run's physics steps from its initial state, in one call, on the
    model the run's engine steps (aero False: without the aerodynamics plugin)."""
    m = build_model(scenario.params, scenario.config, aero=aero)
    m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_SENSOR)  # as the rig's engine
    d = mujoco.MjData(m)
    lay = RigLayout.of(m)
    ini = scenario.initial
    n = scenario.total_steps
    last = scenario.fin_commands()[-1]

    def go():
        mujoco.mj_resetDataKeyframe(m, d, 0)
        d.qpos[lay.hinge_qpos] = ini.euler
        d.qvel[lay.hinge_dof] = ini.euler_rates
        if lay.fin_qpos is not None:
            d.qpos[lay.fin_qpos] = ini.fins
        d.ctrl[lay.actuators] = last
        mujoco.mj_forward(m, d)
        mujoco.mj_step(m, d, n)

    return go


def _scipy_agreement(s) -> dict:
    """Max |difference| [rad, rad/s] of the run and of the scipy model at `RTOL` from the
    scipy model at `TIGHT`, per column (phi, theta, psi and their rates, 100 Hz)."""
    run = run_scenario(s, "nonlinear").columns
    cols = ("phi_deg", "theta_deg", "psi_deg", "phidot_deg_s", "thetadot_deg_s",
            "psidot_deg_s")
    engine = np.radians(np.column_stack([run[c] for c in cols]))
    tight = scipy_run(s, rtol=TIGHT, atol=TIGHT)
    stats: dict = {}
    loose = scipy_run(s, stats=stats)
    names = [c.replace("_deg_s", "").replace("_deg", "") for c in cols]
    return {"method": METHOD, "rtol": RTOL, "atol": ATOL, "tight": TIGHT,
            "nfev": stats["nfev"],
            "run_vs_tight": dict(zip(names, np.max(np.abs(engine - tight), axis=0).tolist(),
                                     strict=True)),
            "scipy_vs_tight": dict(zip(names, np.max(np.abs(loose - tight), axis=0).tolist(),
                                       strict=True))}


def run(scenario_path: str, config: str | None, repeats: int) -> dict:
    s = load_scenario(scenario_path, overrides={"config": config} if config else None)
    sim_s = s.duration
    res: dict = {"scenario": s.name, "config": s.config, "duration_s": sim_s,
                 "physics_steps": s.total_steps, "samples": s.n_samples,
                 "loadavg_before": os.getloadavg()[0]}
    times = {
        "run": _best(lambda: run_scenario(s, "nonlinear"), repeats),
        "engine": _best(_engine(s, True), repeats),
        "engine_no_aero": _best(_engine(s, False), repeats),
        "previous": _best(lambda: previous_run(s), repeats),
    }
    if s.config == "ideal":  # the scipy model is of the ideal rig only
        times["scipy"] = _best(lambda: scipy_run(s), repeats)
        times["scipy_tight"] = _best(lambda: scipy_run(s, rtol=TIGHT, atol=TIGHT), repeats)
    res["wall_s"] = times
    res["sim_s_per_wall_s"] = {k: sim_s / v for k, v in times.items()}
    res["run_rate_over_engine"] = times["engine"] / times["run"]
    res["run_rate_over_engine_no_aero"] = times["engine_no_aero"] / times["run"]
    res["run_speedup_over_previous"] = times["previous"] / times["run"]
    if s.config == "ideal":
        res["run_speedup_over_scipy"] = times["scipy"] / times["run"]
        res["run_speedup_over_scipy_tight"] = times["scipy_tight"] / times["run"]
        res["scipy"] = _scipy_agreement(s)
        # cost of one evaluation of the forces and dynamics: scipy's right-hand side
        # against one RK4 stage of the engine (4 per physics step)
        res["scipy_s_per_rhs"] = times["scipy"] / res["scipy"]["nfev"]
        res["engine_s_per_rk4_stage"] = times["engine"] / (4 * s.total_steps)
    res["loadavg_after"] = os.getloadavg()[0]
    return res


def report(r: dict) -> list[str]:
    w, rate = r["wall_s"], r["sim_s_per_wall_s"]
    lines = [f"{r['scenario']} ({r['config']}), {r['duration_s']:g} s simulated, "
             f"{r['physics_steps']} steps; load avg {r['loadavg_before']:.2f} -> "
             f"{r['loadavg_after']:.2f}"]
    for k in w:
        lines.append(f"  {k:15s} {w[k] * 1e3:9.1f} ms  {rate[k]:8.1f} sim-s/s")
    lines.append(f"  run rate / engine floor        {r['run_rate_over_engine']:.3f}  "
                 "(target >= 0.8)")
    lines.append(f"  run rate / engine without aero {r['run_rate_over_engine_no_aero']:.3f}")
    lines.append(f"  run speed-up over previous     {r['run_speedup_over_previous']:.2f}x")
    if "scipy" in r:
        a = r["scipy"]
        run_err = max(a["run_vs_tight"][k] for k in ("phi", "theta", "psi"))
        sci_err = max(a["scipy_vs_tight"][k] for k in ("phi", "theta", "psi"))
        lines.append(f"  run speed-up over scipy        {r['run_speedup_over_scipy']:.2f}x  "
                     f"(target >= 60x; {a['method']} rtol {a['rtol']:g}: angles within "
                     f"{sci_err:.1e} rad of the 1e-13 solution)")
        lines.append(f"  run speed-up over scipy tight  {r['run_speedup_over_scipy_tight']:.2f}x"
                     f"  (rtol {a['tight']:g}; the run's angles within {run_err:.1e} rad "
                     "of it)")
        lines.append(f"  one evaluation: scipy rhs {r['scipy_s_per_rhs'] * 1e6:.1f} us "
                     f"({a['nfev']} evaluations), engine RK4 stage "
                     f"{r['engine_s_per_rk4_stage'] * 1e6:.2f} us ({4 * r['physics_steps']}):"
                     f" {r['scipy_s_per_rhs'] / r['engine_s_per_rk4_stage']:.0f}x")
    return lines


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default=str(REPO / "scenarios" / "paper_pitch_step.yaml"))
    ap.add_argument("--config", default="ideal", help="ideal, rig, or '' for the file's")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--json", default=None)
    a = ap.parse_args(argv)
    r = run(a.scenario, a.config or None, a.repeats)
    for line in report(r):
        print(line)
    if a.json:
        Path(a.json).write_text(json.dumps(r, indent=2) + "\n")
    return r


if __name__ == "__main__":
    main()
