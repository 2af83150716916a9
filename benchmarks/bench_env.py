"""Environment-layer cost: env.step rate vs the bare simulator stepping the same physics.

    python benchmarks/bench_env.py [--task pitch_track] [--config rig] [--steps 2000]
                                   [--repeats 3] [--json]

Both sides run in this process, interleaved (bare, env, bare, env, ...), with the same fin
commands and the same physics steps per control step; the best time of each is kept
(the machine is shared; CPU time of this process, not wall time, so that other processes
on the same cores count less). The bare side is `RigSimulator.step` alone; the environment side
adds dm_control's loop, the action checks, the wind update, the observation (IMU noise
included) and the reward. Reported, never asserted; the target is an overhead <= 30 %.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from finrocket_sim.envs import TASKS, load
from finrocket_sim.nonlinear.simulator import RigSimulator


def _bare(sim: RigSimulator, actions: np.ndarray, n_sub: int) -> float:
    sim.reset()
    t0 = time.process_time()
    for a in actions:
        sim.step(a, n_sub)
    return time.process_time() - t0


def _env(env, actions: np.ndarray) -> float:
    env.reset()
    t0 = time.process_time()
    for a in actions:
        ts = env.step(a)
        if ts.last():
            env.reset()  # counted: an agent's loop pays for its resets too
    return time.process_time() - t0


def bench(task: str, config: str, steps: int, repeats: int) -> dict:
    env = load(task, config, seed=0)
    physics = env.physics
    n_sub = round(env.control_timestep() / physics.timestep())
    sim = RigSimulator(physics.params, config)
    lim = physics.deflection_range
    # modest commands: the rig stays inside its travel, so no run hits a stop
    actions = np.random.default_rng(0).uniform(-0.2 * lim, 0.2 * lim, (steps, 4))
    bare, envt = [], []
    for _ in range(repeats):
        bare.append(_bare(sim, actions, n_sub))
        envt.append(_env(env, actions))
    tb, te = min(bare), min(envt)
    return {"task": task, "config": config, "control_steps": steps, "physics_per_control": n_sub,
            "bare_control_steps_per_s": steps / tb, "env_steps_per_s": steps / te,
            "env_physics_steps_per_s": steps * n_sub / te, "overhead": te / tb - 1.0}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--task", default=None, choices=tuple(TASKS), help="default: every task")
    ap.add_argument("--config", default=None, choices=("ideal", "rig"), help="default: both")
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    rows = [bench(t, c, args.steps, args.repeats)
            for t in ([args.task] if args.task else TASKS)
            for c in ([args.config] if args.config else ("ideal", "rig"))]
    if args.json:
        print(json.dumps(rows, indent=2))
        return
    print(f"{'task':<16} {'config':<6} {'bare ctrl/s':>12} {'env steps/s':>12} "
          f"{'overhead':>9}   (target <= 30 %)")
    for r in rows:
        print(f"{r['task']:<16} {r['config']:<6} {r['bare_control_steps_per_s']:>12.0f} "
              f"{r['env_steps_per_s']:>12.0f} {100 * r['overhead']:>8.1f}%")


if __name__ == "__main__":
    main()
