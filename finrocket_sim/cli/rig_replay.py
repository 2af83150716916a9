"""``finrocket-sim rig replay``: a rig log's commanded fins fed to the models on the log's
own time base, compared with the log (Table 1, Fig. 7) as the reference.

A missing or unreadable log, or no overlap with the models, is a `UserError` (exit 2).
"""

from __future__ import annotations

import warnings
from pathlib import Path

from finrocket_sim.cli.common import SEED_MAX, in_range, with_examples
from finrocket_sim.cli.compare import write_comparison
from finrocket_sim.core.errors import UserError
from finrocket_sim.core.names import CONFIGS
from finrocket_sim.core.outputs import OutputFolder, default_out


def register(subparsers):
    sp = subparsers.add_parser(
        "replay",
        help="feed a rig log's commands to the models and compare them with the log",
        description="Feed the log's commanded fins into the linear and nonlinear models on "
        "the log's own time base (held between rows) and write the comparison report "
        "(Table 1 and Fig. 7) with the log as the reference.",
    )
    sp.add_argument("log", help="rig log (finrocket-rig-log CSV)")
    sp.add_argument("--out", default=None,
                    help="folder for the report (default out/rig-replay/<log name>)")
    sp.add_argument("--preset", default=None, help="models' preset (default: the log's)")
    sp.add_argument("--config", choices=CONFIGS, default=None,
                    help="nonlinear configuration (default: the log's, else rig)")
    sp.add_argument("--seed", type=in_range(0, SEED_MAX, integer=True), default=None,
                    help=f"IMU noise seed of the model (0 to {SEED_MAX})")
    sp.add_argument("--axes", default=None, help="comma-separated axes (default: commanded)")
    sp.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    return with_examples(
        sp,
        "finrocket-sim rig replay logs/yaw.csv",
        "finrocket-sim rig replay logs/yaw.csv --config rig --axes pitch,yaw")


def run(args) -> int:
    # the models (mujoco, scipy) and the comparison: not needed to build the parser
    from finrocket_sim.compare.align import compare
    from finrocket_sim.compare.entries import CompareError
    from finrocket_sim.io.riglog import RigLogError, read_rig_log
    from finrocket_sim.rig.replay import replay

    log = Path(args.log)
    if log.is_dir():
        raise UserError(f"{log} is a directory, not a rig log; give the log's .csv file")
    if not log.is_file():
        raise UserError(f"{log}: no such rig log")
    out = OutputFolder(args.out or default_out("rig-replay", log.stem), "rig replay",
                       inputs=[log], settings={"preset": args.preset, "config": args.config,
                                               "seed": args.seed})
    axes = [a.strip() for a in args.axes.split(",")] if args.axes else None
    try:
        # the replay needs rows to replay: a header alone is the user's input to fix
        # (the replay reads the file again; a log is small next to the models' work)
        with warnings.catch_warnings():  # the replay's own read reports a cut-off row
            warnings.simplefilter("ignore")
            read_rig_log(log, allow_truncated_tail=True, min_rows=2)
        entries, ref, notes = replay(args.log, preset=args.preset, config=args.config,
                                     seed=args.seed)
        comp = compare(entries, ref, axes=axes, title=f"Replay of {log.name}: "
                         f"models against the log")
    except (RigLogError, CompareError) as exc:
        raise UserError(str(exc)) from None
    for n in notes:
        print(f"note: {n}")
    with out:
        paths = write_comparison(comp, out.path, plots=not args.no_plots)
    for p in paths:
        print(f"wrote {out.shown(p)}")
    return 0
