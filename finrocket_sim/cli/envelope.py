"""``finrocket-sim envelope``: where the linear model stops matching the nonlinear one.

    finrocket-sim envelope [--out DIR] [--quick] [--jobs N] [--preset paper]

The output goes to ``out/envelope/<preset>`` (``-quick`` with --quick) unless --out says
otherwise, and replaces the previous envelope there as a whole.
"""

from __future__ import annotations

from pathlib import Path

from finrocket_sim.cli.common import add_preset_option, in_range, with_examples
from finrocket_sim.cli.progress import Progress
from finrocket_sim.core.outputs import OutputFolder, default_out


def register(subparsers):
    sp = subparsers.add_parser(
        "envelope", help="where the linear model stops matching the nonlinear one",
        description="Sweep step amplitude x air speed in ideal and rig; NRMSE fit of linear "
                    "against nonlinear (pitch angle, roll rate); envelope.json, "
                    "envelope.png.")
    sp.add_argument("--out", default=None,
                    help="output folder (default out/envelope/<preset name>, "
                         "out/envelope/<preset name>-quick with --quick)")
    sp.add_argument("--quick", action="store_true",
                    help="a 2 x 2 grid of 4 s runs (for tests), not the full sweep")
    sp.add_argument("--jobs", type=in_range(1, 256, integer=True), default=None,
                    help="engine threads of the batch (1 to 256, default: the CPU count)")
    add_preset_option(sp)
    return with_examples(
        sp,
        "finrocket-sim envelope --quick",
        "finrocket-sim envelope --jobs 2")


def run(args) -> int:
    # mujoco and scipy: the sweep runs both backends
    from finrocket_sim.runs import envelope as E

    if args.quick:
        kw = dict(amplitudes=E.QUICK_AMPLITUDES_DEG, speeds=E.QUICK_SPEEDS_M_S,
                  duration_s=E.QUICK_DURATION_S)
    else:
        kw = dict(amplitudes=E.DEFAULT_AMPLITUDES_DEG, speeds=E.DEFAULT_SPEEDS_M_S,
                  duration_s=E.DEFAULT_DURATION_S)

    progress = Progress("envelope", says_start=True)

    name = Path(args.preset).stem + ("-quick" if args.quick else "")
    out = OutputFolder(args.out or default_out("envelope", name), "envelope",
                       settings={"preset": args.preset, "quick": args.quick})
    with out:  # opened before the sweep: a bad --out fails before any work
        paths = _sweep(args, E, kw, progress, out.path)
    for p in paths:
        print(f"wrote {out.shown(p)}")
    return 0


def _sweep(args, E, kw: dict, progress, out: Path) -> list[Path]:
    env = E.run_envelope(preset=args.preset, jobs=args.jobs, progress=progress, **kw)
    # the figures of envelope.json, named by its keys (the findings: its lines as they are)
    print(f"envelope: {env['runs']} runs ({len(env['amplitudes_deg'])} amplitudes_deg x "
          f"{len(env['speeds_m_s'])} speeds_m_s x {len(env['channels'])} channels x "
          f"{len(env['configs'])} configs, duration_s {env['duration_s']:g} each), "
          f"elapsed_s {env['elapsed_s']:.1f} on the batch engine with jobs {env['jobs']} "
          "(threads)")
    for line in env["findings"]:
        print(f"  {line}")
    paths = E.write_envelope(env, out)
    from finrocket_sim.report.compare_plots import envelope_figure  # matplotlib: drawing only

    paths.append(envelope_figure(env, out / "envelope.png"))
    return paths
