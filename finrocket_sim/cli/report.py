"""Sub-commands ``compare``, ``synth-log``, ``envelope`` and ``regress``.

    finrocket-sim compare TRAJ [TRAJ ...] --reference NAME_OR_PATH [--out DIR]
                          [--axes pitch,yaw,roll] [--log-models] [--bode]
                          [--preset paper] [--air-speed M_S] [--no-plots]
    finrocket-sim compare --paper [--preset paper] [--out DIR] [--no-plots]
    finrocket-sim synth-log SCENARIO --out LOG [--config rig|ideal] [--seed N] [--overwrite]
    finrocket-sim envelope [--out DIR] [--quick] [--jobs N] [--preset paper]
    finrocket-sim regress [--baselines DIR] [--update] [--only CASE,...] [--scenarios DIR]

TRAJ is a run CSV (``out/x/linear.csv``) or a rig log (recognised by its
``# format: finrocket-rig-log`` first line), optionally ``LABEL=PATH``. Exit codes as in
`finrocket_sim.cli.main`: 2 for a mistake in the input (unreadable file, no overlap, unknown
reference, missing baseline), 1 when ``regress`` finds a drift.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

from finrocket_sim.cli.common import CheckFailed, UserError, choice_list, positive_int

__all__ = ["register"]


def _axes(text: str) -> list[str]:
    from finrocket_sim.compare.axes import AXES

    return choice_list(text, AXES, "axis")


def register(subparsers) -> None:
    """Add ``compare``, ``synth-log``, ``envelope`` and ``regress``."""
    sp = subparsers.add_parser(
        "compare", help="Table 1 and Fig. 7 of models against one reference",
        description="Put run CSVs and rig logs on the reference's time grid and tabulate "
                    "the paper's Table 1 figures (Markdown, CSV, JSON) with Fig. 7 plots; "
                    "--paper sets our models next to the paper's published experiment "
                    "numbers (no experimental time series is public).")
    sp.add_argument("trajectories", nargs="*", metavar="TRAJ",
                    help="run CSV or rig log, optionally LABEL=PATH")
    sp.add_argument("--reference", default=None,
                    help="label (e.g. nonlinear, a rig log's stem) or file of the reference")
    sp.add_argument("--out", default=None, help="output folder (default out/compare, "
                                                "out/paper with --paper)")
    sp.add_argument("--axes", type=_axes, default=None,
                    help="axes to tabulate (default: those the reference's commands excite)")
    sp.add_argument("--log-models", action="store_true",
                    help="also compare the model columns a rig log carries (linear_*, ...)")
    sp.add_argument("--bode", action="store_true",
                    help="frequency response of every trajectory (chirp runs) over the "
                         "linear model's Bode diagram")
    sp.add_argument("--paper", action="store_true",
                    help="our models against the paper's experiment numbers (Sec. V-B)")
    sp.add_argument("--preset", default="paper", help="preset of --paper and --bode")
    sp.add_argument("--air-speed", type=float, default=None,
                    help="air speed of the analytic Bode [m/s] (default: the reference's)")
    sp.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    sp.set_defaults(func=cmd_compare)

    sp = subparsers.add_parser(
        "synth-log", help="a SYNTHETIC rig log from the nonlinear rig simulator",
        description="Run a scenario on the nonlinear backend (config rig: IMU noise, "
                    "saturation, friction) and write what its IMU and servos report as a "
                    "rig log marked 'synthetic: true'. It is not a measurement.")
    sp.add_argument("scenario", help="scenario YAML file")
    sp.add_argument("--out", required=True, help="rig log file to write")
    sp.add_argument("--config", choices=("ideal", "rig"), default="rig",
                    help="nonlinear configuration (default rig)")
    sp.add_argument("--seed", type=int, default=None, help="override the scenario's seed")
    sp.add_argument("--overwrite", action="store_true", help="replace an existing file")
    sp.set_defaults(func=cmd_synth_log)

    sp = subparsers.add_parser(
        "envelope", help="where the linear model stops matching the nonlinear one",
        description="Sweep step amplitude x air speed in ideal and rig; NRMSE fit of linear "
                    "against nonlinear (pitch angle, roll rate); envelope.json, "
                    "envelope.png.")
    sp.add_argument("--out", default="out/envelope", help="output folder")
    sp.add_argument("--quick", action="store_true",
                    help="a 2 x 2 grid of 4 s runs (for tests), not the full sweep")
    sp.add_argument("--jobs", type=positive_int, default=None,
                    help="worker processes (default: the CPU count)")
    sp.add_argument("--preset", default="paper")
    sp.set_defaults(func=cmd_envelope)

    sp = subparsers.add_parser(
        "regress", help="scenario suite against the stored baselines (exit 1 on drift)",
        description="Run the regression suite on both backends and compare peaks, steady "
                    "states, settling times and fits with baselines/regress.json within "
                    "the tolerances of finrocket_sim/runs/regress.py.")
    sp.add_argument("--baselines", default=None,
                    help="folder with regress.json, or a .json file (default: the "
                         "checkout's baselines/)")
    sp.add_argument("--update", action="store_true",
                    help="rewrite the baselines from this run (on purpose only)")
    sp.add_argument("--only", default=None,
                    help="comma-separated case names (a subset of the suite)")
    sp.add_argument("--scenarios", default=None,
                    help="folder of the suite's scenario files (default: the checkout's)")
    sp.set_defaults(func=cmd_regress)


# ---------------------------------------------------------------------------------------
def cmd_compare(args) -> int:
    from finrocket_sim.compare.align import compare
    from finrocket_sim.compare.entries import CompareError, resolve_entries

    if args.paper:
        if args.trajectories or args.reference:
            raise UserError("compare --paper runs its own models: give no TRAJ or "
                            "--reference with it")
        return _compare_paper(args)
    if not args.reference:
        raise UserError("compare needs --reference NAME_OR_PATH (the experiment, when there "
                        "is one), or --paper")
    if not args.trajectories:
        raise UserError("compare needs at least one TRAJ (run CSV or rig log)")
    out = Path(args.out or "out/compare")
    try:
        entries, ref = resolve_entries(args.trajectories, args.reference,
                                       log_models=args.log_models)
        comp = compare(entries, ref, axes=args.axes)
    except (CompareError, ValueError) as exc:
        raise UserError(str(exc)) from None
    bode = _compare_bode(args, comp) if args.bode else None
    paths = write_comparison(comp, out, plots=not args.no_plots)
    if bode is not None:
        paths += _write_bode(args, comp, bode, out)
    for p in paths:
        print(f"wrote {p}")
    return 0


def write_comparison(comp, out: Path, *, plots: bool = True) -> list[Path]:
    """Write a comparison's table (md, csv, json) and Fig. 7 plots; print the table."""
    from finrocket_sim.io.tables import table_markdown, write_table

    paths = write_table(comp.table, out)
    print(table_markdown(comp.table))
    if plots:
        from finrocket_sim.report.compare_plots import fig7_figure

        for axis in comp.table["axes"]:
            paths.append(fig7_figure(comp, axis, out / f"fig7_{axis}.png"))
    return paths


def _compare_bode(args, comp) -> dict:
    """axis -> (analytic, estimates, summary) of every trajectory; UserError if not chirps."""
    from finrocket_sim.compare.entries import CompareError
    from finrocket_sim.compare.freqresp import frequency_response_report
    from finrocket_sim.params import load_preset

    params = load_preset(args.preset)
    speed = args.air_speed
    if speed is None:
        ref = comp.entries[comp.reference]
        speed = ref.meta.get("air_speed_m_s") or ref.meta.get("mean_air_speed_m_s")
    trajs = {lab: e.traj for lab, e in comp.entries.items()}
    out = {}
    for axis in comp.table["axes"]:
        try:
            out[axis] = frequency_response_report(trajs, params, axis=axis, speed=speed)
        except CompareError as exc:
            raise UserError(f"--bode: {exc}") from None
    return out


def _write_bode(args, comp, bode: dict, out: Path) -> list[Path]:
    paths = []
    report = {}
    for axis, (ana, ests, summary) in bode.items():
        report[axis] = summary
        for lab, s in summary["estimates"].items():
            print(f"{axis} frequency response {lab}: {s['w_min_rad_s']:.3g}-"
                  f"{s['w_max_rad_s']:.3g} rad/s, max |dmag| {s['max_abs_mag_diff_db']:.2f} "
                  f"dB, max |dphase| {s['max_abs_phase_diff_deg']:.1f} deg vs {ana.label}")
        if not args.no_plots:
            from finrocket_sim.report.compare_plots import bode_overlay_figure

            synth = " [SYNTHETIC reference]" if comp.table["synthetic"] else ""
            paths.append(bode_overlay_figure(
                ana, ests, out / f"bode_{axis}.png",
                title=f"{axis}: chirp estimates over the linear model's Bode{synth}"))
    jpath = out / "frequency_response.json"
    jpath.write_text(json.dumps({"synthetic": comp.table["synthetic"], "axes": report},
                                indent=2) + "\n")
    return [jpath, *paths]


def _compare_paper(args) -> int:
    from finrocket_sim.compare.axes import AXES
    from finrocket_sim.compare.paper_table import paper_comparison, paper_table
    from finrocket_sim.io.tables import paper_table_markdown, write_paper_table
    from finrocket_sim.runs import paper_runs as P

    out = Path(args.out or "out/paper")
    t0 = time.perf_counter()
    runs = P.paper_runs(args.preset)
    table = paper_table(runs, preset=args.preset)
    fr = _paper_chirp(args.preset, out, plots=not args.no_plots)
    if fr is not None:
        table["frequency_response"] = fr[0]
    paths = write_paper_table(table, out)
    print(paper_table_markdown(table))
    if fr is not None:
        for lab, s in fr[0]["estimates"].items():
            print(f"pitch chirp {lab}: max |dmag| {s['max_abs_mag_diff_db']:.2f} dB, "
                  f"max |dphase| {s['max_abs_phase_diff_deg']:.1f} deg against the analytic "
                  f"Bode ({s['w_min_rad_s']:.2g}-{s['w_max_rad_s']:.2g} rad/s)")
        paths += fr[1]
    if not args.no_plots:
        from finrocket_sim.report.compare_plots import fig7_figure

        for axis in AXES:
            comp = paper_comparison(runs, axis)
            paths.append(fig7_figure(comp, axis, out / f"paper_table_fig7_{axis}.png"))
    for p in paths:
        print(f"wrote {p}")
    print(f"({time.perf_counter() - t0:.1f} s)")
    return 0


def _paper_chirp(preset: str, out: Path, *, plots: bool):
    """Pitch chirp (scenarios/pitch_chirp.yaml) on every model, over the analytic Bode."""
    from finrocket_sim.compare.freqresp import frequency_response_report
    from finrocket_sim.runs.regress import default_scenarios_dir
    from finrocket_sim.runs.runner import run_scenario
    from finrocket_sim.runs.scenario import load_scenario

    path = default_scenarios_dir() / "pitch_chirp.yaml"
    if not path.is_file():
        print(f"note: {path} not found: no chirp frequency response", file=sys.stderr)
        return None
    # the file runs 70 s: 9 s after the chirp ends for the pitch mode (decay time ~3.6 s)
    # to ring down, which the whole-record estimate assumes
    ov = {"preset": preset}
    ideal = load_scenario(path, overrides={**ov, "config": "ideal"})
    rig = load_scenario(path, overrides={**ov, "config": "rig"})
    trajs = {"linear (simulated)": run_scenario(ideal, "linear"),
             "nonlinear-ideal": run_scenario(ideal, "nonlinear"),
             "nonlinear-rig": run_scenario(rig, "nonlinear")}
    ana, ests, summary = frequency_response_report(trajs, ideal.params, axis="pitch",
                                                   speed=ideal.mean_air_speed())
    summary["scenario"] = path.name
    paths = []
    if plots:
        from finrocket_sim.report.compare_plots import bode_overlay_figure

        paths.append(bode_overlay_figure(
            ana, ests, out / "paper_bode_pitch.png",
            title="pitch chirp 0.05-3 Hz, 2 deg (pitch_chirp.yaml, 70 s): estimates over the "
                  "linear model's Bode"))
    return summary, paths


# ---------------------------------------------------------------------------------------
def cmd_synth_log(args) -> int:
    from finrocket_sim.io.riglog import RigLogError, RigLogWriter, rig_log_columns
    from finrocket_sim.runs.runner import run_scenario
    from finrocket_sim.runs.scenario import load_scenario

    overrides = {"config": args.config}
    if args.seed is not None:
        if args.seed < 0:
            raise UserError(f"--seed must be >= 0, got {args.seed}")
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
    src = {"phi_deg": "imu_phi_deg", "theta_deg": "imu_theta_deg", "psi_deg": "imu_psi_deg",
           "p_deg_s": "imu_p_deg_s", "q_deg_s": "imu_q_deg_s", "r_deg_s": "imu_r_deg_s"}
    for i in range(1, 5):
        src[f"delta{i}_cmd_deg"] = f"delta{i}_deg"
        src[f"delta{i}_meas_deg"] = f"fin{i}_deg"
    path = Path(args.out)
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        with RigLogWriter(path, meta, cols, overwrite=args.overwrite) as w:
            data = {c: traj[src[c]] for c in cols if c in src}
            data["t_s"] = traj.t
            for k in range(len(traj)):
                row = {c: data[c][k] for c in cols if c != "seq"}
                row["seq"] = k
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


# ---------------------------------------------------------------------------------------
def cmd_envelope(args) -> int:
    from finrocket_sim.runs import envelope as E

    if args.quick:
        kw = dict(amplitudes=E.QUICK_AMPLITUDES_DEG, speeds=E.QUICK_SPEEDS_M_S,
                  duration_s=E.QUICK_DURATION_S)
    else:
        kw = dict(amplitudes=E.DEFAULT_AMPLITUDES_DEG, speeds=E.DEFAULT_SPEEDS_M_S,
                  duration_s=E.DEFAULT_DURATION_S)

    def progress(done, total):
        if sys.stderr.isatty():
            sys.stderr.write(f"\r  envelope {done}/{total}")
            if done == total:
                sys.stderr.write("\n")
            sys.stderr.flush()

    env = E.run_envelope(preset=args.preset, jobs=args.jobs, progress=progress, **kw)
    print(f"envelope: {env['runs']} runs ({len(env['amplitudes_deg'])} amplitudes x "
          f"{len(env['speeds_m_s'])} speeds x {len(env['channels'])} channels x "
          f"{len(env['configs'])} configs, {env['duration_s']:g} s each) in "
          f"{env['elapsed_s']:.1f} s on {env['jobs']} process(es)")
    for line in env["findings"]:
        print(f"  {line}")
    paths = E.write_envelope(env, args.out)
    from finrocket_sim.report.compare_plots import envelope_figure  # matplotlib: drawing only

    paths.append(envelope_figure(env, Path(args.out) / "envelope.png"))
    for p in paths:
        print(f"wrote {p}")
    return 0


# ---------------------------------------------------------------------------------------
def cmd_regress(args) -> int:
    from finrocket_sim.runs import regress as R

    path = R.baseline_file(args.baselines)
    only = [s.strip() for s in args.only.split(",") if s.strip()] if args.only else None
    try:
        cases = [R.case_name(s, c) for s, c in R.suite_cases(only)]
        baseline = None if args.update else R.load_baselines(path)
    except R.BaselineError as exc:
        raise UserError(str(exc)) from None

    def progress(case, seconds):
        print(f"  {case:<28} {seconds:6.2f} s")

    t0 = time.perf_counter()
    try:
        now, _ = R.run_suite(args.scenarios, only=only, progress=progress)
    except R.BaselineError as exc:
        raise UserError(str(exc)) from None
    elapsed = time.perf_counter() - t0
    if args.update:
        keep = None
        if only and path.is_file():
            try:
                keep = {k: v for k, v in R.load_baselines(path).items()
                        if k.split("/")[0] not in cases}
            except R.BaselineError as exc:  # never drop the other cases silently
                raise UserError(f"{exc}; --update --only would lose the other cases: fix "
                                "the file, or delete it and run --update without --only") \
                    from None
        R.write_baselines(path, now, merge_into=keep)
        print(f"regress: wrote {len(now)} metrics of {len(cases)} case(s) to {path} "
              f"({elapsed:.1f} s)")
        return 0
    drifts = R.compare_metrics(baseline, now, cases=cases)
    checked = sum(1 for k in baseline if k.split("/")[0] in cases)
    if drifts:
        print(R.format_drifts(drifts))
        raise CheckFailed(f"{len(drifts)} of {checked} metrics drifted from {path} "
                          f"({elapsed:.1f} s); if the change is intended, run "
                          "`finrocket-sim regress --update`")
    print(f"regress: {checked} metrics of {len(cases)} case(s) within tolerance of {path} "
          f"({elapsed:.1f} s)")
    return 0
