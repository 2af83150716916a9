"""Regenerate the table of environment returns in docs/env.md.

    python docs/make_env_table.py [--episodes N]   (default EPISODES, 20)

Runs `finrocket-sim env TASK --policy P --episodes N --seed 0 --json` for every task and
shipped policy on the randomised rig, exactly as a user would, and rewrites the table
between the markers ``<!-- env-returns:begin -->`` and ``<!-- env-returns:end -->`` in
docs/env.md (mean +- standard deviation of the returns over the episodes, as the command
prints them). About 5 min on 2 cores.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import re
from pathlib import Path

from finrocket_sim.cli import main

DOC = Path(__file__).resolve().parent / "env.md"
TASKS = ("pitch_track", "attitude_hold", "roll_rate_track")
POLICIES = ("lqr", "pid", "zero", "random")
BEGIN, END = "<!-- env-returns:begin -->", "<!-- env-returns:end -->"
#: episodes per cell of the table in docs/env.md (its test recomputes cells with as many)
EPISODES = 20


def returns(task: str, policy: str, episodes: int) -> dict:
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        code = main(["env", task, "--config", "rig", "--policy", policy, "--episodes",
                     str(episodes), "--seed", "0", "--json"])
    if code != 0:
        raise SystemExit(f"env {task} --policy {policy} exited {code}")
    return json.loads(out.getvalue())


def cell(task: str, policy: str, episodes: int) -> tuple[str, int]:
    """The table's text for one task and policy, and the task's steps per episode."""
    doc = returns(task, policy, episodes)
    return (f"{doc['mean_return']:.1f} +- {doc['std_return']:.1f}",
            doc["episodes"][0]["length"])


def table(episodes: int) -> str:
    rows = ["| task | steps | " + " | ".join(POLICIES) + " |",
            "| --- | --- | " + " | ".join("---" for _ in POLICIES) + " |"]
    for task in TASKS:
        cells, steps = [], None
        for policy in POLICIES:
            text, steps = cell(task, policy, episodes)
            cells.append(text)
            print(f"{task} {policy}: {text}")
        rows.append(f"| {task} | {steps} | " + " | ".join(cells) + " |")
    return "\n".join(rows)


def main_() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=EPISODES)
    args = ap.parse_args()
    text = DOC.read_text()
    new = f"{BEGIN}\n{table(args.episodes)}\n{END}"
    pattern = re.compile(re.escape(BEGIN) + ".*?" + re.escape(END), re.S)
    if not pattern.search(text):
        raise SystemExit(f"{DOC}: no {BEGIN} ... {END} markers")
    DOC.write_text(pattern.sub(lambda _m: new, text))
    print(f"wrote the table into {DOC}")


if __name__ == "__main__":
    main_()
