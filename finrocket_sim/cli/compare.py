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
(`finrocket_sim.core.outputs`). The terminal shows the figures of table.json
(paper_table.json) under its keys, rounded as table.md rounds them; --paper reports its
progress on stderr, its runs and figures counted from the start
(`finrocket_sim.cli.progress`).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

from finrocket_sim.cli.common import AIR_SPEED_M_S, choice_list, in_range, with_examples
from finrocket_sim.cli.progress import Progress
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


#: Table 1's figures down a model's block: words as table.md says them, then the key
#: table.json holds the figure under (the terminal names each figure as the file does)
_QUANTITIES = (("model peak", "Yhat_p"), ("reference peak", "Y_p"),
               ("model steady state", "Yhat_s"), ("reference steady state", "Y_s"),
               ("peak error", "e_p"), ("RMS error", "e_m"), ("fit, mean", "fit_mean_pct"),
               ("fit, low", "fit_low_pct"), ("NRMSE fit", "nrmse_fit_pct"))
#: the paper's published figures of an axis (paper_table.json's "measured")
_MEASURED = (("peak", "Y_p"), ("peak error", "e_p"), ("RMS error", "e_m"),
             ("fit, mean", "fit_mean_pct"), ("fit, low", "fit_low_pct"))
#: our models' figures of the paper's experiment (its "models")
_PAPER_MODEL = (("peak", "Yhat_p"), ("steady state", "Yhat_s"),
                ("peak-only score", "peak_score_pct"))
_DEFINED = ("e = Yhat - Y{ref}; e_p = max|e|; e_m = RMS(e); fit_low_pct = 100 (1 - e_p/|Y_p|); "
            "fit_mean_pct = 100 (1 - e_m/|Y_s|); nrmse_fit_pct = 100 (1 - ||Y - Yhat|| / "
            "||Y - mean Y||)")


def _figure(x, key: str) -> str:
    """A figure rounded as table.md rounds it (`finrocket_sim.io.tables`), so that the
    terminal and the file agree: fits [%] to 0.1, the rest to 4 significant digits."""
    if x is None:
        return "-"
    if key.endswith("_pct"):
        return f"{round(x, 1) + 0.0:.1f}"  # no "-0.0"
    return f"{x:.4g}"


def _block(lines: list[str], heads: list[str], rows: list[tuple[str, list[str]]]) -> None:
    """A block of the terminal table: its axes across, then a row per figure."""
    w = 30  # the longest name (peak-only score peak_score_pct): every block lines up
    cols = [max(len(h), 10) for h in heads]
    for name, cells in [("quantity", heads), *rows]:
        lines.append(f"  {name:<{w}}" + "".join(f"  {x:>{c}}" for x, c in
                                                zip(cells, cols, strict=True)))


def _heads(axes: dict) -> list[str]:
    return [f"{a} ({axes[a]['signal']}, {axes[a]['unit']})" for a in axes]


def comparison_text(table: dict) -> str:
    """The terminal's Table 1: table.json's figures under its keys, one block per model
    (quantities down, axes across), rounded as table.md rounds them."""
    axes, ref, g = table["axes"], table["reference"], table["grid"]
    lines = [table["title"],
             f"reference {ref['label']} ({ref['kind']}, {ref['source']})"
             + (": synthetic, simulator output, not a measurement" if ref["synthetic"] else ""),
             f"grid: the reference's samples, n_samples {g['n_samples']}, t_start_s "
             f"{g['t_start_s']:.6g}, t_end_s {g['t_end_s']:.6g}"]
    for m in table["models"]:
        lab = m["label"]
        lines.append(f"model {lab} ({m['kind']}, {m['source']})")
        _block(lines, _heads(axes), [
            (f"{words} {key}", [_figure(axes[a]["models"][lab][key], key) for a in axes])
            for words, key in _QUANTITIES])
    notes = [*table.get("notes", []), *(n for a in axes.values() for n in a.get("notes", []))]
    lines += [f"note: {n}" for n in notes]
    lines.append(_DEFINED.format(ref=""))
    return "\n".join(lines)


def paper_table_text(t: dict) -> str:
    """The terminal's paper table (paper_table.json's figures under its keys): the
    paper's published figures and our models' of its experiment, then Table 1 against
    the rig simulator, rounded as paper_table.md rounds them."""
    ex = t["experiment"]["axes"]
    lines = [f"{t['title']} (preset {t['preset']})",
             "experiment: the paper's published figures and our models' runs of its "
             "Eq. (47) inputs"]
    _block(lines, _heads(ex), [
        ("input_deg", [",".join(f"{x:g}" for x in ex[a]["input_deg"]) for a in ex]),
        ("duration_s", [f"{ex[a]['duration_s']:g}" for a in ex])])
    lines.append("measured: the paper's, of its rig (e_p, e_m and the fits: its own model "
                 "against it)")
    _block(lines, _heads(ex), [(f"{words} {key}", [_figure(ex[a]["measured"][key], key)
                                                   for a in ex]) for words, key in _MEASURED])
    for m in next(iter(ex.values()))["models"]:  # the models in the order they ran
        lines.append(f"model {m}")
        _block(lines, _heads(ex), [(f"{words} {key}", [_figure(ex[a]["models"][m][key], key)
                                                       for a in ex])
                                   for words, key in _PAPER_MODEL])
    sim = t["vs_rig_simulator"]
    lines.append(f"vs_rig_simulator: {sim['title']}; reference {sim['reference']}")
    for m in next(iter(sim["axes"].values()))["models"]:  # every model but the reference
        lines.append(f"model {m}")
        _block(lines, _heads(sim["axes"]), [
            (f"{words} {key}", [_figure(sim["axes"][a]["models"][m][key], key)
                                for a in sim["axes"]]) for words, key in _QUANTITIES])
    lines += [f"note: {n}" for n in t["notes"]]
    lines.append(_DEFINED.format(ref=f" with Y = {sim['reference']}"))
    return "\n".join(lines)


def write_comparison(comp, out: Path, *, plots: bool = True) -> list[Path]:
    """Write a comparison's table (md, csv, json) and Fig. 7 plots; print the table."""
    # scipy (alignment, frequency response): not needed to build the parser
    from finrocket_sim.io.tables import write_table

    paths = write_table(comp.table, out)
    print(comparison_text(comp.table))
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


def _fr_figures(s: dict) -> str:
    """A chirp estimate's figures against the analytic Bode, named as the JSON names them."""
    return (f"max_abs_mag_diff_db {s['max_abs_mag_diff_db']:.2f}, max_abs_phase_diff_deg "
            f"{s['max_abs_phase_diff_deg']:.1f} over w_min_rad_s {s['w_min_rad_s']:.3g} to "
            f"w_max_rad_s {s['w_max_rad_s']:.3g}")


def _write_bode(args, comp, bode: dict, out: Path) -> list[Path]:
    paths = []
    report = {}
    for axis, (ana, ests, summary) in bode.items():
        report[axis] = summary
        for lab, s in summary["estimates"].items():
            print(f"{axis} frequency response {lab}: {_fr_figures(s)} vs {ana.label}")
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
    from finrocket_sim.io.tables import write_paper_table
    from finrocket_sim.runs.paper_runs import PAPER_RUNS, paper_runs

    stem = Path(args.preset).stem
    name = "paper_table" if args.preset == "paper" else f"paper_table-{stem}"
    folder = OutputFolder(args.out or default_out("compare", name), "compare --paper",
                          settings={"preset": args.preset})
    t0 = time.perf_counter()
    # the units of its work, of about a second each: the paper's runs, the pitch chirp's
    # (when its file is there) and the figures (the chirp's Bode, Fig. 7 per axis)
    chirp = _chirp_path().is_file()
    figures = 0 if args.no_plots else chirp + len(AXES)
    bar = Progress("compare --paper", unit="runs and figures" if figures else "runs",
                   says_start=True)
    with folder:  # opened before the runs: a bad --out fails before any work
        out = folder.path
        done = bar.counter(PAPER_RUNS + len(_CHIRP_RUNS) * chirp + figures)
        try:
            runs = paper_runs(args.preset, progress=done)
            table = paper_table(runs, preset=args.preset)
            fr = _paper_chirp(args.preset, out, plots=not args.no_plots, done=done)
            fig7 = []
            if not args.no_plots:
                # matplotlib: not with --no-plots
                from finrocket_sim.report.compare_plots import fig7_figure

                for axis in AXES:
                    comp = paper_comparison(runs, axis)
                    fig7.append(fig7_figure(comp, axis, out / f"paper_table_fig7_{axis}.png"))
                    done()
        finally:
            bar.close()
        if fr is not None:
            table["frequency_response"] = fr[0]
        paths = write_paper_table(table, out)
        print(paper_table_text(table))
        if fr is not None:
            for lab, s in fr[0]["estimates"].items():
                print(f"pitch chirp {lab}: {_fr_figures(s)} against the analytic Bode")
            paths += fr[1]
        paths += fig7
    for p in paths:
        print(f"wrote {folder.shown(p)}")
    print(f"({time.perf_counter() - t0:.1f} s)")
    return 0


#: the pitch chirp's runs in `_paper_chirp`: label, the scenario's config, backend
_CHIRP_RUNS = (("linear (simulated)", "ideal", "linear"),
               ("nonlinear-ideal", "ideal", "nonlinear"),
               ("nonlinear-rig", "rig", "nonlinear"))



def _chirp_path() -> Path:
    # the regression suite's scenarios folder: where the shipped scenarios are
    from finrocket_sim.runs.regress import default_scenarios_dir

    return default_scenarios_dir() / "pitch_chirp.yaml"


def _paper_chirp(preset: str, out: Path, *, plots: bool, done=None):
    """Pitch chirp (scenarios/pitch_chirp.yaml) on every model, over the analytic Bode;
    done: called with no argument after each run and the figure."""
    # scipy (frequency response), mujoco (the chirp runs on the nonlinear backend)
    from finrocket_sim.compare.freqresp import frequency_response_report
    from finrocket_sim.runs.runner import run_scenario
    from finrocket_sim.runs.scenario import load_scenario

    path = _chirp_path()
    if not path.is_file():
        print(f"note: {path} not found: no chirp frequency response", file=sys.stderr)
        return None
    done = done or (lambda: None)
    # the file runs 70 s: 9 s after the chirp ends for the pitch mode (decay time ~3.6 s)
    # to ring down, which the whole-record estimate assumes
    scenarios = {config: load_scenario(path, overrides={"preset": preset, "config": config})
                 for config in ("ideal", "rig")}
    trajs = {}
    for label, config, backend in _CHIRP_RUNS:
        trajs[label] = run_scenario(scenarios[config], backend)
        done()
    ideal = scenarios["ideal"]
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
        done()
    return summary, paths
