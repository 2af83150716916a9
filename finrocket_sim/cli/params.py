"""``finrocket-sim params``: the resolved parameters of a preset, with units.

    finrocket-sim params [--preset paper]
    finrocket-sim params --regenerate-paper

``--regenerate-paper`` re-runs the identification of the paper's missing nomenclature
from its published margins (`finrocket_sim.params.paper_preset`), prints the identified
values and rewrites the shipped presets/paper.yaml.
"""

from __future__ import annotations

from finrocket_sim.cli.common import with_examples


def register(subparsers):
    sp = subparsers.add_parser(
        "params", help="print the resolved parameters with units",
        description="Print every parameter of a preset with its unit and source, or "
                    "identify the paper's missing nomenclature from its published margins "
                    "and rewrite the paper preset.")
    which = sp.add_mutually_exclusive_group()
    which.add_argument("--preset", default="paper", help="preset name or .yaml path")
    which.add_argument("--regenerate-paper", action="store_true",
                       help="identify the paper's missing nomenclature from its published "
                            "margins, print it and rewrite presets/paper.yaml")
    return with_examples(
        sp,
        "finrocket-sim params --preset paper",
        "finrocket-sim params --regenerate-paper")


def run(args) -> int:
    if args.regenerate_paper:
        # scipy's solver: only the regeneration needs it, not the listing
        from finrocket_sim.params.paper_preset import identify, write_paper_preset

        for name, value in identify().__dict__.items():
            print(f"{name:>14} = {value:.10g}")
        print(f"wrote {write_paper_preset()}")
        return 0
    # the schema reads YAML: not needed for --help
    from finrocket_sim.params import describe, load_preset

    print(describe(load_preset(args.preset)))
    return 0
