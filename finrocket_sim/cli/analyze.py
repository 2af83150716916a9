"""``finrocket-sim analyze``: margins, step information and poles of the paper's linear
model next to the paper's numbers; step, Bode and Nyquist plots.

    finrocket-sim analyze [--preset paper] [--out out/analyze/<preset>] [--json]

Progress goes to stderr (`finrocket_sim.cli.progress`): the analyses and figures, counted
from the start.
"""

from __future__ import annotations

import math
from pathlib import Path

from finrocket_sim.cli.common import add_preset_option, with_examples
from finrocket_sim.cli.progress import Progress
from finrocket_sim.core import jsonio
from finrocket_sim.core.outputs import OutputFolder, default_out
from finrocket_sim.params import paper


def register(subparsers):
    sp = subparsers.add_parser(
        "analyze", help="margins, step responses, Bode and Nyquist plots",
        description="The paper's linear model of a preset: its open-loop margins per axis, "
                    "step responses, Bode and Nyquist plots, and the paper's published "
                    "figures beside them.")
    add_preset_option(sp)
    sp.add_argument("--out", default=None,
                    help="folder for the PNG plots (default out/analyze/<preset name>)")
    sp.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    return with_examples(
        sp,
        "finrocket-sim analyze --preset paper",
        "finrocket-sim analyze --json")


def _finite_or_none(x):
    return None if x is None or not math.isfinite(x) else float(x)


#: the analyses of `analyze_report`, in order (a command counts them for its progress)
ANALYSES = ("margins", "step_info", "poles")
#: the figures of `_plots`, after the analyses
FIGURES = ("step_responses.png", "bode.png", "nyquist.png")


def analyze_report(preset: str, done=None) -> dict:
    """Margins, step information and poles of the paper preset, as a JSON-ready dict;
    done: called with no argument after each of ANALYSES."""
    # numpy and scipy.linalg: the analysis needs them, building the parser does not
    from finrocket_sim.linear import analysis
    from finrocket_sim.linear.model import linear_model
    from finrocket_sim.params import load_preset

    done = done or (lambda: None)
    p = load_preset(preset)
    model = linear_model(p)
    mg = analysis.channel_margins(model)
    done()
    steps = analysis.step_information(model)
    done()
    poles = analysis.poles(model)
    done()
    roll_rate_10 = math.degrees(steps["roll"].dc_gain * math.radians(10.0))
    return {
        "preset": p.name,
        "air_speed_m_s": p.air.speed,
        "margins": {
            axis: {"gm_db": _finite_or_none(m.gm_db), "pm_deg": m.pm_deg,
                   "wc_rad_s": m.wc_rad_s, "dm_ms": m.dm_ms, "wpc_rad_s": m.wpc_rad_s,
                   "gain_crossovers_rad_s": list(m.crossovers_rad_s),
                   "pm_at_crossovers_deg": list(m.pms_deg)}
            for axis, m in mg.items()
        },
        "paper_margins": paper.MARGINS,
        "step_info": {axis: s.__dict__ for axis, s in steps.items()},
        "roll_rate_at_10deg_deg_s": roll_rate_10,
        "poles": {axis: [[z.real, z.imag] for z in v] for axis, v in poles.items()},
        "A": model.A.tolist(),
        "B": model.B.tolist(),
        "state_names": list(model.state_names),
        "input_names": list(model.input_names),
        "convention": ("pm_deg, wc_rad_s, dm_ms: inverted channel -G (the paper inverts the "
                       "input for its Bode analysis); gm_db: channel G as it is, phase "
                       "crossover searched including w = 0 (pitch/yaw: G(0) < 0)"),
    }


def _table_row(name, ours, theirs, unit):
    if ours is None and theirs is None:
        return f"  {name:<26} {'none':>12} {'none':>12} {'':>8} {unit}"
    if ours is None or theirs is None:
        return f"  {name:<26} {ours!s:>12} {theirs!s:>12} {'':>8} {unit}"
    dev = 100 * (ours - theirs) / theirs
    return f"  {name:<26} {ours:>12.4g} {theirs:>12.4g} {dev:>+7.2f}% {unit}"



def run(args) -> int:
    if args.json:  # the analyses alone take well under a second: no line unless slow
        bar = Progress("analyze", unit="analyses")
        try:
            report = analyze_report(args.preset, bar.counter(len(ANALYSES)))
        finally:
            bar.close()
        print(jsonio.dumps(report))
        return 0
    # the schema reads YAML: the preset's name names the default folder
    from finrocket_sim.params import load_preset

    out = OutputFolder(args.out or default_out("analyze", load_preset(args.preset).name),
                       "analyze", settings={"preset": args.preset})
    bar = Progress("analyze", unit="analyses and figures", says_start=True)
    with out:  # opened before the analysis: a bad --out fails before any work
        done = bar.counter(len(ANALYSES) + len(FIGURES))
        try:
            report = analyze_report(args.preset, done)
            figures = _plots(args.preset, out.path, done)
        finally:
            bar.close()
        _print_table(report)
        # the figures the table prints, as --json gives them, beside the plots
        paths = [jsonio.write_json(out.file("summary.json"), report), *figures]
    for path in paths:
        print(f"wrote {out.shown(path)}")
    return 0


def _print_table(report: dict) -> None:
    print(f"preset {report['preset']}: air speed {report['air_speed_m_s']:.4f} m/s")
    print(f"  {'quantity':<26} {'ours':>12} {'paper':>12} {'diff':>8}")
    for axis in ("pitch", "yaw", "roll"):
        ours, theirs = report["margins"][axis], paper.MARGINS[axis]
        print(f" {axis}")
        print(_table_row("phase margin pm_deg", ours["pm_deg"], theirs["pm_deg"], "deg"))
        print(_table_row("gain crossover wc_rad_s", ours["wc_rad_s"], theirs["wc_rad_s"], "rad/s"))
        print(_table_row("gain margin gm_db", ours["gm_db"], theirs["gm_db"], "dB"))
        print(_table_row("delay margin dm_ms", ours["dm_ms"], theirs["dm_ms"], "ms"))
    print(" checks")
    print(_table_row("roll rate at 10 deg", abs(report["roll_rate_at_10deg_deg_s"]),
                     paper.ROLL_RATE_AT_10DEG_DEG_S, "deg/s"))
    print(_table_row("pitch settling (2 %)", report["step_info"]["pitch"]["settling_time_s"],
                     paper.PITCH_SETTLING_S, "s"))
    print("  note: the paper's delay margins are about 0.7 % above PM/w_c of its own "
          "PM and w_c (docs/model.md)")


def _plots(preset: str, out: Path, done) -> list[Path]:
    """FIGURES into out, done called after each."""
    # matplotlib and python-control: plots only, not --json
    from finrocket_sim.linear.model import linear_model
    from finrocket_sim.params import load_preset
    from finrocket_sim.report import linear_plots as plots

    model = linear_model(load_preset(preset))
    paths = []
    for name, draw in zip(FIGURES, (plots.step_figure, plots.bode_figure,
                                    plots.nyquist_figure), strict=True):
        paths.append(draw(model, out / name))
        done()
    return paths
