"""``finrocket-sim synth-log``: a SYNTHETIC rig log from the nonlinear rig simulator.

    finrocket-sim synth-log SCENARIO --out LOG [--config rig|ideal] [--seed N] [--overwrite]
"""

from __future__ import annotations

from pathlib import Path

from finrocket_sim.cli.common import SEED_MAX, in_range, with_examples, writable_file
from finrocket_sim.core.columns import LOG_SEQ, SIMULATED_RIG_LOG
from finrocket_sim.core.errors import UserError
from finrocket_sim.core.names import CONFIGS


def register(subparsers):
    sp = subparsers.add_parser(
        "synth-log", help="a SYNTHETIC rig log from the nonlinear rig simulator",
        description="Run a scenario on the nonlinear backend (config rig: IMU noise, "
                    "saturation, friction) and write what its IMU and servos report as a "
                    "rig log marked 'synthetic: true'. It is not a measurement.")
    sp.add_argument("scenario", help="scenario YAML file")
    sp.add_argument("--out", required=True, help="rig log file to write")
    sp.add_argument("--config", choices=CONFIGS, default="rig",
                    help="nonlinear configuration (default rig)")
    sp.add_argument("--seed", type=in_range(0, SEED_MAX, integer=True), default=None,
                    help=f"override the scenario's seed (0 to {SEED_MAX})")
    sp.add_argument("--overwrite", action="store_true", help="replace an existing file")
    return with_examples(
        sp,
        "finrocket-sim synth-log scenarios/yaw_doublet.yaml --out logs/yaw.csv "
        "--seed 1")


def run(args) -> int:
    # mujoco: the log comes from the nonlinear backend
    from finrocket_sim.io.riglog import RigLogError, RigLogWriter, rig_log_columns
    from finrocket_sim.runs.runner import run_scenario
    from finrocket_sim.runs.scenario import load_scenario

    path = Path(args.out)
    # before the (possibly long) simulation: the log can be written and does not exist
    writable_file(path, "--out")
    if path.exists() and not args.overwrite:
        raise UserError(f"--out {path} exists; pass --overwrite to replace it")
    overrides = {"config": args.config}
    if args.seed is not None:
        overrides["seed"] = args.seed
    sc = load_scenario(args.scenario, overrides=overrides)
    traj = run_scenario(sc, "nonlinear")
    cols = rig_log_columns(measured_fins=True, seq=True)
    meta = {"rig_id": f"synthetic-{sc.config}", "air_speed_m_s": sc.mean_air_speed(),
            "sample_rate_hz": sc.sample_rate, "synthetic": True,
            "scenario": sc.name, "config": sc.config, "seed": str(sc.seed),
            "notes": (f"SYNTHETIC: not a measurement. Written by finrocket-sim synth-log from "
                      f"scenario {sc.name} on the nonlinear simulator (config {sc.config}).\n"
                      "Attitude and rates are what the simulated IMU reports (noise, "
                      "saturation); delta*_meas_deg the simulated servo angles.")}
    data = {c: traj[SIMULATED_RIG_LOG[c]] for c in cols if c != LOG_SEQ}
    try:
        # atomic: the log appears under its name only complete; Ctrl-C leaves no trace
        with RigLogWriter(path, meta, cols, overwrite=args.overwrite, atomic=True) as w:
            for k in range(len(traj)):
                row = {c: v[k] for c, v in data.items()}
                row[LOG_SEQ] = k
                w.write_row(row)
    except FileExistsError:
        raise UserError(f"{path} exists; pass --overwrite to replace it") from None
    except RigLogError as exc:
        raise UserError(str(exc)) from None
    print(f"wrote {path}: SYNTHETIC rig log, {len(traj)} rows, scenario {sc.name}, "
          f"config {sc.config}, seed {sc.seed}")
    for n in traj.notes:
        print(f"  note: {n}")
    return 0
