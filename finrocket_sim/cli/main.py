"""The `finrocket-sim` command line. Nothing imports this module.

Exit codes: 0 success, 1 a failed check (a regression, a diverged run, a rig fault),
2 a user mistake (bad preset, scenario or option), with a message and no traceback.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from finrocket_sim.cli.common import CheckFailed, UserError, ensure_out_dir
from finrocket_sim.core import jsonio
from finrocket_sim.params.schema import ParamError
from finrocket_sim.runs.scenario import ScenarioError


def _finite_or_none(x):
    return None if x is None or not math.isfinite(x) else float(x)


# --- params ----------------------------------------------------------------------------
def cmd_params(args) -> int:
    from finrocket_sim.params import describe, load_preset

    print(describe(load_preset(args.preset)))
    return 0


# --- analyze ---------------------------------------------------------------------------
def analyze_report(preset: str) -> dict:
    """Margins, step information and poles of the paper preset, as a JSON-ready dict."""
    from finrocket_sim.linear import analysis
    from finrocket_sim.linear.model import linear_model
    from finrocket_sim.params import load_preset, paper

    p = load_preset(preset)
    model = linear_model(p)
    mg = analysis.channel_margins(model)
    steps = analysis.step_information(model)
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
        "poles": {axis: [[z.real, z.imag] for z in v]
                  for axis, v in analysis.poles(model).items()},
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


def cmd_analyze(args) -> int:
    from finrocket_sim.params import paper

    report = analyze_report(args.preset)
    if not args.json:
        ensure_out_dir(args.out)
    if args.json:
        print(jsonio.dumps(report))
        return 0
    print(f"preset {report['preset']}: air speed {report['air_speed_m_s']:.4f} m/s")
    print(f"  {'quantity':<26} {'ours':>12} {'paper':>12} {'diff':>8}")
    for axis in ("pitch", "yaw", "roll"):
        ours, theirs = report["margins"][axis], paper.MARGINS[axis]
        print(f" {axis}")
        print(_table_row("phase margin", ours["pm_deg"], theirs["pm_deg"], "deg"))
        print(_table_row("gain crossover", ours["wc_rad_s"], theirs["wc_rad_s"], "rad/s"))
        print(_table_row("gain margin", ours["gm_db"], theirs["gm_db"], "dB"))
        print(_table_row("delay margin", ours["dm_ms"], theirs["dm_ms"], "ms"))
    print(" checks")
    print(_table_row("roll rate at 10 deg", abs(report["roll_rate_at_10deg_deg_s"]),
                     paper.ROLL_RATE_AT_10DEG_DEG_S, "deg/s"))
    print(_table_row("pitch settling (2 %)", report["step_info"]["pitch"]["settling_time_s"],
                     paper.PITCH_SETTLING_S, "s"))
    print("  note: the paper's delay margins are about 0.7 % above PM/w_c of its own "
          "PM and w_c (NOTES.md)")
    out = _analyze_plots(args.preset, Path(args.out))
    for path in out:
        print(f"wrote {path}")
    return 0


def _analyze_plots(preset: str, out: Path) -> list[Path]:
    from finrocket_sim.linear.model import linear_model
    from finrocket_sim.params import load_preset
    from finrocket_sim.report import linear_plots as plots

    model = linear_model(load_preset(preset))
    return [plots.step_figure(model, out / "step_responses.png"),
            plots.bode_figure(model, out / "bode.png"),
            plots.nyquist_figure(model, out / "nyquist.png")]


# --- linearize -------------------------------------------------------------------------
def cmd_linearize(args) -> int:
    from finrocket_sim.nonlinear.linearize import audit
    from finrocket_sim.params import load_preset, paper

    if not args.json:
        ensure_out_dir(args.out)
    report = audit(load_preset(args.preset), args.config, eps=args.eps, dt=args.dt)
    if args.json:
        print(jsonio.dumps(report))
        return 0
    print(f"finite-difference vs analytic linear model: preset {report['preset']}, "
          f"config {report['config']}")
    print(f"  B is taken with respect to the {report['input_meaning']}")
    if report["extra_states"]:
        print(f"  extra (servo) states: {', '.join(report['extra_states'])}")
    print(f"  max relative difference A: {report['max_rel_diff_A']:.3e}"
          + (f", B: {report['max_rel_diff_B']:.3e}" if report["max_rel_diff_B"] is not None
             else " (B: servo command vs fin angle, not comparable entry by entry)"))
    print(f"  largest FD value where the analytic entry is a structural zero: "
          f"{report['max_abs_structural_zero_A']:.2e}")
    gap = report["strip_gap"]
    print(f"  analytic side uses the plugin's {gap['n_strips']} strips; the closed forms "
          f"differ from it by up to {gap['max_rel_diff_A_closed_form']:.2e} (1/N^2)")
    print(f"  {'row':<9} {'col':<9} {'FD':>13} {'analytic':>13} {'rel diff':>10}  term")
    for e in report["entries_A"] + report["entries_B"]:
        if e["term"] == "kinematic":
            continue
        print(f"  {e['row']:<9} {e['col']:<9} {e['fd']:>13.6g} {e['analytic']:>13.6g} "
              f"{e['rel_diff']:>10.2e}  {e['term']}")
    print("  margins (PM deg @ rad/s, DM ms, GM dB):   FD   |   analytic   |   paper")
    for axis, m in report["margins"].items():
        fd, an, pp = m["fd"], m["analytic"], paper.MARGINS[axis]
        print(f"   {axis:<5}  {_mstr(fd)}  |  {_mstr(an)}  |  PM {pp['pm_deg']} @ "
              f"{pp['wc_rad_s']}, DM {pp['dm_ms']}, GM {pp['gm_db']}")
    print("  attitude modes (FD): eigenvalue, wn, zeta, dominant states")
    for mode in report["modes_fd"]:
        lam = complex(*mode["eigenvalue"])
        zeta = "-" if mode["zeta"] is None else f"{mode['zeta']:.4f}"
        print(f"     {lam.real:+.4f}{lam.imag:+.4f}j  wn {mode['wn_rad_s']:.4g} rad/s  "
              f"zeta {zeta}  {', '.join(mode['shape'])}")
    if "discrete" in report:
        print(f"  discrete model (ZOH, dt = {report['discrete']['dt_s']} s) in --json as "
              "discrete.Ad_fd, discrete.Bd_fd")
    for e in report.get("effects", []):
        print(f"  effect: {e['effect']}")
        for en in e["entries"]:
            print(f"     A[{en['row']}, {en['col']}]: {en['without']:.6g} -> {en['with']:.6g} "
                  f"({en['change']:+.3g})")
        for axis, mm in e.get("margins", {}).items():
            print(f"     {axis}: PM {mm['pm_deg_fin_angle_input']:.2f} deg with the fin angle as "
                  f"input -> {mm['pm_deg_with_servo']:.2f} deg through the servo")
    for c in report["conventions"]:
        print(f"  - {c}")
    out = Path(args.out)
    from finrocket_sim.report.linearize_plots import bode_overlay

    print(f"wrote {bode_overlay(report, out / f'bode_overlay_{args.config}.png')}")
    return 0


def _mstr(m: dict) -> str:
    gm = "none" if m["gm_db"] is None else f"{m['gm_db']:.3f}"
    return f"PM {m['pm_deg']:.2f} @ {m['wc_rad_s']:.3f}, DM {m['dm_ms']:.1f}, GM {gm}"


# --- bench -----------------------------------------------------------------------------
def cmd_bench(args) -> int:
    from finrocket_sim.nonlinear.bench import run_bench
    from finrocket_sim.params import load_preset

    res = run_bench(load_preset(args.preset), args.config, nstep=args.nstep, nsim=args.nsim,
                    nthread=args.nthread)
    if args.json:
        print(json.dumps(res))
    else:
        for k, v in res.items():
            print(f"  {k:<28} {v:.4g}" if isinstance(v, float) else f"  {k:<28} {v}")
    return 0


# --- entry point -----------------------------------------------------------------------
def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="finrocket-sim",
        description="Cross-check simulator for a four-fin rocket on a 3-axis gimbal.")
    sub = ap.add_subparsers(dest="command", required=True)

    sp = sub.add_parser("params", help="print the resolved parameters with units")
    sp.add_argument("--preset", default="paper", help="preset name or .yaml path")
    sp.set_defaults(func=cmd_params)

    sp = sub.add_parser("analyze", help="margins, step responses, Bode and Nyquist plots")
    sp.add_argument("--preset", default="paper")
    sp.add_argument("--out", default="out/analyze", help="folder for the PNG plots")
    sp.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    sp.set_defaults(func=cmd_analyze)

    sp = sub.add_parser("linearize", help="finite-difference A, B of the MuJoCo rig, audited "
                                          "against the analytic model")
    sp.add_argument("--preset", default="paper")
    sp.add_argument("--config", default="ideal", choices=("ideal", "rig"))
    sp.add_argument("--eps", type=float, default=1e-6, help="finite-difference step [rad, rad/s]")
    sp.add_argument("--dt", type=float, default=None,
                    help="also give the zero-order-hold discrete model for this sample time [s]")
    sp.add_argument("--out", default="out/linearize", help="folder for the Bode overlay")
    sp.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    sp.set_defaults(func=cmd_linearize)

    sp = sub.add_parser("bench", help="step rates: bare engine, aerodynamics, batch")
    sp.add_argument("--preset", default="paper")
    sp.add_argument("--config", default="ideal", choices=("ideal", "rig"))
    sp.add_argument("--nstep", type=int, default=20000)
    sp.add_argument("--nsim", type=int, default=64)
    sp.add_argument("--nthread", type=int, default=None)
    sp.add_argument("--json", action="store_true")
    sp.set_defaults(func=cmd_bench)

    for register in _extra_commands():
        register(sub)
    return ap


def _extra_commands():
    """Sub-command registrars of the other modules (added as they land)."""
    from finrocket_sim.cli import report as report_cli
    from finrocket_sim.cli import rig as rig_cli
    from finrocket_sim.cli import run as run_cli

    return [run_cli.register, rig_cli.register, report_cli.register]


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (ParamError, ScenarioError, UserError) as exc:
        print(f"finrocket-sim: error: {exc}", file=sys.stderr)
        return 2
    except CheckFailed as exc:
        print(f"finrocket-sim: check failed: {exc}", file=sys.stderr)
        return 1
    except OSError as exc:  # an output path the user chose cannot be written
        where = f" {exc.filename}" if exc.filename else ""
        print(f"finrocket-sim: error: cannot write{where}: {exc.strerror or exc}; choose a "
              "writable --out folder (or file) that is not an existing file", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("finrocket-sim: interrupted", file=sys.stderr)
        return 130

