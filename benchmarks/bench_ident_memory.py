"""Peak memory and wall time of reading rig logs and of `identify` on long logs.

    python benchmarks/bench_ident_memory.py [--rows 1000000,10000000] [--previous REF]
                                            [--fit-seconds 20] [--keep DIR]

Writes logs of the rig's 16 columns (as synth-log writes them: the fin commands and
measured angles, the IMU's attitude and rates, ``seq``) at 1 kHz, numbers with 9
significant digits, and measures each case in a fresh Python process: its wall and CPU
time (the CPU time is the figure to compare on a shared machine) and its peak resident
memory (VmHWM), next to the same process's peak after its imports (the baseline: what the
case itself adds is the difference). Cases:

- the reader (`read_rig_log`) on the largest log it takes (as many rows as fit in
  `MAX_LOG_BYTES`), today's reader and the previous one (REF's ``io/riglog/reader.py``,
  default the last commit before it read into columns): what reading in columns saves;
- ``finrocket-sim identify`` on each of ``--rows`` (1 and 10 million by default): the
  one-line refusal, its exit code and how soon it comes; and ``identify --window`` of the
  lift slope on the log's last whole copy of the doublet below (``--fit-seconds``, near
  the file's end: the reader streams the whole file before it), what fitting a stretch
  of a long log costs. These logs are the doublet's rows over and over, numbers with 9
  significant digits as the other logs;
- ``finrocket-sim identify`` of the lift slope on a pitch doublet of ``--fit-seconds`` at
  1 kHz: what a fit of a long log costs (the fit simulates the whole log some 30 times:
  linear in its length).
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import yaml

from finrocket_sim.cli import main as cli_main
from finrocket_sim.core.columns import TIME
from finrocket_sim.io.riglog import INTEGER_COLUMNS, RigLogWriter, read_rig_log, rig_log_columns
from finrocket_sim.io.riglog.reader import MAX_LOG_BYTES, MAX_LOG_ROWS

REPO = Path(__file__).resolve().parent.parent
#: the last commit whose reader kept a Python float per value
PREVIOUS = "cfe40d3"
RATE_HZ = 1000.0

_CHILD = r"""
import json, sys, time
def peak_kib():
    for line in open("/proc/self/status"):
        if line.startswith("VmHWM:"):
            return int(line.split()[1])
case, arg = sys.argv[1], sys.argv[2:]
import importlib.util
from finrocket_sim.cli import main as cli_main
from finrocket_sim.io.riglog import read_rig_log
import finrocket_sim.ident, finrocket_sim.runs.loop  # noqa: the fit's imports, for both
if case == "previous":
    spec = importlib.util.spec_from_file_location("previous_reader", arg.pop(0))
    mod = importlib.util.module_from_spec(spec); spec.loader.exec_module(mod)
    read_rig_log = mod.read_rig_log
base = peak_kib()
t0, c0 = time.perf_counter(), time.process_time()
if case in ("read", "previous"):
    data, meta = read_rig_log(arg[0]); result = {"rows": int(data["t_s"].size)}
else:
    import contextlib, io
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = cli_main(["identify", *arg])
    result = {"exit": code, "stderr": err.getvalue().strip()}
result.update(wall_s=time.perf_counter() - t0, cpu_s=time.process_time() - c0,
              base_mib=base / 1024,
              peak_mib=peak_kib() / 1024)
print(json.dumps(result))
"""


def synth_doublet(folder: Path, seconds: float) -> Path:
    """synth-log's log of a pitch doublet (+-8 deg from 0.5 s, 1 s a side) at 1 kHz."""
    deg = {"unit": "deg"}
    scen = folder / "doublet.yaml"
    scen.write_text(yaml.safe_dump({
        "name": "doublet", "preset": "paper", "config": "rig",
        "duration": {"value": seconds, "unit": "s"},
        "sample_rate": {"value": RATE_HZ, "unit": "Hz"}, "seed": 1,
        "inputs": [{"channel": "pitch", "signal": "doublet", "amplitude": {"value": 8, **deg},
                    "start": {"value": 0.5, "unit": "s"},
                    "width": {"value": 1.0, "unit": "s"}}]}))
    out = folder / "doublet.csv"
    with contextlib.redirect_stdout(io.StringIO()):
        if cli_main(["synth-log", str(scen), "--out", str(out), "--overwrite"]) != 0:
            raise RuntimeError("synth-log failed")
    return out


def write_log(path: Path, rows: int) -> Path:
    """A rig log of `rows` rows at `RATE_HZ`: a noisy pitch oscillation, no commands."""
    cols = rig_log_columns(measured_fins=True, seq=True)
    meta = {"rig_id": "bench", "air_speed_m_s": 13.2, "sample_rate_hz": RATE_HZ,
            "synthetic": True}
    with RigLogWriter(path, meta, cols, overwrite=True):
        pass  # the header
    rng = np.random.default_rng(0)
    fmt = ["%.9g"] * (len(cols) - 1) + ["%d"]
    with open(path, "a") as f:
        for first in range(0, rows, 200_000):
            k = np.arange(first, min(rows, first + 200_000))
            t = k / RATE_HZ
            block = np.zeros((k.size, len(cols)))
            block[:, 0] = t
            block[:, 5:11] = rng.normal(0.0, 0.05, (k.size, 6))
            block[:, 6] += 2.0 * np.sin(2.8 * t)
            block[:, 11:15] = block[:, 1:5]
            block[:, 15] = k
            np.savetxt(f, block, fmt=fmt, delimiter=",")
    return path


def tile_log(path: Path, doublet: Path, rows: int) -> str:
    """A rig log of `rows` rows at `RATE_HZ`: the doublet's rows over and over, each copy
    one sample after the one before (numbers with 9 significant digits, as `write_log`);
    the ``--window`` of its last whole copy, near the end of the file."""
    data, meta = read_rig_log(doublet)
    cols, n = meta["columns"], data[TIME].size
    text = doublet.read_text()
    header = text[:text.index("\nt_s,") + 1] + ",".join(cols) + "\n"
    # each row's text after its time, made once
    rests = ["".join(f",{data[c][i]:d}" if c in INTEGER_COLUMNS else f",{data[c][i]:.9g}"
                     for c in cols[1:]) for i in range(n)]
    with open(path, "w") as f:
        f.write(header)
        for first in range(0, rows, n):  # copy k from sample k n on (times in whole ms)
            f.write("".join(f"{(first + i) / RATE_HZ:.3f}{rests[i]}\n"
                            for i in range(min(n, rows - first))))
    start = (rows // n - 1) * n
    return f"{start / RATE_HZ:.3f},{(start + n - 1) / RATE_HZ:.3f}"


def measure(case: str, *args) -> dict:
    out = subprocess.run([sys.executable, "-c", _CHILD, case, *map(str, args)],
                         capture_output=True, text=True, cwd=REPO)
    if out.returncode:
        raise RuntimeError(f"{case} {args}: {out.stderr.strip().splitlines()[-1]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def _show(name: str, r: dict) -> None:
    extra = f", rows {r['rows']}" if "rows" in r else f", exit {r['exit']}"
    print(f"{name:<52} wall {r['wall_s']:8.3f} s (CPU {r['cpu_s']:.3f} s), "
          f"peak {r['peak_mib']:7.0f} MiB "
          f"(after imports {r['base_mib']:.0f} MiB: +{r['peak_mib'] - r['base_mib']:.0f})"
          f"{extra}", flush=True)
    if r.get("stderr"):
        print(f"    {r['stderr'].splitlines()[-1]}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rows", default="1000000,10000000")
    ap.add_argument("--previous", default=PREVIOUS, help="commit of the previous reader")
    ap.add_argument("--fit-seconds", type=float, default=20.0)
    ap.add_argument("--keep", default=None, help="write the logs here (default: a temp dir)")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(args.keep or tmp)
        folder.mkdir(parents=True, exist_ok=True)
        previous = folder / "previous_reader.py"
        previous.write_bytes(subprocess.run(
            ["git", "show", f"{args.previous}:finrocket_sim/io/riglog/reader.py"],
            cwd=REPO, capture_output=True, check=True).stdout)
        results = {}
        # the largest log the reader takes: as many rows as fit in MAX_LOG_BYTES (the
        # probe's rows are the longest: times and counts of six digits)
        probe = write_log(folder / "probe.csv", 110_000)
        per_row = (probe.stat().st_size - write_log(probe, 100_000).stat().st_size) / 10_000
        probe.unlink()
        rows = min(MAX_LOG_ROWS, int(0.97 * MAX_LOG_BYTES / per_row))
        log = write_log(folder / f"rows_{rows}.csv", rows)
        print(f"{log.name}: {os.path.getsize(log) / 2**20:.1f} MiB", flush=True)
        results["read_largest"] = measure("read", log)
        _show(f"read_rig_log, {rows} rows", results["read_largest"])
        results["read_largest_previous"] = measure("previous", previous, log)
        _show(f"read_rig_log, {rows} rows, previous reader ({args.previous})",
              results["read_largest_previous"])
        log.unlink()
        doublet = synth_doublet(folder, args.fit_seconds)
        for rows in (int(float(r)) for r in args.rows.split(",")):
            log = folder / f"rows_{rows}.csv"
            window = tile_log(log, doublet, rows)
            print(f"{log.name}: {os.path.getsize(log) / 2**20:.1f} MiB", flush=True)
            results[f"identify_{rows}"] = r = measure(
                "identify", log, "--params", "fins.lift_slope", "--out", folder / "o",
                "--no-plots")
            _show(f"finrocket-sim identify, {rows} rows", r)
            results[f"identify_{rows}_window"] = r = measure(
                "identify", log, "--params", "fins.lift_slope", "--out", folder / "w",
                "--no-plots", "--window", window)
            _show(f"finrocket-sim identify --window {window}, {rows} rows", r)
            log.unlink()
        rows = int(args.fit_seconds * RATE_HZ) + 1
        log = doublet
        results["identify_fit"] = r = measure(
            "identify", log, "--params", "fins.lift_slope", "--out", folder / "fit",
            "--no-plots")
        _show(f"finrocket-sim identify, {args.fit_seconds:g} s at 1 kHz ({rows} rows)", r)
        print(json.dumps(results))
    return 0


if __name__ == "__main__":
    sys.exit(main())
