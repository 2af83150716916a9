"""``finrocket-sim regress``: the scenario suite against the stored baselines.

    finrocket-sim regress [--baselines DIR] [--update] [--only CASE,...] [--scenarios DIR]

A missing or unreadable baseline is a `UserError` (exit 2); a drift is `CheckFailed` (1).
"""

from __future__ import annotations

import time

from finrocket_sim.cli.common import with_examples
from finrocket_sim.cli.progress import Progress
from finrocket_sim.core.errors import CheckFailed, UserError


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
    return with_examples(
        sp,
        "finrocket-sim regress",
        "finrocket-sim regress --baselines baselines/regress.json --only lqr_pitch_step")


def run(args) -> int:
    # mujoco and scipy: the suite runs both backends
    from finrocket_sim.runs import regress as R

    path = R.baseline_file(args.baselines)
    if args.update and args.baselines is None and not R.in_checkout():
        raise UserError(f"--update would write into the installed package ({path}), whose "
                        f"baselines are the ones shipped with it; {R.OWN_BASELINES}")
    only = [s.strip() for s in args.only.split(",") if s.strip()] if args.only else None
    try:
        cases = [R.case_name(s, c) for s, c in R.suite_cases(only)]
        baseline = None if args.update else R.load_baselines(path)
    except R.BaselineError as exc:
        raise UserError(str(exc)) from None

    left = Progress("regress", unit="cases")

    def progress(case, seconds):
        print(f"  {case:<28} {seconds:6.2f} s")
        left.count(cases.index(case) + 1 if case in cases else 0, len(cases))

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
