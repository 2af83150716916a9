"""Start-up benchmark: wall time of fresh processes of the command line.

    python benchmarks/bench_startup.py [--repeat N] [--previous REF]

Median of N fresh processes (default 5) of ``python -m finrocket_sim --help``,
``... params``, ``... analyze --json`` and ``... linearize --config rig --json`` (targets:
both JSON reports within 1.0 s on the 2-CPU development machine), next to baselines from
the same run: ``python -c pass``, ``import numpy`` and ``import control`` (python-control,
which those two reports no longer load). --previous REF also times the two reports of that
commit (exported with ``git archive``), in the same rounds. Reported, never asserted: the
machine is shared.
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import time
from pathlib import Path

from bench_rig_loop import export_commit  # the benchmarks' folder: this script's own

REPO = Path(__file__).resolve().parent.parent

COMMANDS = {
    "python -c pass": ["-c", "pass"],
    "python -c 'import numpy'": ["-c", "import numpy"],
    "python -c 'import control'": ["-c", "import control"],
    "finrocket_sim --help": ["-m", "finrocket_sim", "--help"],
    "finrocket_sim params": ["-m", "finrocket_sim", "params"],
    "finrocket_sim analyze --json": ["-m", "finrocket_sim", "analyze", "--json"],
    "finrocket_sim linearize --config rig --json": ["-m", "finrocket_sim", "linearize",
                                                    "--config", "rig", "--json"],
}


def wall_s(args: list[str], tree: Path = REPO) -> float:
    """Wall time [s] of one fresh ``python ARGS`` process on a source tree."""
    env = dict(os.environ)
    env["PYTHONPATH"] = str(tree)
    t0 = time.perf_counter()
    subprocess.run([sys.executable, *args], cwd=tree, env=env, capture_output=True,
                   check=True, timeout=300)
    return time.perf_counter() - t0


def run(repeat: int = 5, previous: str | None = None) -> dict:
    res = {"loadavg_before": os.getloadavg()[0], "repeat": repeat, "statistic": "median",
           "previous": previous}
    runs = [(name, args, REPO) for name, args in COMMANDS.items()]
    prev = export_commit(previous) if previous else None
    if prev is not None:
        runs += [(f"{name} ({previous})", COMMANDS[name], prev)
                 for name in COMMANDS if name.endswith("--json")]
    # interleaved rounds, so that a burst of load on the shared machine hits every command
    samples: dict[str, list[float]] = {name: [] for name, _, _ in runs}
    try:
        for _ in range(repeat):
            for name, args, tree in runs:
                samples[name].append(wall_s(args, tree))
    finally:
        if prev is not None:
            shutil.rmtree(prev, ignore_errors=True)
    res["wall_s"] = {k: statistics.median(v) for k, v in samples.items()}
    res["loadavg_after"] = os.getloadavg()[0]
    return res


def report(res: dict) -> list[str]:
    base = res["wall_s"]["python -c pass"]
    lines = [f"start-up, median of {res['repeat']} fresh processes (load avg "
             f"{res['loadavg_before']:.1f} -> {res['loadavg_after']:.1f})"]
    for k, v in res["wall_s"].items():
        lines.append(f"  {k:54s} {v * 1e3:7.0f} ms  ({v / base:.1f}x python -c pass)")
    return lines


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5, help="fresh processes per command")
    ap.add_argument("--previous", default=None, help="git ref whose JSON reports to time too")
    a = ap.parse_args()
    print("\n".join(report(run(a.repeat, a.previous))))


if __name__ == "__main__":
    main()
