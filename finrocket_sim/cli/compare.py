"""``finrocket-sim compare``: the paper's Table 1 and Fig. 7 of models against one reference.

    finrocket-sim compare TRAJ [TRAJ ...] --reference NAME_OR_PATH [--out DIR]
                          [--axes pitch,yaw,roll] [--log-models] [--bode]
                          [--preset paper] [--air-speed M_S] [--no-plots]
    finrocket-sim compare --paper [--preset paper] [--out DIR] [--no-plots]

TRAJ is a run CSV (``out/x/linear.csv``) or a rig log (recognised by its
``# format: finrocket-rig-log`` first line), optionally ``LABEL=PATH``. A mistake in the
input (unreadable file, no overlap, unknown reference, a file whose folder's manifest says
it is incomplete) is a `UserError` (exit 2). The output goes to
``out/compare/<reference label>`` (``out/compare/paper_table`` with --paper) unless
--out says otherwise; it replaces the previous comparison there as a whole
(`finrocket_sim.core.outputs`).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

from finrocket_sim.cli.common import AIR_SPEED_M_S, choice_list, in_range, with_examples
from finrocket_sim.core import jsonio
from finrocket_sim.core.errors import UserError
from finrocket_sim.core.outputs import OutputFolder, check_input, default_out


def _axes(text: str) -> list[str]:
    # the comparison module loads scipy and the run machinery: only when --axes is given
    from finrocket_sim.compare.axes import AXES

    return choice_list(text, AXES, "axis")


def register(subparsers):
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
    sp.add_argument("--out", default=None,
                    help="output folder (default out/compare/<reference label>, "
                         "out/compare/paper_table with --paper)")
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
    sp.add_argument("--air-speed", type=in_range(*AIR_SPEED_M_S, lo_open=True, unit="m/s"),
                    default=None, help="air speed of the analytic Bode [m/s] (> 0 and <= "
                                       f"{AIR_SPEED_M_S[1]:g}; default: the reference's)")
    sp.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    return with_examples(
        sp,
        "finrocket-sim compare --paper",
        "finrocket-sim compare out/run/paper_pitch_step/linear.csv "
        "out/run/paper_pitch_step/nonlinear.csv --reference nonlinear")


def run(args) -> int:
    # scipy (alignment, frequency response): not needed to build the parser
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
    # the inputs are read (never written) before --out is checked: a mistake in them is
    # the first thing to report; nothing is written before both are known good
    for spec in [*args.trajectories, args.reference]:
        path = _spec_path(spec)
        if path.is_dir():
            raise UserError(f"{path} is a directory, not a trajectory; give a run CSV "
                            "(out/run/<name>/linear.csv) or a rig log")
        if path.is_file():
            _check_run_csv(path)
            for warning in check_input(path):
                print(f"finrocket-sim: warning: {warning}", file=sys.stderr)
    try:
        entries, ref = resolve_entries(args.trajectories, args.reference,
                                         log_models=args.log_models)
        comp = compare(entries, ref, axes=args.axes)
    except (CompareError, ValueError) as exc:
        raise UserError(str(exc)) from None
    bode = _compare_bode(args, comp) if args.bode else None
    out = OutputFolder(args.out or default_out("compare", ref), "compare",
                       inputs=[_spec_path(s) for s in args.trajectories],
                       settings={"reference": args.reference, "axes": args.axes})
    with out:
        paths = write_comparison(comp, out.path, plots=not args.no_plots)
        if bode is not None:
            paths += _write_bode(args, comp, bode, out.path)
    for p in paths:
        print(f"wrote {out.shown(p)}")
    return 0


def _check_run_csv(path: Path) -> None:
    """UserError naming the line and column of the first thing that keeps a run CSV
    (a header of names, then rows of as many numbers) from reading; a rig log (first
    line ``# format: ...``) is left to its own reader."""
    try:
        with path.open("rb") as fh:
            raw = fh.read()
    except OSError as exc:
        raise UserError(f"{path}: cannot read ({exc.strerror})") from None
    if raw.startswith(b"#"):
        return
    try:
        lines = raw.decode("utf-8").splitlines()
    except UnicodeDecodeError:
        raise UserError(f"{path}: not a text file; give a run CSV or a rig log") from None
    if not lines or not lines[0].strip():
        raise UserError(f"{path}: empty; give a run CSV (a header row of column names, "
                        "then rows of numbers) or a rig log")
    names = [n.strip() for n in lines[0].split(",")]
    for number, line in enumerate(lines[1:], start=2):
        if not line.strip():
            continue
        fields = line.split(",")
        if len(fields) != len(names):
            raise UserError(f"{path}, line {number}: {len(fields)} values where the header "
                            f"names {len(names)} columns; every row needs one value per "
                            "column (a file cut off or edited by hand?)")
        for name, field in zip(names, fields, strict=True):
            try:
                float(field)
            except ValueError:
                raise UserError(f"{path}, line {number}, column {name!r}: {field.strip()!r} "
                                "is not a number; a run CSV holds numbers only") from None


def _spec_path(spec: str) -> Path:
    """The file of a ``PATH`` or ``LABEL=PATH`` argument (as the entries reader splits it)."""
    label, sep, rest = spec.partition("=")
    return Path(rest) if sep and label and not Path(spec).exists() else Path(spec)


def write_comparison(comp, out: Path, *, plots: bool = True) -> list[Path]:
    """Write a comparison's table (md, csv, json) and Fig. 7 plots; print the table."""
    # scipy (alignment, frequency response): not needed to build the parser
    from finrocket_sim.io.tables import table_markdown, write_table

    paths = write_table(comp.table, out)
    print(table_markdown(comp.table))
    if plots:
        # matplotlib: not with --no-plots
        from finrocket_sim.report.compare_plots import fig7_figure

        for axis in comp.table["axes"]:
            paths.append(fig7_figure(comp, axis, out / f"fig7_{axis}.png"))
    return paths


def _compare_bode(args, comp) -> dict:
    """axis -> (analytic, estimates, summary) of every trajectory; UserError if not chirps."""
    # scipy (alignment, frequency response): not needed to build the parser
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
            # matplotlib: not with --no-plots
            from finrocket_sim.report.compare_plots import bode_overlay_figure

            synth = " [SYNTHETIC reference]" if comp.table["synthetic"] else ""
            paths.append(bode_overlay_figure(
                ana, ests, out / f"bode_{axis}.png",
                title=f"{axis}: chirp estimates over the linear model's Bode{synth}"))
    jpath = out / "frequency_response.json"
    jsonio.write_json(jpath, {"synthetic": comp.table["synthetic"], "axes": report})
    return [jpath, *paths]


def _compare_paper(args) -> int:
    # scipy (alignment, frequency response): not needed to build the parser
    from finrocket_sim.compare.axes import AXES
    from finrocket_sim.compare.paper_table import paper_comparison, paper_table
    from finrocket_sim.io.tables import paper_table_markdown, write_paper_table
    from finrocket_sim.runs.paper_runs import paper_runs

    stem = Path(args.preset).stem
    name = "paper_table" if args.preset == "paper" else f"paper_table-{stem}"
    folder = OutputFolder(args.out or default_out("compare", name), "compare --paper",
                          settings={"preset": args.preset})
    t0 = time.perf_counter()
    with folder:  # opened before the runs: a bad --out fails before any work
        out = folder.path
        runs = paper_runs(args.preset)
        table = paper_table(runs, preset=args.preset)
        fr = _paper_chirp(args.preset, out, plots=not args.no_plots)
        if fr is not None:
            table["frequency_response"] = fr[0]
        paths = write_paper_table(table, out)
        print(paper_table_markdown(table))
        if fr is not None:
            for lab, s in fr[0]["estimates"].items():
                print(f"pitch chirp {lab}: max |dmag| {s['max_abs_mag_diff_db']:.2f} dB, "
                      f"max |dphase| {s['max_abs_phase_diff_deg']:.1f} deg against the "
                      f"analytic Bode ({s['w_min_rad_s']:.2g}-{s['w_max_rad_s']:.2g} rad/s)")
            paths += fr[1]
        if not args.no_plots:
            # matplotlib: not with --no-plots
            from finrocket_sim.report.compare_plots import fig7_figure

            for axis in AXES:
                comp = paper_comparison(runs, axis)
                paths.append(fig7_figure(comp, axis, out / f"paper_table_fig7_{axis}.png"))
    for p in paths:
        print(f"wrote {folder.shown(p)}")
    print(f"({time.perf_counter() - t0:.1f} s)")
    return 0


def _paper_chirp(preset: str, out: Path, *, plots: bool):
    """Pitch chirp (scenarios/pitch_chirp.yaml) on every model, over the analytic Bode."""
    # scipy (frequency response), mujoco (the chirp runs on the nonlinear backend)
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
        # matplotlib: not with --no-plots
        from finrocket_sim.report.compare_plots import bode_overlay_figure

        paths.append(bode_overlay_figure(
            ana, ests, out / "paper_bode_pitch.png",
            title="pitch chirp 0.05-3 Hz, 2 deg (pitch_chirp.yaml, 70 s): estimates over the "
                  "linear model's Bode"))
    return summary, paths
