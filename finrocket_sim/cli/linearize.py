"""``finrocket-sim linearize``: finite-difference A, B of the MuJoCo rig, audited entry by
entry against the analytic linear model, with margins, modes and a Bode overlay.

    finrocket-sim linearize [--preset paper] [--config ideal|rig] [--eps E] [--dt S]
                            [--euler PHI,THETA,PSI] [--rates PHID,THETAD,PSID]
                            [--command D1,D2,D3,D4 | --trim-roll-rate R]
                            [--out out/linearize/<preset>-<config>] [--json]

The operating point is given in degrees and deg/s at this edge; ``--trim-roll-rate``
solves for the common fin command that holds that roll rate (and sets it as the rate).
The folder holds the audit as summary.json (what ``--json`` prints) and the Bode overlay.
"""

from __future__ import annotations

import argparse
import math

from finrocket_sim.cli.common import (
    add_config_option,
    add_preset_option,
    in_range,
    with_examples,
)
from finrocket_sim.core import jsonio
from finrocket_sim.core.errors import UserError
from finrocket_sim.core.outputs import OutputFolder, default_out
from finrocket_sim.params import paper


def register(subparsers):
    sp = subparsers.add_parser(
        "linearize", help="finite-difference A, B of the MuJoCo rig, audited against the "
                          "analytic model",
        description="Central differences of the MuJoCo rig's accelerations about an "
                    "operating point give continuous-time A and B; each entry is audited "
                    "against the paper's analytic model.")
    add_preset_option(sp)
    add_config_option(sp, "ideal")
    # below 1e-10 round-off swamps the difference; above 1e-2 it is no longer local
    sp.add_argument("--eps", type=in_range(1e-10, 1e-2, unit="rad, rad/s"), default=1e-6,
                    help="finite-difference step [rad, rad/s] (1e-10 to 0.01, default 1e-6)")
    sp.add_argument("--dt", type=in_range(0, 10, lo_open=True, unit="s"), default=None,
                    help="also give the zero-order-hold discrete model for this sample time "
                         "[s] (> 0 and <= 10)")
    sp.add_argument("--euler", type=_degrees(3, 180.0), default=None, metavar="PHI,THETA,PSI",
                    help="operating point: gimbal angles [deg], each within +-180")
    sp.add_argument("--rates", type=_degrees(3, 5000.0), default=None, metavar="PHID,THETAD,PSID",
                    help="operating point: Euler rates [deg/s], each within +-5000")
    sp.add_argument("--command", type=_degrees(4, 90.0), default=None, metavar="D1,D2,D3,D4",
                    help="operating point: fin commands [deg], each within +-90")
    sp.add_argument("--trim-roll-rate", type=in_range(-5000, 5000, unit="deg/s"),
                    default=None, metavar="R",
                    help="trim: the common fin command that holds roll rate R [deg/s] "
                         "(replaces --command and the roll entry of --rates)")
    sp.add_argument("--out", default=None, help="folder for summary.json and the Bode "
                    "overlay (default out/linearize/<preset name>-<config>)")
    sp.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    return with_examples(
        sp,
        "finrocket-sim linearize --config rig",
        "finrocket-sim linearize --trim-roll-rate 720 --json")


def _degrees(n: int, limit: float):
    """argparse type: n comma-separated numbers within +-limit, returned in radians."""
    def parse(text: str) -> tuple:
        try:
            vals = [float(v) for v in text.split(",")]
        except ValueError:
            vals = []
        if len(vals) != n or not all(math.isfinite(v) and abs(v) <= limit for v in vals):
            raise argparse.ArgumentTypeError(
                f"must be {n} comma-separated numbers within +-{limit:g}, got {text!r}")
        return tuple(math.radians(v) for v in vals)
    return parse


def _check_point(args, params) -> None:
    """The operating point's angles and fin commands in their physical ranges (short of the
    gimbal lock, within the servo's range and, in ``rig``, the gimbal's travel), or a
    UserError naming the option and the range."""
    from finrocket_sim.nonlinear.linearize import operating_point_problem  # mujoco

    problem = operating_point_problem(params, args.config, args.euler or (0.0, 0.0, 0.0),
                                      args.command or (0.0, 0.0, 0.0, 0.0))
    if problem is not None:
        option = {"euler": "--euler", "command": "--command"}[problem[0]]
        raise UserError(f"linearize {option}: {problem[1]} (config {args.config})")


def _operating_point(args, params) -> dict:
    """euler, euler_rates, command [rad, rad/s] of the options (trim solved here)."""
    point = {"euler": args.euler or (0.0, 0.0, 0.0),
             "euler_rates": args.rates or (0.0, 0.0, 0.0),
             "command": args.command or (0.0, 0.0, 0.0, 0.0)}
    if args.trim_roll_rate is not None:
        if args.command is not None:
            raise UserError("--trim-roll-rate solves for the fin command: give no --command "
                            "with it")
        from finrocket_sim.nonlinear.linearize import trim_roll_rate  # mujoco, scipy

        r = math.radians(args.trim_roll_rate)
        try:
            point["command"] = tuple(trim_roll_rate(params, args.config, r))
        except ValueError as exc:
            raise UserError(f"--trim-roll-rate {args.trim_roll_rate:g}: {exc}") from None
        point["euler_rates"] = (r, *point["euler_rates"][1:])
    return point


def run(args) -> int:
    # mujoco: the audit needs it, building the parser does not
    from finrocket_sim.nonlinear.linearize_audit import audit
    from finrocket_sim.params import load_preset

    params = load_preset(args.preset)
    _check_point(args, params)  # before the trim and the audit: one line with the range
    point = _operating_point(args, params)
    if args.json:
        print(jsonio.dumps(audit(params, args.config, eps=args.eps, dt=args.dt, **point)))
        return 0
    out = OutputFolder(args.out or default_out("linearize", f"{params.name}-{args.config}"),
                       "linearize", settings={"preset": args.preset, "config": args.config,
                                              "eps": args.eps, "dt": args.dt})
    with out:  # opened before the audit: a bad --out fails before any work
        report = audit(params, args.config, eps=args.eps, dt=args.dt, **point)
        _print_report(report)
        # matplotlib: the plot is not part of --json
        from finrocket_sim.report.linearize_plots import bode_overlay

        paths = [jsonio.write_json(out.file("summary.json"), report),
                 bode_overlay(report, out.file(f"bode_overlay_{args.config}.png"))]
    for path in paths:
        print(f"wrote {out.shown(path)}")
    return 0


def _print_report(report: dict) -> None:
    print(f"finite-difference vs analytic linear model: preset {report['preset']}, "
          f"config {report['config']}")
    op = report["operating_point"]
    print(f"  operating point: angles {op['euler_deg']} deg, rates {op['euler_rates_deg_s']} "
          f"deg/s, fins {[round(c, 4) for c in op['command_deg']]} deg ({op['note']})")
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


def _mstr(m: dict) -> str:
    gm = "none" if m["gm_db"] is None else f"{m['gm_db']:.3f}"
    return f"PM {m['pm_deg']:.2f} @ {m['wc_rad_s']:.3f}, DM {m['dm_ms']:.1f}, GM {gm}"
