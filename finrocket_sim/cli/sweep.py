"""The ``finrocket-sim sweep`` sub-command: a dispersion or sweep file, run at engine speed.

    finrocket-sim sweep FILE [--runs N] [--scheduler tcp://HOST:PORT] [--workers N]
                        [--threads N] [--out DIR] [--resume] [--json] [--no-plots]
    finrocket-sim sweep FILE [--runs N] --only I [--out DIR] [--json]

Writes ``DIR/results.csv`` (one row per run), ``DIR/summary.json`` (statistics per metric,
counts, wall time, rates), ``DIR/chunks/`` (one file per finished chunk, which ``--resume``
keeps) and plots. Progress with an estimate of the time left goes to stderr: a bar on a
terminal, a line every few seconds otherwise.

``--only I`` flies run I of the sweep alone (with the same ``--runs``: the draws are made
up front over all runs), its rig drawn exactly as in the sweep
(`finrocket_sim.runs.sweep.dispersed_scenario`, the same bits as in the sweep), into an
output folder of its own (default ``out/sweep/<name>-run<I>``): ``nonlinear.csv``, the
recorded attitude and rates in full precision (``trajectory.npy``, degrees), and
``summary.json`` (the run's figures, and the sweep's results row of run I); its page is a
run's.
"""

from __future__ import annotations

from pathlib import Path

from finrocket_sim.cli.common import ensure_out_dir, positive_int, with_examples
from finrocket_sim.cli.progress import Progress
from finrocket_sim.cli.report import write_report_page
from finrocket_sim.core import jsonio
from finrocket_sim.core.errors import UserError
from finrocket_sim.core.outputs import OutputFolder, read_manifest, writer_lock
from finrocket_sim.core.shipped import find_input

__all__ = ["register", "run"]


def register(subparsers):
    sp = subparsers.add_parser(
        "sweep", help="many uncertain rigs of one scenario (dispersion, sweep)",
        description="Run a sweep file (see sweeps/README.md) on the batch engine, or on a "
                    "Dask cluster; write one row per run and the statistics.")
    sp.add_argument("file", help="sweep YAML file")
    sp.add_argument("--runs", type=positive_int, default=None,
                    help="number of runs (default: the file's)")
    sp.add_argument("--scheduler", default=None, metavar="ADDR",
                    help="a running Dask scheduler, e.g. tcp://127.0.0.1:8786")
    sp.add_argument("--workers", type=positive_int, default=None,
                    help="start an embedded Dask LocalCluster of N worker processes "
                         "(default: no cluster; this process's batch engine on all cores)")
    sp.add_argument("--threads", type=positive_int, default=None,
                    help="CPUs of the local batch engine: chunks side by side (in worker "
                         "processes on Linux), one engine thread each (default: all CPUs)")
    sp.add_argument("--out", default=None, help="output folder (default: out/sweep/<name>)")
    sp.add_argument("--resume", action="store_true",
                    help="finish an interrupted sweep in --out, keeping its finished chunks")
    sp.add_argument("--json", action="store_true", help="print the summary as JSON")
    sp.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    sp.add_argument("--only", type=_run_index, default=None, metavar="I",
                    help="fly run I (0 .. runs-1) of the sweep alone, its rig drawn exactly "
                         "as in the sweep (give the sweep's --runs), into an output folder "
                         "of its own (default: out/sweep/<name>-run<I>)")
    return with_examples(
        sp,
        "finrocket-sim sweep sweeps/lqr_pitch_robustness.yaml --runs 64",
        "finrocket-sim sweep sweeps/paper_pitch_dispersion.yaml --out out/sweep/d "
        "--resume",
        "finrocket-sim sweep sweeps/lqr_pitch_robustness.yaml --runs 64 --only 7")


def _run_index(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = -1
    if value < 0:
        import argparse

        raise argparse.ArgumentTypeError(f"{text!r} is not a run index (0, 1, 2, ...)")
    return value


def check_sweep_folder(out: Path) -> None:
    """A sweep writes (and resumes) in place, so it takes an empty folder or one of its
    own (its ``manifest.json`` or ``chunks/``), never the user's files or another
    command's output (UserError before any work)."""
    other = read_manifest(out)
    if other is not None:
        raise UserError(f"--out {out} holds the output of `finrocket-sim "
                        f"{other.get('command')}`; choose another folder for `sweep`")
    names = {p.name for p in out.iterdir()}
    if names and not names & {"manifest.json", "chunks"}:
        raise UserError(f"--out {out} already holds files that no finrocket-sim sweep wrote "
                        "(no manifest.json or chunks/ there); choose a new or empty folder")


def run(args) -> int:
    # mujoco and scipy: only a sweep that runs needs them
    from finrocket_sim.runs.sweep import execute, load_sweep

    if args.scheduler is not None and args.workers is not None:
        raise UserError("--scheduler and --workers exclude each other: the cluster at "
                        "--scheduler has its own workers")
    if args.scheduler is not None and not args.scheduler.startswith(("tcp://", "tls://",
                                                                     "inproc://")):
        raise UserError(f"--scheduler {args.scheduler!r} is not a scheduler address; write "
                        "it as tcp://HOST:PORT")
    if args.only is not None and (args.resume or args.scheduler or args.workers):
        raise UserError("--only flies one run here: leave out --resume, --scheduler and "
                        "--workers")
    sweep = load_sweep(find_input(args.file, "sweeps"), runs=args.runs)
    scenario = sweep.scenario()
    if args.only is not None:
        return _one_run(args, sweep, scenario)
    out = Path(args.out) if args.out else Path("out") / "sweep" / sweep.name
    with writer_lock(out, "sweep"):  # a second sweep into the same folder is refused
        ensure_out_dir(out)
        check_sweep_folder(out)
        # a chunk takes seconds: the count of those done so far is shown at once
        progress = Progress("sweep", unit="runs", says_start=True)
        summary = execute(sweep, scenario, out, scheduler=args.scheduler,
                          workers=args.workers, nthread=args.threads or 0,
                          resume=args.resume, progress=progress.count)
        if not args.no_plots:
            # matplotlib: not with --no-plots
            from finrocket_sim.report.sweep_plots import sweep_figures

            summary["plots"] = [str(p) for p in sweep_figures(sweep, out)]
            jsonio.write_json(out / "summary.json", summary)
        # the sweep writes in place (for --resume), so its page is written here, last
        write_report_page(out, "sweep")
    if args.json:
        print(jsonio.dumps(summary, indent=2))
    else:
        print(f"sweep {sweep.name}: {summary['runs']} runs ({summary['diverged']} diverged) "
              f"in {summary['wall_s']:.1f} s on the {summary['where']}: "
              f"{summary['runs_per_s']:.2f} runs/s, {summary['steps_per_s']:.0f} steps/s")
        for name, s in summary["metrics"].items():
            if s is not None:
                print(f"  {name:<28} mean {s['mean']:.4g}  std {s['std']:.3g}  "
                      f"p5 {s['p5']:.4g}  p50 {s['p50']:.4g}  p95 {s['p95']:.4g}")
        t = summary.get("targets")
        if t:  # a closed-loop sweep: how many rigs met every target, and each target
            print(f"  targets: {t['met']} of {t['runs']} runs meet every target")
            for col, c in t["targets"].items():
                bound = f"|x| <= {c['limit']:g}" if c["absolute"] else f"<= {c['limit']:g}"
                print(f"    {col:<26} {bound:<12} met by {c['met']} of {t['runs']}")
        print(f"wrote {out / 'results.csv'} and {out / 'summary.json'}")
    return 0


def _one_run(args, sweep, scenario) -> int:
    """``--only I``: run I of the sweep flown alone (the rig `dispersed_scenario` draws),
    with the sweep's results row of run I (`run_chunk` of that one run)."""
    if args.only >= sweep.runs:
        raise UserError(f"--only {args.only}: the sweep {sweep.name} has {sweep.runs} runs "
                        f"(0 .. {sweep.runs - 1}); give the sweep's --runs")
    out = OutputFolder(args.out or Path("out") / "sweep" / f"{sweep.name}-run{args.only}",
                       "sweep --only", inputs=[sweep.source],
                       settings={"run": args.only, "runs": sweep.runs})
    import numpy as np

    from finrocket_sim.runs import runner
    from finrocket_sim.runs.sweep import RECORDED, dispersed_scenario, metric_columns, run_chunk

    one = dispersed_scenario(sweep, scenario, args.only)
    with out:
        bar = Progress(f"sweep run {args.only}")
        traj = runner.NonlinearBackend().run(one, progress=bar)
        bar.close()
        path = traj.write_csv(out.file("nonlinear.csv"))
        np.save(out.file("trajectory.npy"), np.column_stack([traj[c] for c in RECORDED]))
        chunk = run_chunk(sweep, scenario, np.array([args.only]))
        header = ["run", *(f"{c} [{v.si_unit}]" for v in sweep.variations for c in v.columns),
                  "diverged", *metric_columns(sweep)]
        values = [args.only, *map(float, chunk["samples"][0]), int(chunk["diverged"][0]),
                  *(None if np.isnan(x) else float(x) for x in chunk["metrics"][0])]
        summary = runner.summarize(one, {"nonlinear": traj})
        summary["sweep_run"] = {"sweep": sweep.name, "source": str(sweep.source),
                                "run": args.only, "runs": sweep.runs,
                                "results_row": dict(zip(header, values, strict=True))}
        jsonio.write_json(out.file("summary.json"), summary)
    if args.json:
        print(jsonio.dumps(summary, indent=2))
    else:
        print(f"sweep {sweep.name}: run {args.only} of {sweep.runs} alone -> "
              f"{out.shown(path)}")
        for name, value in summary["sweep_run"]["results_row"].items():
            print(f"  {name:<36} {value}")
        print(f"wrote {out.final / 'summary.json'}")
    return 0
