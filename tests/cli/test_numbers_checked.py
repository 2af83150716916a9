"""Every number of an input file is checked against its physical range before any work:
controller files, sweep files (and a sweep's resume state), rig logs for identification and
replay, and linearize's operating point. Each refusal goes through the command line: one
line on stderr naming the file (or option), the key and the fix, exit code 2, no traceback;
the inputs that would once allocate gigabytes are refused before any large allocation.
A value a message suggests is fed back and accepted.

The in-process calls (`finrocket_sim.cli.main`) keep the suite fast; one subprocess case
per class checks the same at the process's edge.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import textwrap
import time
import tracemalloc
from pathlib import Path

import numpy as np
import pytest
import yaml

from finrocket_sim.cli import main
from finrocket_sim.control.files import load_controller
from finrocket_sim.core.columns import LOG_REQUIRED
from finrocket_sim.io.riglog.schema import COLUMN_UNITS
from finrocket_sim.params import load_preset
from finrocket_sim.runs.scenario import load_scenario
from tests.cli.messages import one_message

# each case within the time and memory every bad input or fault may take
pytestmark = pytest.mark.usefixtures("within_trust_bounds")

REPO = Path(__file__).resolve().parents[2]
#: wall time a refusal may take [s]: well under the 60 s a case may run, with room for a
#: loaded machine; what the refused inputs asked for (a delay line of 1e9 samples, a grid
#: of 1e12 points, a log of 200 MB) takes minutes or never ends
QUICK_S = 20.0
#: Python-side memory a refusal may allocate [bytes], imports done (tracemalloc sees numpy's
#: arrays too): the refused inputs asked for 4 GB and more
SMALL_BYTES = 64 * 2**20

PID = {"type": "pid", "rate": {"value": 100, "unit": "Hz"}, "delay_samples": 1,
       "fin_limit": {"value": 25, "unit": "deg"},
       "pid": {"pitch": {"kp": {"value": -1.0, "unit": "-"},
                         "ki": {"value": -2.0, "unit": "1/s"},
                         "kd": {"value": -0.6, "unit": "s"},
                         "derivative_filter": {"value": 20, "unit": "ms"}}}}
STATE_SPACE = {"type": "state_space", "rate": {"value": 100, "unit": "Hz"},
               "state_space": {"A": [[0.9]], "B": [[0.01]], "C": [[-1.0]], "D": [[-0.5]],
                               "inputs": ["e_theta"], "outputs": ["U_theta"]}}


def cli(capsys, *args) -> tuple[int, str, str]:
    code = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return code, out, err


def refused(capsys, *args, match: str) -> str:
    """The one stderr line of a refused command (exit 2, no traceback), matching `match`."""
    code, _, err = cli(capsys, *args)
    lines = err.strip().splitlines()
    assert code == 2, err
    assert "Traceback" not in err and len(lines) == 1, err
    assert re.search(match, lines[0]), lines[0]
    return lines[0]


def refused_quickly(capsys, *args, match: str) -> str:
    """As `refused`, and the refusal comes before any large allocation: it allocates less
    than SMALL_BYTES and returns within QUICK_S (the modules it needs imported first)."""
    refused(capsys, *args, match=match)  # imports, caches
    tracemalloc.start()
    t0 = time.perf_counter()
    try:
        line = refused(capsys, *args, match=match)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert time.perf_counter() - t0 < QUICK_S
    assert peak < SMALL_BYTES, peak
    return line


def run_cli(*args, cwd=None):
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    return subprocess.run([sys.executable, "-m", "finrocket_sim", *map(str, args)],
                          capture_output=True, text=True, timeout=120, cwd=cwd, env=env)


def one_line(r) -> str:
    return one_message(r.stderr, r.returncode, 2)


def write(path: Path, doc) -> Path:
    path.write_text(doc if isinstance(doc, str) else yaml.safe_dump(doc))
    return path


def with_change(base: dict, dotted: str, value) -> dict:
    """A deep copy of `base` with the key at the dotted path set to value."""
    doc = yaml.safe_load(yaml.safe_dump(base))
    node = doc
    *parents, last = dotted.split(".")
    for k in parents:
        node = node[k]
    node[last] = value
    return doc


# ---------------------------------------------------------------------------------------
# controller files
# ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("base, key, value, match", [
    (STATE_SPACE, "state_space.A", [[float("nan")]], r"'state_space\.A\[0\]\[0\]' is nan"),
    (STATE_SPACE, "state_space.B", [[float("inf")]], r"'state_space\.B\[0\]\[0\]' is inf"),
    (STATE_SPACE, "state_space.D", [[1e300]], r"'state_space\.D\[0\]\[0\]' is 1e\+300.*1e6"),
    (STATE_SPACE, "state_space.C", [[True]], r"'state_space\.C\[0\]\[0\]' is True"),
    (STATE_SPACE, "state_space.inputs", ["e_theta", "e_theta"],
     r"'state_space\.inputs\[1\]' is 'e_theta' again"),
    (STATE_SPACE, "state_space.outputs", ["U_theta", "U_theta"],
     r"'state_space\.outputs\[1\]' is 'U_theta' again"),
    (STATE_SPACE, "state_space.integrators", [0.5], r"'state_space\.integrators\[0\]'"),
    (STATE_SPACE, "state_space.integrators", [1], r"from 0 to 0"),
    (PID, "pid.pitch.kp", {"value": 1e300, "unit": "-"}, r"'pid\.pitch\.kp' is 1e\+300"),
    (PID, "pid.pitch.ki", {"value": float("nan"), "unit": "1/s"}, r"'pid\.pitch\.ki\.value'"),
    (PID, "pid.pitch.derivative_filter", {"value": 1e300, "unit": "s"},
     r"'pid\.pitch\.derivative_filter' is 1e\+300 s"),
    (PID, "rate", {"value": 1e300, "unit": "Hz"}, r"'rate' is 1e\+300 Hz.*from 0\.1 to 1000 Hz"),
    (PID, "rate", {"value": 1e-300, "unit": "Hz"}, r"'rate' is 1e-300 Hz.*from 0\.1 to 1000 Hz"),
    (PID, "fin_limit", {"value": 1e300, "unit": "deg"}, r"'fin_limit' is 1e\+300 deg.*90 deg"),
])
def test_a_controller_number_out_of_range_is_one_line(tmp_path, capsys, base, key, value,
                                                      match):
    path = write(tmp_path / "c.yaml", with_change(base, key, value))
    line = refused(capsys, "design", path, "--plant", "analytic", match=match)
    assert str(path) in line


def test_a_period_in_place_of_a_rate_is_bounded_too(tmp_path, capsys):
    doc = {k: v for k, v in PID.items() if k != "rate"}
    for value, unit in ((1e-300, "s"), (1e300, "ms"), (0.5, "ms")):
        path = write(tmp_path / "c.yaml", {**doc, "period": {"value": value, "unit": unit}})
        # the range in the file's own unit
        refused(capsys, "design", path, match=r"'period' is .*from (0\.001 to 10 s|1 to "
                                              r"10000 ms) \(a period from one physics step")


@pytest.mark.parametrize("delay", [10**5, 10**7, 10**9])
def test_a_huge_delay_is_refused_before_its_delay_line_is_built(tmp_path, capsys, delay):
    # 1e9 samples of delay once built a (3e9 x 3e9) system; the bound is estimated first
    path = write(tmp_path / "c.yaml", {**PID, "delay_samples": delay})
    refused_quickly(capsys, "design", path, "--plant", "analytic",
                    match=rf"'delay_samples' is {delay}; it must be a whole number from 0 to")


def test_the_delay_and_rate_a_message_names_are_accepted(tmp_path, capsys):
    params = load_preset("paper")
    lqr = yaml.safe_load((REPO / "controllers" / "lqr.yaml").read_text())
    for doc in (PID, lqr, STATE_SPACE):
        path = write(tmp_path / "c.yaml", {**doc, "delay_samples": 10**9})
        line = refused(capsys, "design", path, match="'delay_samples'")
        top = int(re.search(r"from 0 to (\d+)", line).group(1))
        assert top >= 1
        write(path, {**doc, "delay_samples": top})
        assert load_controller(path, params).delay == top  # the largest is accepted
        write(path, {**doc, "delay_samples": top + 1})
        refused(capsys, "design", path, match=f"from 0 to {top} ")  # and is the largest
    line = refused(capsys, "design", write(path, with_change(PID, "rate.value", 1e300)),
                   match="'rate'")
    lo, hi = map(float, re.search(r"from (\S+) to (\S+) Hz", line).groups())
    for rate in (lo, hi):
        ctl = load_controller(write(path, with_change(PID, "rate.value", rate)), params)
        assert ctl.steps_per_sample(params.simulation.timestep) >= 1
    no_rate = {k: v for k, v in PID.items() if k != "rate"}
    line = refused(capsys, "design", write(path, {**no_rate, "period": {"value": 0.5,
                                                                        "unit": "ms"}}),
                   match="'period'")
    lo, hi = map(float, re.search(r"from (\S+) to (\S+) ms", line).groups())
    for period in (lo, hi):
        ctl = load_controller(write(path, {**no_rate, "period": {"value": period,
                                                                 "unit": "ms"}}), params)
        assert ctl.dt == pytest.approx(period * 1e-3)


def test_a_rate_suggestion_round_trips(tmp_path, capsys):
    # 300 Hz is no whole number of 1 ms steps; the rate suggested once was 333.333 Hz,
    # which is not either (3.000003 ms): the suggestion must pass the check it is for
    scenario = {"name": "s", "preset": "paper", "config": "ideal",
                "duration": {"value": 0.3, "unit": "s"},
                "sample_rate": {"value": 300, "unit": "Hz"}}
    path = write(tmp_path / "s.yaml", scenario)
    line = refused(capsys, "run", path, "--backend", "linear", "--out", tmp_path / "o",
                   match=r"'sample_rate' 300 Hz")
    suggested = float(re.search(r"e\.g\. (\S+) Hz", line).group(1))
    write(path, with_change(scenario, "sample_rate.value", suggested))
    assert load_scenario(path).steps_per_sample == 3
    # the controller's own rate check suggests the same way
    ctl = write(tmp_path / "c.yaml", with_change(PID, "rate.value", 300))
    scenario_cl = {**scenario, "sample_rate": {"value": 1000, "unit": "Hz"},
                   "controller": str(ctl)}
    line = refused(capsys, "run", write(path, scenario_cl), "--backend", "linear",
                   "--out", tmp_path / "o", match=r"controller.*300 Hz")
    suggested = float(re.search(r"e\.g\. (\S+) Hz", line).group(1))
    write(ctl, with_change(PID, "rate.value", suggested))
    assert load_scenario(path).controller.steps_per_sample(0.001) == 3


def test_a_bad_controller_file_is_one_line_at_the_process_edge(tmp_path):
    path = write(tmp_path / "c.yaml", with_change(STATE_SPACE, "state_space.A",
                                                  [[float("nan")]]))
    assert "state_space.A[0][0]" in one_line(run_cli("design", path))


# ---------------------------------------------------------------------------------------
# sweep files
# ---------------------------------------------------------------------------------------
SCENARIO = """\
name: short
preset: paper
config: rig
duration: {value: 0.2, unit: s}
sample_rate: {value: 100, unit: Hz}
inputs:
  - {channel: pitch, signal: step, amplitude: {value: 5, unit: deg}}
"""
VARY = 'servo.kp: {distribution: uniform, low: -10, high: 10, unit: "%"}\n'


def sweep_file(tmp_path: Path, vary: str = VARY, *, runs: int = 4, extra: str = "") -> Path:
    (tmp_path / "short.yaml").write_text(SCENARIO)
    return write(tmp_path / "sweep.yaml", textwrap.dedent(f"""\
        name: t
        scenario: short.yaml
        runs: {runs}
        chunk: 2
        vary:
        """) + textwrap.indent(vary, "  ") + extra)


def test_a_grid_of_1e12_points_is_refused_before_sampling(tmp_path, capsys):
    path = sweep_file(tmp_path, "servo.kp: {distribution: grid, low: -10, high: 10, "
                                "n: 1000000000000, unit: '%'}\n")
    refused_quickly(capsys, "sweep", path, "--out", tmp_path / "o",
                    match=r"'vary\.servo\.kp\.n' is 1000000000000; .* from 1 to 10000000")


def test_a_table_too_large_to_draw_is_refused(tmp_path, capsys):
    vary = VARY + "fin.bias: {distribution: normal, mean: 0, std: 0.3, unit: deg}\n"
    path = sweep_file(tmp_path, vary, runs=10_000_000)
    line = refused_quickly(capsys, "sweep", path, "--out", tmp_path / "o",
                           match=r"'runs' is 10000000: with 5 sampled columns")
    most = int(re.search(r"at most (\d+) runs", line).group(1))
    path = sweep_file(tmp_path, vary, runs=most)
    from finrocket_sim.runs.sweep import load_sweep  # the file is accepted at that count

    assert load_sweep(path).runs == most


def test_kept_trajectories_too_large_to_hold_are_refused_and_the_fix_works(tmp_path, capsys):
    from finrocket_sim.runs.sweep import load_sweep

    keep = "keep: {what: trajectories, downsample: 1}\n"
    path = sweep_file(tmp_path, runs=2_000_000, extra=keep)
    line = refused_quickly(capsys, "sweep", path, "--out", tmp_path / "o",
                           match=r"'keep' keeps \d+ MiB of trajectories .* more than 1024 MiB")
    down = int(re.search(r"raise 'keep.downsample' to at least (\d+)", line).group(1))
    path = sweep_file(tmp_path, runs=2_000_000, extra=keep.replace("1}", f"{down}}}"))
    assert load_sweep(path).downsample == down


def test_a_controller_slower_than_the_run_is_refused(tmp_path, capsys):
    ctl = write(tmp_path / "slow.yaml", with_change(PID, "rate.value", 0.5))  # 2 s period
    scenario = write(tmp_path / "cl.yaml", textwrap.dedent(f"""\
        name: cl
        preset: paper
        config: rig
        duration: {{value: 1, unit: s}}
        sample_rate: {{value: 100, unit: Hz}}
        controller: {ctl}
        references:
          - {{track: pitch, signal: step, amplitude: {{value: 5, unit: deg}}}}
        """))
    path = write(tmp_path / "sweep.yaml", f"name: t\nscenario: {scenario}\nruns: 2\n"
                                          f"vary:\n  {VARY}")
    refused(capsys, "sweep", path, "--out", tmp_path / "o",
            match=r"controller has a period of 2 s, longer than the scenario \(1 s\)")


@pytest.mark.parametrize("vary, match", [
    ("servo.kp: {distribution: normal, mean: 0, std: -1, unit: '%'}",
     r"'vary\.servo\.kp\.std' is -1 %; it must be a finite number from 0 to"),
    ("servo.kp: {distribution: normal, mean: 1e300, std: 1, unit: '%'}",
     r"'vary\.servo\.kp\.mean' is 1e\+300 %"),
    ("servo.kp: {distribution: normal, mean: .nan, std: 1, unit: '%'}",
     r"'vary\.servo\.kp\.mean' is nan"),
    ("gimbal.pitch.damping: {distribution: lognormal, median: 1e-4, sigma: 1000, unit: N m s/rad}",
     r"'vary\.gimbal\.pitch\.damping\.sigma' is 1000; .* > 0 and <= 5"),
    ("gimbal.pitch.damping: {distribution: lognormal, median: -1e-4, sigma: 1, unit: N m s/rad}",
     r"'vary\.gimbal\.pitch\.damping\.median' is -0\.0001 N m s/rad; .* > 0"),
    ("servo.kp: {distribution: truncated_normal, mean: 0, std: 1, low: 30, high: 40, unit: '%'}",
     r"'vary\.servo\.kp' keeps .* of its normal between low and high .* at least 1e-06"),
    ("servo.kp: {distribution: truncated_normal, mean: 50, std: 0, low: -1, high: 1, unit: '%'}",
     r"std 0 and mean 50 % outside"),
    ("servo.kp: {distribution: uniform, low: 3, high: 3, unit: '%'}", r"needs low < high"),
    ("servo.kp: {distribution: grid, low: 5, high: -5, n: 3, unit: '%'}", r"needs low < high"),
    ("controller.delay: {distribution: uniform, low: 0, high: 1e9, unit: ms}",
     r"'vary\.controller\.delay\.high' is 1e\+09 ms"),
    ("servo.kp: {distribution: list, values: [1, .inf], unit: '%'}",
     r"'vary\.servo\.kp\.values\[1\]' is inf"),
])
def test_a_degenerate_or_overflowing_distribution_is_one_line(tmp_path, capsys, vary, match):
    path = sweep_file(tmp_path, vary + "\n")
    if "controller.delay" in vary:  # a closed-loop scenario
        path = write(path, path.read_text().replace(
            "scenario: short.yaml", f"scenario: {REPO / 'scenarios' / 'lqr_pitch_step.yaml'}"))
    refused(capsys, "sweep", path, "--out", tmp_path / "o", match=match)


def test_the_value_a_distribution_message_suggests_is_accepted(tmp_path, capsys):
    from finrocket_sim.runs.sweep import load_sweep

    path = sweep_file(tmp_path, "servo.kp: {distribution: uniform, low: 3, high: 3, "
                                "unit: '%'}\n")
    line = refused(capsys, "sweep", path, "--out", tmp_path / "o", match="low < high")
    fix = re.search(r"give (distribution: list, values: \[.*\])\)", line).group(1)
    path = sweep_file(tmp_path, f"servo.kp: {{{fix}, unit: '%'}}\n")
    assert load_sweep(path).variations[0].args["values"] == (0.03,)


@pytest.mark.parametrize("extra, vary, match", [
    ("keep: {what: metrics, downsampel: 3}\n", VARY, r"unknown key 'keep\.downsampel'"),
    ("metrics: {axes: [pitch], axs: [yaw]}\n", VARY, r"unknown key 'metrics\.axs'"),
    ("", "servo.kp: {distribution: uniform, low: -1, high: 1, unit: '%', hihg: 2}\n",
     r"unknown key 'vary\.servo\.kp\.hihg'"),
    ("description: [not, text]\n", VARY, r"'description' is"),
])
def test_a_typo_at_any_depth_of_a_sweep_file_is_refused(tmp_path, capsys, extra, vary, match):
    refused(capsys, "sweep", sweep_file(tmp_path, vary, extra=extra), "--out", tmp_path / "o",
            match=match)


def test_a_typo_inside_a_closed_loop_sweeps_targets_is_refused(tmp_path, capsys):
    path = write(tmp_path / "cl.yaml", textwrap.dedent(f"""\
        name: cl
        scenario: {REPO / 'scenarios' / 'lqr_pitch_step.yaml'}
        runs: 2
        targets:
          settling_time: {{value: 2, unit: s, nte: x}}
        vary:
          {VARY}"""))
    refused(capsys, "sweep", path, "--out", tmp_path / "o",
            match=r"unknown key 'targets\.settling_time\.nte'")
    write(path, path.read_text().replace("settling_time: {value: 2, unit: s, nte: x}",
                                         "setling_time: {value: 2, unit: s}"))
    refused(capsys, "sweep", path, "--out", tmp_path / "o",
            match=r"unknown key 'targets\.setling_time'")


@pytest.fixture
def half_done(tmp_path, capsys):
    """A sweep of 3 chunks interrupted after its first two: (sweep file, --out folder)."""
    from finrocket_sim.runs.sweep import execute, load_sweep

    path = sweep_file(tmp_path, runs=6)
    sw = load_sweep(path)
    out = tmp_path / "o"

    def stop(done, total, elapsed):
        if done >= 4:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        execute(sw, sw.scenario(), out, nthread=1, progress=stop)
    assert len(list((out / "chunks").glob("chunk_*.npz"))) == 2
    return path, out


def _resume(capsys, path, out, **kw):
    return cli(capsys, "sweep", path, "--out", out, "--threads", "1", "--no-plots", "--json",
               *(["--resume"] if kw.get("resume", True) else []))


@pytest.mark.parametrize("damage", ["garbage", "empty", "a list"])
@pytest.mark.parametrize("resume", [True, False])
def test_a_corrupt_manifest_is_named_and_removing_it_works(half_done, capsys, damage, resume):
    path, out = half_done
    man = out / "manifest.json"
    man.write_text({"garbage": '{"digest": ', "empty": "", "a list": "[1, 2]"}[damage])
    line = refused(capsys, "sweep", path, "--out", out, *(["--resume"] if resume else []),
                   match=rf"{re.escape(str(man))}: is not a .*sweep manifest")
    assert "2 finished chunk(s)" in line and "remove it" in line
    assert len(list((out / "chunks").glob("chunk_*.npz"))) == 2  # nothing dropped unasked
    man.unlink()  # the fix
    code, _, err = _resume(capsys, path, out, resume=False)
    assert code == 0, err


def test_resume_without_a_manifest_keeps_the_chunks_and_says_so(half_done, capsys):
    path, out = half_done
    (out / "manifest.json").unlink()
    line = refused(capsys, "sweep", path, "--out", out, "--resume",
                   match=r"manifest\.json: is missing, so the 2 finished chunk\(s\)")
    assert "run without --resume" in line
    assert len(list((out / "chunks").glob("chunk_*.npz"))) == 2
    code, text, err = _resume(capsys, path, out, resume=False)  # the fix
    assert code == 0, err


@pytest.mark.parametrize("damage", ["garbage", "cut", "other runs", "a stray name"])
def test_resume_over_a_corrupt_chunk_names_it_and_removing_it_works(half_done, capsys, damage):
    path, out = half_done
    chunk = out / "chunks" / "chunk_000001.npz"
    if damage == "garbage":
        chunk.write_bytes(b"\x00" * 100)
    elif damage == "cut":
        chunk.write_bytes(chunk.read_bytes()[:200])
    elif damage == "other runs":
        with np.load(chunk) as z:
            arrays = {k: z[k] for k in z.files}
        np.savez(chunk, **{**arrays, "runs": arrays["runs"] + 1})
    else:
        chunk = out / "chunks" / "chunk_7.npz"
        chunk.write_bytes(b"")
    line = refused(capsys, "sweep", path, "--out", out, "--resume",
                   match=rf"{re.escape(str(chunk))}: ")
    assert "remove it" in line
    chunk.unlink()
    code, text, err = _resume(capsys, path, out)
    assert code == 0, err
    import json

    summary = json.loads(text)
    assert summary["chunks_resumed"] == (2 if damage == "a stray name" else 1)


def test_a_bad_sweep_is_one_line_at_the_process_edge(tmp_path):
    path = sweep_file(tmp_path, "servo.kp: {distribution: grid, low: -10, high: 10, "
                                "n: 1000000000000, unit: '%'}\n")
    assert "vary.servo.kp.n" in one_line(run_cli("sweep", path, "--out", tmp_path / "o"))


# ---------------------------------------------------------------------------------------
# rig logs for identification and replay
# ---------------------------------------------------------------------------------------
def rig_log(path: Path, times) -> Path:
    cols = list(LOG_REQUIRED)
    units = ", ".join(f"{c}={COLUMN_UNITS[c]}" for c in cols)
    head = ["# format: finrocket-rig-log 1", "# rig_id: t", "# air_speed_m_s: 13",
            "# sample_rate_hz: 100", "# software_version: t", "# synthetic: true",
            f"# units: {units}", ",".join(cols)]
    rows = [",".join([f"{t:.6f}", *["0"] * (len(cols) - 1)]) for t in times]
    path.write_text("\n".join(head + rows) + "\n")
    return path


@pytest.mark.parametrize("command", [["identify", "--params", "fins.lift_slope"],
                                     ["rig", "replay"]], ids=" ".join)
def test_a_log_spanning_a_million_seconds_in_a_dozen_rows_is_refused(tmp_path, capsys,
                                                                     command):
    log = rig_log(tmp_path / "long.csv", np.linspace(0.0, 1e6, 12))
    refused_quickly(capsys, *command, log, "--out", tmp_path / "o",
                    match=rf"{re.escape(str(log))}, line \d+, column 't_s': the log spans "
                          r"1e\+06 s.*at most 3600 s")


def test_identification_takes_a_log_of_at_most_ten_minutes(tmp_path, capsys):
    log = rig_log(tmp_path / "long.csv", np.linspace(0.0, 1000.0, 12))
    refused_quickly(capsys, "identify", log, "--params", "fins.lift_slope", "--out",
                    tmp_path / "o", match=r"the log spans 1000 s; identification takes at "
                                          r"most 600 s")


@pytest.mark.parametrize("command", [["identify", "--params", "fins.lift_slope"],
                                     ["rig", "replay"]], ids=" ".join)
def test_a_device_is_not_a_log(tmp_path, capsys, command):
    refused_quickly(capsys, *command, "/dev/zero", "--out", tmp_path / "o",
                    match=r"^finrocket-sim: error: /dev/zero")


def test_a_log_of_200_mb_is_refused_before_it_is_read(tmp_path, capsys):
    log = tmp_path / "big.csv"
    with open(log, "wb") as f:  # sparse: no 200 MB written
        f.truncate(200 * 2**20)
    refused_quickly(capsys, "identify", log, "--params", "fins.lift_slope", "--out",
                    tmp_path / "o", match=r"is 200\.0 MiB; allowed: at most 32 MiB, the "
                                          r"largest log this reader takes")


def test_a_log_of_too_many_rows_is_refused_before_they_are_parsed(tmp_path, capsys):
    log = rig_log(tmp_path / "rows.csv", [0.0])
    with open(log, "a") as f:
        f.write("\n" * 600_000)
    refused_quickly(capsys, "identify", log, "--params", "fins.lift_slope", "--out",
                    tmp_path / "o", match=r"has 600010 lines; allowed: at most 500000 rows")


def test_a_bad_log_is_one_line_at_the_process_edge(tmp_path):
    log = rig_log(tmp_path / "long.csv", np.linspace(0.0, 1e6, 12))
    assert "the log spans" in one_line(run_cli("identify", log, "--params", "fins.lift_slope",
                                               "--out", tmp_path / "o"))


# ---------------------------------------------------------------------------------------
# linearize's operating point
# ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("args, match", [
    (["--euler", "0,90,0"], r"--euler: theta 90 deg is at or next to the 3-2-1 gimbal lock.*"
                            r"from -89 to 89 deg"),
    (["--euler", "0,-90,0"], r"theta -90 deg .* from -89 to 89 deg"),
    (["--euler", "0,89.5,0"], r"theta 89\.5 deg"),
    (["--command", "90,0,0,0"], r"--command: fin 1 at 90 deg is beyond the servo range of "
                                r"preset paper; allowed: -35 to 35 deg"),
    (["--command", "0,0,0,-36"], r"fin 4 at -36 deg"),
    (["--config", "rig", "--euler", "0,45,0"], r"pitch 45 deg is beyond the rig's pitch "
                                               r"travel.*-30 to 30 deg"),
    (["--euler", "0,90,0", "--trim-roll-rate", "100"], r"gimbal lock"),
])
def test_an_operating_point_out_of_range_is_one_line(tmp_path, capsys, args, match):
    refused(capsys, "linearize", *args, "--json", match=match)


def test_the_range_ends_linearize_names_are_accepted(capsys):
    for args in (["--euler", "0,89,0"], ["--euler", "0,-89,0"],
                 ["--command", "35,-35,35,-35"], ["--config", "rig", "--euler", "0,30,-30"]):
        code, out, err = cli(capsys, "linearize", *args, "--json")
        assert code == 0, err
        assert '"A_fd"' in out


def test_a_bad_operating_point_is_one_line_at_the_process_edge():
    assert "gimbal lock" in one_line(run_cli("linearize", "--euler", "0,90,0"))
