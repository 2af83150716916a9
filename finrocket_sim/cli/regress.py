"""``finrocket-sim regress``: the scenario suite against the stored baselines.

    finrocket-sim regress [--baselines DIR] [--update] [--only CASE,...] [--scenarios DIR]
                          [--out DIR]

A check writes its output folder (default ``out/regress/<baselines>``, the baseline file's
folder name for a ``regress.json``, else its stem): ``summary.json`` with every metric
compared, its baseline, its value, its tolerance and whether it drifted, and its page; a
failed check writes it too. ``--update`` writes the baselines alone.

A missing or unreadable baseline is a `UserError` (exit 2); a drift is `CheckFailed` (1).
"""

from __future__ import annotations

import shlex
import time
from pathlib import Path

from finrocket_sim.cli.common import with_examples
from finrocket_sim.cli.progress import Progress
from finrocket_sim.core import jsonio
from finrocket_sim.core.errors import CheckFailed, UserError
from finrocket_sim.core.outputs import OutputFolder, default_out


def register(subparsers):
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
    sp.add_argument("--out", default=None,
                    help="output folder of the check: summary.json (every metric, its "
                         "baseline, value, tolerance, drifted or not) and report.html "
                         "(default: out/regress/<name of the baselines>)")
    return with_examples(
        sp,
        "finrocket-sim regress",
        "finrocket-sim regress --baselines baselines/regress.json --only lqr_pitch_step "
        "--out out/regress/lqr")


def run(args) -> int:
    # mujoco and scipy: the suite runs both backends
    from finrocket_sim.runs import regress as R

    path = R.baseline_file(args.baselines)
    if args.update and args.baselines is None and not R.in_checkout():
        raise UserError(f"--update would write into the installed package ({path}), whose "
                        f"baselines are the ones shipped with it; {R.OWN_BASELINES}")
    only = [s.strip() for s in args.only.split(",") if s.strip()] if args.only else None
    try:
        suite = R.suite_cases(only)
        cases = [R.case_name(s, c) for s, c in suite]
        baseline = None if args.update else R.load_baselines(path)
    except R.BaselineError as exc:
        raise UserError(str(exc)) from None
    if args.update and args.out is not None:
        raise UserError("--out is the folder of a check; --update writes the baselines "
                        "alone (leave out --out)")
    sdir = Path(args.scenarios) if args.scenarios else R.default_scenarios_dir()
    out = None if args.update else OutputFolder(
        args.out or default_out("regress", R.out_name(path)), "regress",
        inputs=[path, *(p for p in (sdir / f"{s}.yaml" for s, _ in suite) if p.is_file())],
        settings={"baselines": str(path), "only": only, "scenarios": args.scenarios})

    left = Progress("regress", unit="cases")

    def progress(case, seconds):
        print(f"  {case:<28} {seconds:6.2f} s")
        left.count(cases.index(case) + 1 if case in cases else 0, len(cases))

    if out is not None:
        with out:  # opened before the suite: a bad --out fails before any work
            now, timing, elapsed = _suite(R, args.scenarios, only, progress)
            drifts = R.compare_metrics(baseline, now, cases=cases)
            jsonio.write_json(out.file("summary.json"),
                              R.summary(path, baseline, now, drifts, cases, timing, elapsed))
        return _verdict(R, path, baseline, drifts, cases, elapsed, out,
                        _update_hint(R, args.baselines, path))
    now, _, elapsed = _suite(R, args.scenarios, only, progress)  # --update
    keep = None
    if only and path.is_file():
        try:
            keep = {k: v for k, v in R.load_baselines(path).items()
                    if k.split("/")[0] not in cases}
        except R.BaselineError as exc:  # never drop the other cases silently
            raise UserError(f"{exc}; --update --only would lose the other cases: fix "
                            "the file, or delete it and run --update without --only") from None
    R.write_baselines(path, now, merge_into=keep)
    print(f"regress: wrote {len(now)} metrics of {len(cases)} case(s) to {path} "
          f"({elapsed:.1f} s)")
    return 0


def _suite(reg, scenarios, only, progress):
    """(metrics now, seconds per case, seconds in all); ``reg``: runs.regress."""
    t0 = time.perf_counter()
    try:
        now, timing = reg.run_suite(scenarios, only=only, progress=progress)
    except reg.BaselineError as exc:
        raise UserError(str(exc)) from None
    return now, timing, time.perf_counter() - t0


def _update_hint(reg, baselines, path) -> str:
    """What to do after a drift that is intended: the --update that rewrites the file just
    checked; outside a checkout, where the shipped baselines are refused to --update, how
    to keep a file of one's own instead."""
    if baselines is None and not reg.in_checkout():
        return ("the baselines installed with the package stay as shipped (--update "
                f"refuses them); if the change is intended, {reg.OWN_BASELINES}")
    cmd = "finrocket-sim regress --update"
    if baselines is not None:  # else --update would rewrite the default file, not this one
        cmd += f" --baselines {shlex.quote(str(path))}"
    return f"if the change is intended, run `{cmd}`"


def _verdict(reg, path, baseline, drifts, cases, elapsed, out, hint) -> int:
    """The terminal's verdict of a check (its folder written): 0, or CheckFailed. Its
    figures are summary.json's, named by its keys (checked, drifted, elapsed_s)."""
    checked = sum(1 for k in baseline if k.split("/")[0] in cases)
    if drifts:
        print(reg.format_drifts(drifts))
        print(f"wrote {out.final / 'summary.json'}")
        raise CheckFailed(f"{len(drifts)} of {checked} metrics checked drifted from {path} "
                          f"(elapsed_s {elapsed:.1f}); {hint}")
    print(f"wrote {out.final / 'summary.json'}")
    print(f"regress: {checked} metrics checked, of {len(cases)} case(s), within tolerance "
          f"of {path} (elapsed_s {elapsed:.1f})")
    return 0
