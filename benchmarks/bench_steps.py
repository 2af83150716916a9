"""Step-rate benchmark: bare engine vs aerodynamics plugin vs mujoco.batch, one run.

    python benchmarks/bench_steps.py [--config ideal|rig] [--nstep N] [--nsim N]

Prints figures and the ratios against the bare-engine baseline measured in the same run
(targets from the issue: aero >= 0.6 x bare; batch on 2 threads >= 1.7 x single run).
Reported, never asserted: CI machines are shared.
"""

from __future__ import annotations

import argparse
import json

from finrocket_sim.nonlinear.bench import run_bench
from finrocket_sim.params import load_preset


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default="ideal", choices=("ideal", "rig"))
    ap.add_argument("--nstep", type=int, default=50000)
    ap.add_argument("--nsim", type=int, default=64)
    args = ap.parse_args()
    res = run_bench(load_preset("paper"), args.config, nstep=args.nstep, nsim=args.nsim)
    print(json.dumps(res, indent=2))
    print(f"aero / bare          = {res['aero_over_bare']:.3f}   (target >= 0.6)")
    print(f"batch / single (x{res['nthread']}) = {res['batch_over_single']:.3f}   "
          "(target >= 1.7 on 2 threads)")


if __name__ == "__main__":
    main()
