"""``finrocket-sim bench``: step rates of the MuJoCo rig (bare engine, aerodynamics, batch).

    finrocket-sim bench [--preset paper] [--config ideal|rig] [--nstep N] [--nsim N]
                        [--nthread N] [--json]
"""

from __future__ import annotations

from finrocket_sim.cli.common import (
    add_config_option,
    add_preset_option,
    in_range,
    with_examples,
)
from finrocket_sim.core import jsonio


def register(subparsers):
    sp = subparsers.add_parser(
        "bench", help="step rates: bare engine, aerodynamics, batch",
        description="Physics steps per second of the bare engine, of the rig with its "
                    "aerodynamics plugin, and of a batch of rigs on the thread pool, "
                    "measured in one process.")
    add_preset_option(sp)
    add_config_option(sp, "ideal")
    # a rate needs at least one step; the upper bounds keep a typo from running for hours
    sp.add_argument("--nstep", type=in_range(1, 10**8, integer=True), default=20000,
                    help="steps of each single-run timing (1 to 1e8, default 20000)")
    sp.add_argument("--nsim", type=in_range(1, 4096, integer=True), default=64,
                    help="simulations in the batch timing (1 to 4096, default 64)")
    sp.add_argument("--nthread", type=in_range(1, 256, integer=True), default=None,
                    help="batch threads (1 to 256, default min(2, CPUs))")
    sp.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    return with_examples(
        sp,
        "finrocket-sim bench",
        "finrocket-sim bench --config rig --nsim 256 --nthread 2")


def run(args) -> int:
    # mujoco: only this command's run needs the engine
    from finrocket_sim.nonlinear.bench import run_bench
    from finrocket_sim.params import load_preset

    res = run_bench(load_preset(args.preset), args.config, nstep=args.nstep, nsim=args.nsim,
                    nthread=args.nthread)
    if args.json:
        print(jsonio.dumps(res))
    else:
        for k, v in res.items():
            print(f"  {k:<28} {v:.4g}" if isinstance(v, float) else f"  {k:<28} {v}")
    return 0
