"""Real-time loop timing of ``rig drive`` against ``rig emulate``, quiet and under load.

    python benchmarks/bench_rig_loop.py [--seconds 20] [--rates 200 500 1000]
                                        [--previous REF] [--json OUT]

For every rate and load (``quiet``; ``loaded``: a busy-loop process beside it) the drive
runs the paper pitch step for --seconds against the emulator (a subprocess on a
pseudo-terminal, TELEMETRY at the drive's rate, ``rig`` configuration) with both models
alongside, and reports the cycle start lateness (p50, p99, max) and missed deadlines
from the run's summary. Beside it, under the same load and in the same run:

- ``bare``: a loop that only waits for its deadlines the same way (sleep, then a short
  spin, SCHED_FIFO where allowed) and does nothing: the floor this machine and its load
  allow;
- ``previous`` (with --previous REF, e.g. a commit before the loop moved the models out
  of the cycle): the drive of that commit, exported with ``git archive``.

Every drive and loop runs in its own process, so all are measured alike. The load
average (os.getloadavg) is printed with each figure: on a shared machine it says how
far to trust them. Reported, never asserted.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import shutil
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent

_DRIVE = textwrap.dedent("""
    import json, sys
    from finrocket_sim.rig.drive import DriveOptions, drive
    from finrocket_sim.rig.schedule import paper_step_schedule
    dev, log, rate, seconds = sys.argv[1], sys.argv[2], float(sys.argv[3]), float(sys.argv[4])
    opts = DriveOptions(rate_hz=rate, telemetry_timeout_s=1.0, rig_watchdog_fault=False,
                        progress_s=0, nonlinear_config="ideal", linear=True)
    r = drive(paper_step_schedule("pitch", hold_s=seconds), dev, log, options=opts,
              out=lambda s: None)
    print(json.dumps({"timing": r.summary["timing"], "rows": r.rows,
                      "realtime": r.summary["timing"].get("realtime")}))
""")

_BARE = textwrap.dedent("""
    import json, os, sys, time
    try:  # the scheduling the drive asks for
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(20))
    except (AttributeError, OSError):
        pass
    rate, seconds = float(sys.argv[1]), float(sys.argv[2])
    period, spin = 1.0 / rate, 2e-4
    late, missed = [], 0
    t0 = time.monotonic()
    k = 0
    while k * period < seconds:
        deadline = t0 + k * period
        left = deadline - time.monotonic()
        if left > spin:
            time.sleep(left - spin)
        while time.monotonic() < deadline:
            pass
        lt = time.monotonic() - deadline
        late.append(lt)
        skip = int(lt // period)
        missed += skip
        k += 1 + skip
    late.sort()
    n = len(late)
    print(json.dumps({"p50": late[n // 2] * 1e3, "p99": late[int(0.99 * (n - 1))] * 1e3,
                      "max": late[-1] * 1e3, "missed": missed, "cycles": n}))
""")


def _env(tree: Path) -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(tree)
    return env


@contextlib.contextmanager
def _busy(on: bool):
    """A process that spins on one core for as long as the block runs."""
    proc = (subprocess.Popen([sys.executable, "-c", "while True: pass"]) if on else None)
    try:
        yield
    finally:
        if proc is not None:
            proc.terminate()
            proc.wait(timeout=30)


def _emulator(tree: Path, rate: float, seconds: float):
    cmd = [sys.executable, "-m", "finrocket_sim", "rig", "emulate", "--duration",
           str(seconds + 60), "--quiet", "--config", "rig", "--rate", str(rate)]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
                            cwd=tree, env=_env(tree))
    device = proc.stdout.readline().strip()
    return proc, device


def _drive(tree: Path, rate: float, seconds: float) -> dict:
    emu, device = _emulator(tree, rate, seconds)
    try:
        with tempfile.TemporaryDirectory() as tmp:
            out = subprocess.run([sys.executable, "-c", _DRIVE, device, str(Path(tmp) / "log.csv"),
                                  str(rate), str(seconds)], capture_output=True, text=True,
                                 cwd=tree, env=_env(tree), timeout=seconds + 300)
        if out.returncode != 0:
            return {"error": out.stderr.strip().splitlines()[-1:]}
        res = json.loads(out.stdout.strip().splitlines()[-1])
        tm = res["timing"]
        late = tm["start_late_ms"]
        return {"p50_ms": late["p50"], "p99_ms": late["p99"], "max_ms": late["max"],
                "missed": tm["missed_deadlines"], "cycles": res["rows"],
                "work_p99_ms": tm["work_ms"]["p99"], "realtime": res.get("realtime")}
    finally:
        emu.terminate()
        emu.wait(timeout=30)


def _bare(rate: float, seconds: float) -> dict:
    out = subprocess.run([sys.executable, "-c", _BARE, str(rate), str(seconds)],
                         capture_output=True, text=True, timeout=seconds + 60, check=True)
    r = json.loads(out.stdout)
    return {"p50_ms": r["p50"], "p99_ms": r["p99"], "max_ms": r["max"], "missed": r["missed"],
            "cycles": r["cycles"]}


def export_commit(ref: str) -> Path:
    """The tree of a commit in a temporary folder, with this tree's compiled plugins."""
    dest = Path(tempfile.mkdtemp(prefix="finrocket-prev-"))
    archive = subprocess.run(["git", "archive", ref], cwd=REPO, capture_output=True, check=True)
    subprocess.run(["tar", "-x", "-C", str(dest)], input=archive.stdout, check=True)
    for so in (REPO / "finrocket_sim").glob("_plugins*.so"):
        shutil.copy2(so, dest / "finrocket_sim" / so.name)
    return dest


def run(seconds: float, rates: list[float], previous: str | None) -> dict:
    prev = export_commit(previous) if previous else None
    out = {"seconds": seconds, "cpu_count": os.cpu_count(), "previous": previous, "runs": []}
    try:
        for load in ("quiet", "loaded"):
            with _busy(load == "loaded"):
                time.sleep(0.5)
                for rate in rates:
                    row = {"load": load, "rate_hz": rate,
                           "loadavg_before": os.getloadavg()[0],
                           "bare": _bare(rate, seconds),
                           "drive": _drive(REPO, rate, seconds)}
                    if prev is not None:
                        row["previous"] = _drive(prev, rate, seconds)
                    row["loadavg_after"] = os.getloadavg()[0]
                    out["runs"].append(row)
                    print(_line(row), flush=True)
    finally:
        if prev is not None:
            shutil.rmtree(prev, ignore_errors=True)
    return out


def _fmt(r: dict) -> str:
    if "error" in r:
        return f"error {r['error']}"
    return (f"late p50 {r['p50_ms']:.3f} p99 {r['p99_ms']:.3f} max {r['max_ms']:.2f} ms, "
            f"missed {r['missed']}/{r['cycles']}")


def _line(row: dict) -> str:
    s = (f"{row['load']:6s} {row['rate_hz']:6.0f} Hz (load avg {row['loadavg_before']:.2f}"
         f" -> {row['loadavg_after']:.2f}):\n"
         f"    drive    {_fmt(row['drive'])}  [realtime: {row['drive'].get('realtime')}]\n"
         f"    bare     {_fmt(row['bare'])}")
    if "previous" in row:
        s += f"\n    previous {_fmt(row['previous'])}"
    return s


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--rates", type=float, nargs="+", default=[200.0, 500.0, 1000.0])
    ap.add_argument("--previous", default=None, help="git ref of a drive to compare with")
    ap.add_argument("--json", default=None, help="write the figures here")
    a = ap.parse_args(argv)
    print(f"load average {os.getloadavg()} on {os.cpu_count()} CPUs", flush=True)
    res = run(a.seconds, a.rates, a.previous)
    if a.json:
        Path(a.json).write_text(json.dumps(res, indent=2) + "\n")
    return res


if __name__ == "__main__":
    main()
