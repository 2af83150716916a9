"""The ``finrocket-sim sweep`` sub-command: a dispersion or sweep file, run at engine speed.

    finrocket-sim sweep FILE [--runs N] [--scheduler tcp://HOST:PORT] [--workers N]
                        [--threads N] [--out DIR] [--resume] [--json] [--no-plots]

Writes ``DIR/results.csv`` (one row per run), ``DIR/summary.json`` (statistics per metric,
counts, wall time, rates), ``DIR/chunks/`` (one file per finished chunk, which ``--resume``
keeps) and plots. Progress with an estimate of the time left goes to stderr: a bar on a
terminal, a line every few seconds otherwise.
"""

from __future__ import annotations

from pathlib import Path

from finrocket_sim.cli.common import ensure_out_dir, positive_int, with_examples
from finrocket_sim.cli.progress import Progress
from finrocket_sim.cli.report import write_report_page
from finrocket_sim.core import jsonio
from finrocket_sim.core.errors import UserError
from finrocket_sim.core.outputs import read_manifest, writer_lock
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
    return with_examples(
        sp,
        "finrocket-sim sweep sweeps/lqr_pitch_robustness.yaml --runs 64",
        "finrocket-sim sweep sweeps/paper_pitch_dispersion.yaml --out out/sweep/d "
        "--resume")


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
    sweep = load_sweep(find_input(args.file, "sweeps"), runs=args.runs)
    scenario = sweep.scenario()
    out = Path(args.out) if args.out else Path("out") / "sweep" / sweep.name
    with writer_lock(out, "sweep"):  # a second sweep into the same folder is refused
        ensure_out_dir(out)
        check_sweep_folder(out)
        progress = Progress("sweep", unit="runs")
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
