"""``finrocket-sim rig``: the command group of the wind-tunnel rig, one module per verb.

    finrocket-sim rig drive SCENARIO --device DEV ...   (`finrocket_sim.cli.rig_drive`)
    finrocket-sim rig emulate [--link pty|udp] ...      (`finrocket_sim.cli.rig_emulate`)
    finrocket-sim rig replay LOG ...                    (`finrocket_sim.cli.rig_replay`)

A verb is a module like a command (``register(subparsers) -> parser``, ``run(args)``);
adding one is that module plus one entry in `VERBS`.
"""

from __future__ import annotations

from finrocket_sim.cli import rig_drive, rig_emulate, rig_replay
from finrocket_sim.cli.common import with_examples

#: every ``rig`` verb, in the order ``rig --help`` lists them
VERBS = {"drive": rig_drive, "emulate": rig_emulate, "replay": rig_replay}


def register(subparsers):
    rig = subparsers.add_parser(
        "rig",
        help="drive the wind-tunnel rig, or emulate one",
        description="Drive the rig over its serial (or UDP) link with the models alongside, "
        "run a software rig behind the same protocol, or replay a rig log on the models.",
    )
    verbs = rig.add_subparsers(dest="rig_command", required=True, metavar="VERB")
    for verb in VERBS.values():
        verb.register(verbs)
    return with_examples(
        rig,
        "finrocket-sim rig emulate --link pty",
        "finrocket-sim rig drive scenarios/paper_pitch_step.yaml --device /dev/ttyUSB0")


def run(args) -> int:
    return VERBS[args.rig_command].run(args)
