"""`finrocket-sim design CONTROLLER`: margins of a controller file on the linear plants.

    finrocket-sim design controllers/lqr.yaml [--preset P] [--plant analytic|rig|both]
                         [--spin RATE[,RATE...]] [--json] [--out DIR]

Prints, per plant, the loop-at-a-time margins at the plant input (PM, GM, delay margin,
crossover), the MIMO disk margin, the peak sensitivity, stability and the linear
closed-loop step figures; --json prints the whole report instead; --out writes
design.json and the Bode and Nyquist figures of every broken loop. A bare name (lqr)
is a shipped controller file.

--spin 0,720,1200 [deg/s] adds the pitch/yaw loops about each steady roll rate, in the
roll-resolved frame (finrocket_sim/control/spin.py, docs/spin.md), with the resolver as
it is and with its lead: the 2 x 2 disk margin at the plant input, the pitch and yaw
loops one at a time, the closed-loop poles; design.json's "spin" section and the trend
figure spin_margins.png. With --fin-zero-errors the rig is no longer the same about
every roll angle and that frame's model no longer holds: the command then also reports,
per roll rate, the Floquet multipliers of the sampled closed loop on the nonlinear rig over
one roll period (finrocket_sim/runs/floquet.py, docs/floquet.md; 30-45 s a rate).

The tables name their columns as design.json names the figures (``disk.alpha``: the
"alpha" of a plant's "disk"). Progress goes to stderr (`finrocket_sim.cli.progress`): the
broken loops analysed, counted from the start, then each Floquet rate as it starts.
"""

from __future__ import annotations

import argparse
import math

from finrocket_sim.cli.common import with_examples
from finrocket_sim.cli.progress import Progress
from finrocket_sim.core import jsonio
from finrocket_sim.core.errors import UserError
from finrocket_sim.core.outputs import OutputFolder
from finrocket_sim.core.shipped import find_input

PLANT_CHOICES = ("analytic", "rig", "both")


def register(subparsers) -> argparse.ArgumentParser:
    """Add the ``design`` sub-command to an argparse sub-parsers object."""
    p = subparsers.add_parser("design", help="margins of a controller file at the plant input",
                              description=__doc__.split("\n\n")[0])
    p.add_argument("controller", help="controller file (controllers/*.yaml), or the name of "
                                      "a shipped one (lqr)")
    p.add_argument("--preset", default=None,
                   help="parameter preset (name or .yaml path); default the file's, or paper")
    p.add_argument("--plant", choices=PLANT_CHOICES, default="both",
                   help="linear plant: the paper's analytic model, the rig's "
                        "finite-difference model, or both (default)")
    p.add_argument("--spin", default=None, metavar="RATE[,RATE...]",
                   help="also the pitch/yaw margins about these steady roll rates [deg/s], "
                        "comma-separated, each from 0 to 36000")
    p.add_argument("--fin-zero-errors", default=None, metavar="DEG,DEG,DEG,DEG",
                   help="with --spin: the four fins' zero errors [deg, each within +-10]; "
                        "adds the Floquet multipliers of the spinning closed loop on the "
                        "nonlinear rig (e.g. 1,-1,-1,1)")
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    p.add_argument("--out", default=None, help="folder for design.json and the figures")
    return with_examples(
        p,
        "finrocket-sim design controllers/lqr.yaml",
        "finrocket-sim design controllers/pid.yaml --plant rig --out out/design/pid",
        "finrocket-sim design lqr --spin 0,720,1200 --out out/design/lqr_spin",
        "finrocket-sim design lqr --spin 720 --fin-zero-errors 1,-1,-1,1")


def spin_rates(text: str) -> list[float]:
    """--spin's roll rates [rad/s] from deg/s, comma-separated; UserError (one line) for
    anything but numbers from 0 to the bound of `finrocket_sim.control.spin`."""
    from finrocket_sim.control.spin import MAX_ROLL_RATE

    bound = math.degrees(MAX_ROLL_RATE)
    why = (f"each a roll rate from 0 to {bound:g} deg/s (100 turns a second, a full turn "
           "per sample at 100 Hz), comma-separated, e.g. --spin 0,720,1200")
    items = [t.strip() for t in text.split(",")]
    if not any(items):
        raise UserError(f"--spin {text!r}: no roll rate; give {why}")
    rates = []
    for t in items:
        try:
            v = float(t)
        except ValueError:
            raise UserError(f"--spin {text!r}: {t!r} is not a number; give {why}") from None
        if not (math.isfinite(v) and 0.0 <= v <= bound):
            raise UserError(f"--spin {text!r}: {t} deg/s is outside the range; give {why}")
        rates.append(math.radians(v))
    return list(dict.fromkeys(rates))


#: the largest fin zero error --fin-zero-errors takes [deg]: a fin misaligned by more is
#: a broken rig, not a small asymmetry about a spin
MAX_FIN_ZERO_ERROR_DEG = 10.0


def fin_zero_errors(text: str) -> tuple[float, ...]:
    """--fin-zero-errors: four angles [deg] to radians; UserError (one line) otherwise."""
    why = (f"four fin zero errors in deg, each from -{MAX_FIN_ZERO_ERROR_DEG:g} to "
           f"{MAX_FIN_ZERO_ERROR_DEG:g}, comma-separated, e.g. --fin-zero-errors 1,-1,-1,1")
    items = [t.strip() for t in text.split(",")]
    try:
        values = [float(t) for t in items]
    except ValueError:
        raise UserError(f"--fin-zero-errors {text!r}: not numbers; give {why}") from None
    if len(values) != 4 or not all(math.isfinite(v) and abs(v) <= MAX_FIN_ZERO_ERROR_DEG
                                   for v in values):
        raise UserError(f"--fin-zero-errors {text!r}: give {why}")
    return tuple(math.radians(v) for v in values)


def design_report(controller_path: str, preset: str | None, plant: str,
                  spin: list[float] | None = None, fin_bias=None, progress=None) -> dict:
    """{controller, preset, plants: {name: analyse(...)}} for the chosen plant(s); with
    spin (roll rates [rad/s]) also {"spin": ...} (`spin_section`), and with fin_bias (the
    fins' zero errors [rad]) {"floquet": ...} (`floquet_section`). progress: a
    `finrocket_sim.cli.progress.Progress`, counting the broken loops analysed (most of
    the work: three per plant, then per plant, roll rate and resolver pitch and yaw) and
    naming each Floquet rate as it starts."""
    from finrocket_sim.control.design import analyse, check_analysable
    from finrocket_sim.control.files import load_controller, read_controller_file
    from finrocket_sim.params import load_preset

    if preset is None:
        raw, _ = read_controller_file(controller_path)
        preset = raw.get("preset", "paper") if isinstance(raw, dict) else "paper"
    params = load_preset(preset)
    ctl = load_controller(controller_path, params)
    check_analysable(ctl)  # before the first progress line: a refusal is the only line
    plants = ("analytic", "rig") if plant == "both" else (plant,)
    # three channels per plant; per plant and roll rate, pitch and yaw without and with
    # the resolver's lead (`spin.spin_margins`)
    done = (None if progress is None
            else progress.counter(len(plants) * (3 + 2 * 2 * len(spin or ()))))
    reports = {name: analyse(ctl, params, name, done=done) for name in plants}
    first = next(iter(reports.values()))
    report = {"controller": first["controller"], "preset": params.name,
              "controller_file": str(controller_path), "plants": reports}
    if spin is not None:
        report["spin"] = spin_section(ctl, params, plants, spin, done=done)
        if fin_bias is not None:
            report["floquet"] = floquet_section(ctl, params, spin, fin_bias,
                                                progress=progress)
    return report



def floquet_section(ctl, params, rates: list[float], fin_bias, progress=None) -> list[dict]:
    """design.json's "floquet": per nonzero roll rate the nonlinear rig's Floquet report
    (`finrocket_sim.runs.floquet.floquet_report`), or why a rate has none (its roll period
    is not a whole number of controller samples). progress: a `Progress` whose stage names
    each rate as it starts (30-45 s each, with no finer count to show)."""
    from finrocket_sim.runs.floquet import floquet_report

    out = []
    spinning = [r for r in rates if r != 0.0]  # no spin: nothing periodic
    for i, rate in enumerate(spinning):
        if progress is not None:
            progress.stage(f"Floquet multipliers at {math.degrees(rate):g} deg/s on the "
                           f"nonlinear rig, rate {i + 1} of {len(spinning)} (30-45 s a rate)")
        try:
            out.append(floquet_report(ctl, params, rate, fin_bias=fin_bias))
        except ValueError as exc:  # the roll period: a fact of the rate, not an error
            out.append({"roll_rate_deg_s": math.degrees(rate), "skipped": str(exc)})
    return out


def spin_section(ctl, params, plants, rates: list[float], done=None) -> dict:
    """design.json's "spin": per plant a list of entries, one per roll rate and resolver
    (`finrocket_sim.control.spin.spin_margins`: without, then with the lead); done: called
    for each pitch and yaw loop analysed."""
    from finrocket_sim.control import spin

    return {"roll_rates_deg_s": [math.degrees(r) for r in rates],
            "resolver_lag_s": spin.resolver_lag(ctl),
            "controller_resolver_lead": ctl.resolver_lead,
            "frame": "roll-resolved (gimbal axes at the controller's samples)",
            "plants": {name: spin.spin_margins(ctl, params, name, rates, done=done)
                       for name in plants}}


def _fmt(x, spec: str) -> str:
    return "-" if x is None else format(x, spec)


def print_table(report: dict) -> None:
    c = report["controller"]
    print(f"controller {c['name']} ({c['kind']}) at {c['rate_hz']:g} Hz, delay "
          f"{c['delay_samples']} sample(s), roll tracks the {c['roll_mode']}; preset "
          f"{report['preset']}")
    unstable = {name for name, r in report["plants"].items() if not r["stable"]}
    for name in unstable:  # first: every figure below is about a stable loop
        print(f"  UNSTABLE on the {name} plant: the sampled closed loop has a pole of "
              f"magnitude {report['plants'][name]['max_pole_magnitude']:.4g} > 1, so it has "
              "no stability margins; its margins and steps are not shown")
    print("  loops broken at the plant input, one at a time (the others closed)")
    print(f"  {'plant':<9} {'loop':<6} {'pm_deg':>7} {'wc_rad_s':>9} {'gm_db':>7} "
          f"{'wpc_rad_s':>10} {'dm_ms':>7} {'peak_sensitivity':>16}")
    for name, r in report["plants"].items():
        if name in unstable:
            print(f"  {name:<9} {'all':<6} {'- (closed loop unstable)':>7}")
            continue
        for axis, m in r["loops"].items():
            print(f"  {name:<9} {axis:<6} {_fmt(m['pm_deg'], '7.1f')} "
                  f"{_fmt(m['wc_rad_s'], '9.2f')} {_fmt(m['gm_db'], '7.1f')} "
                  f"{_fmt(m['wpc_rad_s'], '10.1f')} {_fmt(m['dm_ms'], '7.0f')} "
                  f"{m['peak_sensitivity']:16.2f}")
    print(f"  {'plant':<9} {'stable':<7} {'max_pole_magnitude':>18} {'disk.alpha':>11} "
          f"{'disk.gm_db':>10} {'disk.pm_deg':>11} {'peak_input_sensitivity':>22}")
    for name, r in report["plants"].items():
        d = r["disk"]
        if name in unstable:
            print(f"  {name:<9} {str(r['stable']):<7} {r['max_pole_magnitude']:18.4g} "
                  f"{'-':>11} {'-':>10} {'-':>11} {'-':>22}")
            continue
        print(f"  {name:<9} {str(r['stable']):<7} {r['max_pole_magnitude']:18.4f} "
              f"{d['alpha']:11.3f} {_fmt(d['gm_db'], '10.1f')} {d['pm_deg']:11.1f} "
              f"{r['peak_input_sensitivity']:22.2f}")
    print("  linear closed-loop unit reference steps")
    print(f"  {'plant':<9} {'axis':<6} {'signal':<8} {'overshoot_pct':>13} {'rise_time_s':>11} "
          f"{'settling_time_s':>15} {'steady_state_error':>18} {'peak_command':>12}")
    for name, r in report["plants"].items():
        if name in unstable:
            print(f"  {name:<9} {'all':<6} - (the closed loop is unstable: its steps grow "
                  "without end)")
            continue
        for axis, s in r["step"].items():
            print(f"  {name:<9} {axis:<6} {s['signal']:<8} "
                  f"{_fmt(s['overshoot_pct'], '13.1f')} {_fmt(s['rise_time_s'], '11.2f')} "
                  f"{_fmt(s['settling_time_s'], '15.2f')} {s['steady_state_error']:18.1e} "
                  f"{s['peak_command']:12.4g}")


def print_spin_table(spin: dict) -> None:
    """The "spin" section as a table, its columns named as design.json names them."""
    print(f"  pitch/yaw about a steady spin, roll-resolved frame; resolver_lag_s "
          f"{spin['resolver_lag_s']:g} (the delay + 1 samples), resolver_lead: the resolver "
          "predicts it")
    for name, entries in spin["plants"].items():  # first: the figures below are of stable loops
        for e in entries:
            if not e["stable"]:
                print(f"  UNSTABLE on the {name} plant at {e['roll_rate_deg_s']:g} deg/s "
                      f"({'with' if e['resolver_lead'] else 'without'} the lead): a closed-"
                      f"loop pole of magnitude {e['max_pole_magnitude']:.4g} > 1; no margins")
    print(f"  {'plant':<9} {'roll_rate_deg_s':>15} {'resolver_lead':<13} {'stable':<6} "
          f"{'max_pole_magnitude':>18} {'disk.alpha':>10} {'disk.gm_db':>10} "
          f"{'disk.pm_deg':>11} {'asymmetry':>9}")
    for name, entries in spin["plants"].items():
        for e in entries:
            d = e["disk"] if e["stable"] else dict.fromkeys(("alpha", "gm_db", "pm_deg"))
            print(f"  {name:<9} {e['roll_rate_deg_s']:15g} {str(e['resolver_lead']):<13} "
                  f"{str(e['stable']):<6} {e['max_pole_magnitude']:18.4f} "
                  f"{_fmt(d['alpha'], '10.3f')} {_fmt(d['gm_db'], '10.1f')} "
                  f"{_fmt(d['pm_deg'], '11.1f')} {e['asymmetry']:9.2e}")
    print(f"  {'plant':<9} {'roll_rate_deg_s':>15} {'resolver_lead':<13} {'loop':<5} "
          f"{'pm_deg':>7} {'wc_rad_s':>8} {'gm_db':>6} {'wpc_rad_s':>9} {'dm_ms':>6}")
    for name, entries in spin["plants"].items():
        for e in entries:
            for axis, m in e["loops"].items():
                if not e["stable"]:
                    print(f"  {name:<9} {e['roll_rate_deg_s']:15g} "
                          f"{str(e['resolver_lead']):<13} {axis:<5} - (closed loop unstable)")
                    continue
                print(f"  {name:<9} {e['roll_rate_deg_s']:15g} {str(e['resolver_lead']):<13} "
                      f"{axis:<5} {_fmt(m['pm_deg'], '7.1f')} {_fmt(m['wc_rad_s'], '8.2f')} "
                      f"{_fmt(m['gm_db'], '6.1f')} {_fmt(m['wpc_rad_s'], '9.1f')} "
                      f"{_fmt(m['dm_ms'], '6.0f')}")


def print_floquet_table(entries: list[dict]) -> None:
    """The "floquet" section: per roll rate the largest multiplier of the nonlinear rig's
    sampled closed loop over one roll period, named as design.json names them."""
    print("  Floquet multipliers of the closed loop on the nonlinear rig (fin zero errors "
          "as given), over one roll period")
    print(f"  {'roll_rate_deg_s':>15} {'period_samples':>14} {'largest_magnitude':>17} "
          f"{'step_error_estimate':>19} {'time_constant_s':>15} {'stable':<6}")
    for e in entries:
        if "skipped" in e:
            print(f"  {e['roll_rate_deg_s']:15g} - ({e['skipped']})")
            continue
        print(f"  {e['roll_rate_deg_s']:15g} {e['period_samples']:14d} "
              f"{e['largest_magnitude']:17.4f} {_fmt(e['step_error_estimate'], '19.1e')} "
              f"{_fmt(e['time_constant_s'], '15.3f')} {str(e['stable']):<6}")


def run(args) -> int:
    """Run the command for parsed arguments; returns the exit code (errors propagate as
    the project's error kinds)."""
    rates = None if args.spin is None else spin_rates(args.spin)
    bias = None if args.fin_zero_errors is None else fin_zero_errors(args.fin_zero_errors)
    if bias is not None and rates is None:
        raise UserError("--fin-zero-errors needs --spin RATE[,RATE...]: the Floquet "
                        "multipliers are those of a spinning loop")
    args.controller = str(find_input(args.controller, "controllers"))
    out = (OutputFolder(args.out, "design", inputs=[args.controller],
                        settings={"preset": args.preset, "plant": args.plant,
                                  "spin": args.spin,
                                  "fin_zero_errors": args.fin_zero_errors})
           if args.out else None)  # checked before the design's work
    progress = Progress("design", unit="loops", says_start=True)
    try:
        report = design_report(args.controller, args.preset, args.plant, rates, bias,
                               progress=progress)
    finally:
        progress.close()
    if args.json:
        print(jsonio.dumps(report))
    else:
        print_table(report)
        if "spin" in report:
            print_spin_table(report["spin"])
        if "floquet" in report:
            print_floquet_table(report["floquet"])
    if out is not None:
        from finrocket_sim.report import control_plots  # matplotlib: only with --out

        with out:
            paths = [jsonio.write_json(out.file("design.json"), report)]
            for name, r in report["plants"].items():
                paths.append(control_plots.bode_figure(r, out.file(f"bode_{name}.png")))
                paths.append(control_plots.nyquist_figure(r, out.file(f"nyquist_{name}.png")))
            if "spin" in report:
                paths.append(control_plots.spin_figure(report["spin"],
                                                       out.file("spin_margins.png")))
        if not args.json:
            for p in paths:
                print(f"wrote {out.shown(p)}")
    return 0
