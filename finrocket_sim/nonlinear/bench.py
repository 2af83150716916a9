"""Step-rate measurements of the MuJoCo rig, all taken in one process and one run.

Ratios are only meaningful within a run (docs/model.md section 7: `import mujoco` installs a
profiler hook, and the machine is shared), so every figure is measured here together.
"""

from __future__ import annotations

import os
import time

import mujoco
import numpy as np
from mujoco import batch as mj_batch

from finrocket_sim.nonlinear.model import build_model
from finrocket_sim.params.schema import Params


def _steps_per_s(model: mujoco.MjModel, nstep: int, repeats: int = 3) -> float:
    """Best-of-`repeats` single-simulation RK4 step rate [steps/s] from trim."""
    data = mujoco.MjData(model)
    best = 0.0
    for _ in range(repeats):
        mujoco.mj_resetDataKeyframe(model, data, 0)
        data.qpos[:3] = (0.05, 0.1, 0.02)  # off trim, so the aerodynamics do real work
        t0 = time.perf_counter()
        mujoco.mj_step(model, data, nstep)
        best = max(best, nstep / (time.perf_counter() - t0))
    return best


def _batch_steps_per_s(model: mujoco.MjModel, nsim: int, nstep: int, nthread: int,
                       repeats: int = 3) -> float:
    """Aggregate step rate [sim-steps/s] of `mujoco.batch.Batch` over nsim simulations."""
    best = 0.0
    for _ in range(repeats):
        b = mj_batch.Batch(model, nsim=nsim, nthread=nthread)
        qpos = b.bind("qpos")
        qpos[:, :3] = np.linspace(0.01, 0.1, nsim)[:, None]
        t0 = time.perf_counter()
        b.step(nstep=nstep)
        best = max(best, nsim * nstep / (time.perf_counter() - t0))
    return best


def run_bench(p: Params, config: str = "ideal", *, nstep: int = 20000, nsim: int = 64,
              batch_nstep: int = 1000, nthread: int | None = None) -> dict:
    """Bare vs aero single-run rates and the batch rates at 1 and `nthread` threads."""
    nthread = nthread or min(2, os.cpu_count() or 1)
    bare = build_model(p, config, aero=False)
    aero = build_model(p, config, aero=True)
    out = {
        "config": config,
        "integrator": "RK4",
        "timestep_s": aero.opt.timestep,
        "n_strips": p.body.n_strips,
        "bare_steps_per_s": _steps_per_s(bare, nstep),
        "aero_steps_per_s": _steps_per_s(aero, nstep),
        "nsim": nsim,
        "nthread": nthread,
        "batch_1thread_steps_per_s": _batch_steps_per_s(aero, nsim, batch_nstep, 1),
        "batch_steps_per_s": _batch_steps_per_s(aero, nsim, batch_nstep, nthread),
        "cpu_count": os.cpu_count(),
    }
    out["aero_over_bare"] = out["aero_steps_per_s"] / out["bare_steps_per_s"]
    out["batch_over_single"] = out["batch_steps_per_s"] / out["aero_steps_per_s"]
    out["batch_thread_scaling"] = out["batch_steps_per_s"] / out["batch_1thread_steps_per_s"]
    return out
