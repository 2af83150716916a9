"""The ``finrocket-sim identify`` sub-command: rig parameters from rig logs.

    finrocket-sim identify LOG [LOG ...] --params KEY[,KEY...] [--preset P] [--config rig]
                           [--weights noise|range] [--bounds KEY=LO:HI ...] [--window T0,T1]
                           [--out DIR] [--json] [--no-plots]
    finrocket-sim identify --paper [--preset P] [--out DIR] [--json]

With logs: output-error identification of the named parameters (`finrocket_sim.ident`);
writes DIR/identify.json, DIR/identified.yaml (the preset with the estimates, ``source:
identified``), DIR/overlay_<log>.png and DIR/correlation.png, and prints the estimates
with their 95 % intervals (and the effective samples and the white-residual half-width
beside them, the figures of identify.json's ``uncertainty``), the correlation warnings
and the fits before and after. ``--window T0,T1`` fits only the rows of each log with T0 <=
t_s <= T1 (seconds of its own times; at most 600 s, `finrocket_sim.ident.logdata.MAX_SPAN_S`),
read from a log of any size without holding the rest (`finrocket_sim.io.riglog.read_rig_log`).
The fit reports its evaluations of the model on stderr as it goes (`finrocket_sim.cli.progress`).

With ``--paper``: the best `rig` parameter set for the paper's published observations
(`finrocket_sim.ident.consistency`); writes DIR/paper_consistency.json and prints the
consistency table.

Exit codes: 0 done; 2 a user mistake (unknown key, unreadable log, bad bounds, a window
outside a log).
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

from finrocket_sim.cli.common import UserError, with_examples
from finrocket_sim.core.outputs import OutputFolder, default_out

__all__ = ["register", "run"]


def register(subparsers) -> None:
    """Add the ``identify`` sub-command."""
    sp = subparsers.add_parser(
        "identify", help="identify rig parameters from rig logs (or the paper's numbers)",
        description="Fit named preset parameters (fins.lift_slope, gimbal.roll.coulomb, "
                    "scale.drag, ...) to rig logs by simulating the nonlinear model over "
                    "each log's commands; estimates with 95 % intervals, correlations, "
                    "fits before and after, and the identified preset.")
    sp.add_argument("logs", nargs="*", metavar="LOG", help="rig log files")
    sp.add_argument("--params", default=None,
                    help="comma-separated key paths to identify (preset keys or "
                         "scale.fin_lift, scale.body_lift, scale.drag)")
    sp.add_argument("--preset", default="paper", help="preset name or .yaml path to start from")
    sp.add_argument("--config", choices=("ideal", "rig"), default="rig",
                    help="nonlinear configuration of the model (default rig)")
    sp.add_argument("--weights", choices=("noise", "range"), default="noise",
                    help="residual weights: 1/IMU noise (default) or 1/signal range")
    sp.add_argument("--bounds", action="append", default=[], metavar="KEY=LO:HI",
                    help="bounds of one parameter in SI units (repeatable)")
    sp.add_argument("--window", default=None, metavar="T0,T1",
                    help="fit only each log's rows from T0 to T1 s of its own times (a "
                         "stretch of a long log; at most 600 s)")
    sp.add_argument("--paper", action="store_true",
                    help="fit the assumed rig parameters to the paper's observations")
    sp.add_argument("--out", default=None, help="output folder (default out/identify)")
    sp.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    sp.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    return with_examples(
        sp,
        "finrocket-sim identify --paper",
        "finrocket-sim identify logs/yaw.csv --params "
        "fins.lift_slope,gimbal.roll.coulomb",
        "finrocket-sim identify logs/tunnel_day.csv --params fins.lift_slope "
        "--window 1200,1220")


def _bounds(items: list[str]) -> dict[str, tuple[float, float]]:
    out = {}
    for item in items:
        key, eq, rng = item.partition("=")
        lo, colon, hi = rng.partition(":")
        try:
            pair = (float(lo), float(hi))
        except ValueError:
            pair = None
        if not eq or not colon or pair is None or not all(map(math.isfinite, pair)):
            raise UserError(f"--bounds {item!r}: write KEY=LOW:HIGH in SI units, e.g. "
                            "gimbal.roll.coulomb=0.05:0.3")
        out[key.strip()] = pair
    return out


def _window(text: str | None) -> tuple[float, float] | None:
    """--window T0,T1 as (t0, t1) [s]; UserError unless two finite numbers, t0 < t1, at
    most identification's span apart (whether it lies within a log: `load_log`)."""
    from finrocket_sim.ident.logdata import MAX_SPAN_S

    if text is None:
        return None
    fix = "write T0,T1 in seconds of the log's t_s column, T0 before T1, e.g. 120,140"
    parts = text.split(",")
    try:
        t0, t1 = (float(p) for p in parts)
    except ValueError:
        raise UserError(f"--window {text!r}: {fix}") from None
    if not (math.isfinite(t0) and math.isfinite(t1)) or t0 >= t1:
        raise UserError(f"--window {text!r}: {fix}")
    if t1 - t0 > MAX_SPAN_S:
        raise UserError(f"--window {text!r}: spans {t1 - t0:.6g} s; identification takes at "
                        f"most {MAX_SPAN_S:g} s a log (each evaluation of the fit simulates "
                        f"all of it): give T1 - T0 of at most {MAX_SPAN_S:g} s")
    return t0, t1


def run(args) -> int:
    """Run the sub-command; UserError for a mistake in the input."""
    from finrocket_sim.core import jsonio
    from finrocket_sim.params import load_preset

    out_dir = Path(args.out) if args.out else default_out("identify", "paper" if args.paper
                                                          else "logs")
    # the output folder, checked before the fit
    out = OutputFolder(out_dir, "identify", inputs=list(args.logs or []),
                       settings={"params": args.params, "preset": args.preset,
                                 "paper": args.paper, "window": args.window})
    if args.paper:
        if args.logs or args.params or args.window:
            raise UserError("identify --paper fits the paper's observations: give no LOG, "
                            "--params or --window with it")
        return _run_paper(args, out)
    if not args.logs:
        raise UserError("identify needs at least one rig log (or --paper)")
    if not args.params:
        raise UserError("identify needs --params KEY[,KEY...] (e.g. fins.lift_slope)")
    from finrocket_sim.ident import (
        identify,
        load_log,
        resolve_parameters,
        write_identified_preset,
    )

    params = load_preset(args.preset)
    keys = [k.strip() for k in args.params.split(",") if k.strip()]
    free = resolve_parameters(keys, params, _bounds(args.bounds))
    window = _window(args.window)
    logs = [load_log(p, window) for p in args.logs]
    if "air.speed" in keys:
        speeds = {round(log.air_speed, 6) for log in logs}
        if len(speeds) > 1:
            raise UserError("air.speed is identified as one speed, but the logs were taken "
                            f"at {', '.join(map(str, sorted(speeds)))} m/s; identify them "
                            "apart")
    result = identify(logs, free, params, config=args.config, weights=args.weights,
                      evaluated=_fit_progress(keys, logs))
    report = result.to_dict()
    report["preset"] = params.source
    if window is not None:
        report["window_s"] = list(window)
    with out:
        paths = [jsonio.write_json(out.file("identify.json"), report)]
        paths.append(write_identified_preset(params.source, result, out.file("identified.yaml"),
                                             name=f"{params.name}_identified"))
        if not args.no_plots:
            from finrocket_sim.report.ident_plots import correlation_figure, overlay_figure

            for lf in result.logs:
                paths.append(overlay_figure(lf, out.file(f"overlay_{lf.log.name}.png")))
            paths.append(correlation_figure(result.keys, result.correlation,
                                            out.file("correlation.png")))
    if args.json:
        print(jsonio.dumps(report))
        return 0
    print(format_result(result))
    for p in paths:
        print(f"wrote {out.shown(p)}")
    return 0


def format_result(result) -> str:
    """The estimates, warnings, costs and fits as text, each figure under its name in
    identify.json (an estimate's keys; "uncertainty"; the costs; each log's fits)."""
    lines = [f"{'parameter':<24} {'initial':>12} {'value':>12} {'ci95_half_width':>16} "
             f"{'white_ci95_half_width':>22} {'effective_samples':>18} unit"]
    for e in result.estimates:
        lines.append(f"{e.key:<24} {e.initial:>12.6g} {e.value:>12.6g} {e.ci95:>16.3g} "
                     f"{e.white_ci95:>22.3g} {e.effective_samples:>18.0f} {e.unit}")
    lags = ", ".join(f"{lf.log.name} {lf.bandwidth}" for lf in result.logs
                     if lf.bandwidth is not None)
    lines.append(f"uncertainty: method {result.intervals}, samples {result.samples}"
                 + (f" (bandwidth_rows per log: {lags})" if lags else "")
                 + "; the interval adds each log's start from its first rows, "
                   "white_ci95_half_width is the independent-residual formula alone")
    lines.append(f"cost_before {result.cost_before:.6g} -> cost_after {result.cost_after:.6g}"
                 f" (s2 {result.s2:.3g}, nfev {result.nfev} batch evaluations)")
    for lf in result.logs:
        fits = [f"{a} {lf.fit_before[a]:.1f} -> {lf.fit_after[a]:.1f}"
                for a in lf.fit_before if lf.fit_before[a] is not None]
        lines.append(f"{lf.log.name}: NRMSE fit_before -> fit_after [%] "
                     + (", ".join(fits) or "(no axis excited)"))
    lines += [f"warning: {w}" for w in result.warnings]
    return "\n".join(lines)


def _fit_progress(keys: list[str], logs) -> object:
    """The fit's callback: what it fits and the most evaluations of the model it takes as
    it starts, then its evaluations done out of those, with the time left (which assumes
    all: a fit mostly converges in fewer)."""
    from finrocket_sim.cli.progress import Progress

    bar = Progress("identify", unit="evaluations")

    def evaluated(done: int, most: int) -> None:
        if done == 0:
            bar.stage(f"fitting {', '.join(keys)} to {sum(map(len, logs))} rows of "
                      f"{len(logs)} log(s): at most {most} evaluations of the model (the "
                      "time left assumes all)")
        elif done >= most:
            bar(1.0)
            bar.close()
        else:
            bar.count(done, most)

    return evaluated


def _paper_progress() -> dict:
    """The study's callbacks: each stage named as it starts (with the time so far), and
    within a fit its evaluations of the rigs out of the most it takes, with the time left."""
    import time

    from finrocket_sim.cli.progress import Progress, duration_text
    from finrocket_sim.ident.consistency import FIT_EVALUATIONS, STAGES

    t0 = time.monotonic()
    stages = Progress("identify --paper")
    state = {"bar": stages}

    def stage(i: int, name: str) -> None:
        state["bar"].close()
        fit = i < 2  # the two fits report their evaluations
        stages.stage(f"stage {i + 1} of {len(STAGES)}: {name}"
                     + (f" (at most {FIT_EVALUATIONS} evaluations of the rigs; the time left "
                        "assumes all)"
                        if fit else "")
                     + f", {duration_text(time.monotonic() - t0)} so far")
        state["bar"] = Progress(f"identify --paper: {name}", unit="evaluations",
                                first_s=0.0) if fit else stages

    def evaluated(done: int, most: int) -> None:
        state["bar"].count(done, most)

    return {"stage": stage, "evaluated": evaluated}


def _run_paper(args, out) -> int:
    from finrocket_sim.core import jsonio
    from finrocket_sim.ident import consistency
    from finrocket_sim.params import load_preset

    params = load_preset(args.preset)
    report = consistency.paper_consistency(params, **_paper_progress())
    with out:
        path = jsonio.write_json(out.file("paper_consistency.json"), report)
    if args.json:
        print(jsonio.dumps(report))
        return 0
    print(consistency.format_report(report))
    print(f"wrote {out.shown(path)}", file=sys.stdout)
    return 0
