"""``finrocket-sim rig replay``: a rig log's commanded fins fed to the models on the log's
own time base, compared with the log (Table 1, Fig. 7) as the reference.

A missing or unreadable log, or no overlap with the models, is a `UserError` (exit 2).
"""

from __future__ import annotations

from pathlib import Path

from finrocket_sim.cli.compare import write_comparison
from finrocket_sim.core.errors import UserError
from finrocket_sim.core.names import CONFIGS


def register(subparsers):
    sp = subparsers.add_parser(
        "replay",
        help="feed a rig log's commands to the models and compare them with the log",
        description="Feed the log's commanded fins into the linear and nonlinear models on "
        "the log's own time base (held between rows) and write the comparison report "
        "(Table 1 and Fig. 7) with the log as the reference.",
    )
    sp.add_argument("log", help="rig log (finrocket-rig-log CSV)")
    sp.add_argument("--out", default="out/replay", help="folder for the report")
    sp.add_argument("--preset", default=None, help="models' preset (default: the log's)")
    sp.add_argument("--config", choices=CONFIGS, default=None,
                    help="nonlinear configuration (default: the log's, else rig)")
    sp.add_argument("--seed", type=int, default=None, help="IMU noise seed of the model")
    sp.add_argument("--axes", default=None, help="comma-separated axes (default: commanded)")
    sp.add_argument("--no-plots", action="store_true")
    return sp


def run(args) -> int:
    # the models (mujoco, scipy) and the comparison: not needed to build the parser
    from finrocket_sim.compare.align import compare
    from finrocket_sim.compare.entries import CompareError
    from finrocket_sim.io.riglog import RigLogError
    from finrocket_sim.rig.replay import replay

    if not Path(args.log).is_file():
        raise UserError(f"{args.log}: no such rig log")
    axes = [a.strip() for a in args.axes.split(",")] if args.axes else None
    try:
        entries, ref, notes = replay(args.log, preset=args.preset, config=args.config,
                                     seed=args.seed)
        comp = compare(entries, ref, axes=axes, title=f"Replay of {Path(args.log).name}: "
                         f"models against the log")
    except (RigLogError, CompareError) as exc:
        raise UserError(str(exc)) from None
    for n in notes:
        print(f"note: {n}")
    for p in write_comparison(comp, Path(args.out), plots=not args.no_plots):
        print(f"wrote {p}")
    return 0
