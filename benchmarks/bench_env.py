"""Environment-layer cost: env.step rate vs the bare rig stepping the same physics.

    python benchmarks/bench_env.py [--task pitch_track] [--config rig] [--repeats 3] [--json]

Both sides run in this process, interleaved (env, bare, env, bare, ...): one episode of
the environment with the preset's rig in still air, then a bare live rig (`RigBatch(...,
live=True)`, the engine the environment's physics wraps, without the scene) from the same
initial state with the same fin commands, so both take the same physics steps (checked
bit for bit); the best time of each is kept
(the machine is shared; CPU time of this process, not wall time, so that other processes
on the same cores count less). The bare side is the rig's `command` and `advance` alone;
the environment side
adds dm_control's loop, the action checks, the wind update, the observation (IMU noise
included) and the reward. Reported, never asserted; the target is an overhead <= 30 %.
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np

from finrocket_sim.envs import TASKS, load
from finrocket_sim.nonlinear.batch import RigBatch


def _episode_pair(env, sim: RigBatch, actions: np.ndarray, n_sub: int):
    """CPU seconds of one episode through the environment, then of the same physics steps
    on the bare live rig, from the same initial state (bit-identical physics)."""
    env.reset()
    ph = env.physics
    euler, rates = ph.euler(), ph.euler_rates()
    t0 = time.process_time()
    for a in actions:
        env.step(a)
    t_env = time.process_time() - t0
    sim.reset(euler=euler, euler_rates=rates)
    t0 = time.process_time()
    for a in actions:
        sim.command(a)
        sim.advance(n_sub)
    t_bare = time.process_time() - t0
    assert np.array_equal(sim.data.qpos, ph.data.qpos)  # the same physics steps were timed
    return t_env, t_bare


def bench(task: str, config: str, repeats: int) -> dict:
    # randomise=False: still air and the preset's rig, so that the bare rig can take
    # exactly the environment's physics steps; the randomised environment is timed apart
    env = load(task, config, seed=0, randomise=False)
    physics = env.physics
    n_sub = round(env.control_timestep() / physics.timestep())
    steps = env.task.episode_steps
    sim = RigBatch(physics.params, config, live=True)
    lim = physics.deflection_range
    # modest commands: the rig stays inside its travel, so no run hits a stop
    actions = np.random.default_rng(0).uniform(-0.2 * lim, 0.2 * lim, (steps, 4))
    pairs = [_episode_pair(env, sim, actions, n_sub) for _ in range(repeats)]
    te, tb = min(p[0] for p in pairs), min(p[1] for p in pairs)
    rand = load(task, config, seed=0)
    tr = []
    for _ in range(repeats):
        rand.reset()
        t0 = time.process_time()
        for a in actions:
            rand.step(a)
        tr.append(time.process_time() - t0)
    return {"task": task, "config": config, "control_steps": steps,
            "physics_per_control": n_sub, "bare_control_steps_per_s": steps / tb,
            "env_steps_per_s": steps / te, "env_physics_steps_per_s": steps * n_sub / te,
            "overhead": te / tb - 1.0, "randomised_env_steps_per_s": steps / min(tr)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--task", default=None, choices=tuple(TASKS), help="default: every task")
    ap.add_argument("--config", default=None, choices=("ideal", "rig"), help="default: both")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    rows = [bench(t, c, args.repeats)
            for t in ([args.task] if args.task else TASKS)
            for c in ([args.config] if args.config else ("ideal", "rig"))]
    load = os.getloadavg()  # the machine is shared: the figures are read against this
    if args.json:
        print(json.dumps({"load_average_1_5_15_min": load, "rows": rows}, indent=2))
        return
    print(f"load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} on {os.cpu_count()} cores")
    print(f"{'task':<16} {'config':<6} {'bare ctrl/s':>12} {'env steps/s':>12} "
          f"{'overhead':>9} {'randomised/s':>13}   (target: overhead <= 30 %)")
    for r in rows:
        print(f"{r['task']:<16} {r['config']:<6} {r['bare_control_steps_per_s']:>12.0f} "
              f"{r['env_steps_per_s']:>12.0f} {100 * r['overhead']:>8.1f}% "
              f"{r['randomised_env_steps_per_s']:>13.0f}")


if __name__ == "__main__":
    main()
