"""Sweeps: sampling, determinism across threads, chunks and workers, resume, agreement
with the one-run simulator."""

from __future__ import annotations

import textwrap
from pathlib import Path

import numpy as np
import pytest

from finrocket_sim.core.errors import UserError
from finrocket_sim.runs.runner import run_scenario
from finrocket_sim.runs.scenario import load_scenario
from finrocket_sim.runs.sweep import load_sweep, run_chunk, sample
from finrocket_sim.runs.sweep_run import chunk_ranges, execute

SCENARIO = """\
name: short_pitch
preset: paper
config: rig
duration: {value: 1, unit: s}
sample_rate: {value: 100, unit: Hz}
inputs:
  - channel: pitch
    signal: step
    amplitude: {value: 8, unit: deg}
"""


def _files(tmp_path: Path, vary: str, *, runs: int = 6, chunk: int = 3, extra: str = "") -> Path:
    (tmp_path / "short.yaml").write_text(SCENARIO)
    sweep = tmp_path / "sweep.yaml"
    sweep.write_text(textwrap.dedent(f"""\
        name: test_sweep
        scenario: short.yaml
        runs: {runs}
        seed: 7
        chunk: {chunk}
        vary:
        """) + textwrap.indent(textwrap.dedent(vary), "  ") + extra)
    return sweep


VARY = """\
servo.kp: {distribution: uniform, low: -20, high: 20, unit: "%"}
scale.fin_lift: {distribution: normal, mean: 1.0, std: 0.05}
fin.bias: {distribution: normal, mean: 0, std: 0.5, unit: deg}
"""


def test_same_seed_same_table_whatever_the_threads_and_chunks(tmp_path):
    tables = []
    for nthread, chunk in ((1, 3), (2, 3), (2, 4)):
        sw = load_sweep(_files(tmp_path, VARY, chunk=chunk))
        out = tmp_path / f"out_{nthread}_{chunk}"
        execute(sw, load_scenario(sw.scenario_path), out, nthread=nthread)
        tables.append((out / "results.csv").read_bytes())
    assert tables[0] == tables[1] == tables[2]
    rows = tables[0].decode().splitlines()
    assert len(rows) == 7 and rows[0].startswith("run,servo_kp [N m/rad],scale_fin_lift [-]")


def test_a_run_equals_the_one_rig_simulation_of_its_parameters(tmp_path):
    """Run i of a sweep is the scenario run on the preset with run i's values: the same
    attitude, bit for bit (the batch engine and the runner step the same physics)."""
    import dataclasses

    vary = "servo.kp: {distribution: list, values: [0.5], unit: N m/rad}\n"
    sw = load_sweep(_files(tmp_path, vary))
    scen = load_scenario(sw.scenario_path)
    res = run_chunk(sw, scen, np.array([0]), nthread=1)
    p = dataclasses.replace(scen.params, servo=dataclasses.replace(scen.params.servo, kp=0.5))
    ref = run_scenario(dataclasses.replace(scen, params=p), "nonlinear")
    from finrocket_sim.compare.stepinfo import step_info

    info = step_info(ref.t, ref["theta_deg"])
    assert res["metrics"][0, 0] == info.peak  # pitch_peak_deg
    assert res["metrics"][0, 5] == info.settling_time_s or (
        np.isnan(res["metrics"][0, 5]) and not np.isfinite(info.settling_time_s))


def test_distributions_are_what_they_say(tmp_path):
    sw = load_sweep(_files(tmp_path, """\
        air.density: {distribution: truncated_normal, mean: 1.2, std: 0.1, low: 1.15,
                      high: 1.3, unit: kg/m^3}
        servo.rate_limit: {distribution: grid, low: 400, high: 800, n: 3, unit: deg/s}
        gimbal.pitch.damping: {distribution: lognormal, median: 0.0001, sigma: 0.5, unit: N m s/rad}
        """, runs=3000))
    x = sample(sw, load_scenario(sw.scenario_path).params)
    assert x[:, 0].min() >= 1.15 and x[:, 0].max() <= 1.3
    # the grid's points in order, in SI (rad/s)
    np.testing.assert_allclose(x[:3, 1], np.radians([400, 600, 800]), rtol=1e-15)
    # median of 3000 lognormal draws: standard error ~ 1.25 sigma/sqrt(n) = 1.1 % in log
    assert abs(np.log(np.median(x[:, 2]) / 1e-4)) < 0.05


def test_resume_redoes_no_finished_chunk(tmp_path):
    sw = load_sweep(_files(tmp_path, VARY, runs=9, chunk=3))
    scen = load_scenario(sw.scenario_path)
    out = tmp_path / "out"

    def stop_after_two(done, total, elapsed):
        if done >= 6:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        execute(sw, scen, out, progress=stop_after_two)
    assert len(list((out / "chunks").glob("chunk_*.npz"))) == 2
    with pytest.raises(UserError, match="--resume"):
        execute(sw, scen, out)
    summary = execute(sw, scen, out, resume=True)
    assert summary["chunks_run"] == 1 and summary["chunks_resumed"] == 2
    whole = tmp_path / "whole"
    execute(sw, scen, whole)
    assert (out / "results.csv").read_bytes() == (whole / "results.csv").read_bytes()
    assert len(chunk_ranges(sw)) == 3


@pytest.mark.parametrize("vary, match", [
    ("fins.nonsense: {distribution: normal, mean: 1, std: 1}\n", "not a preset quantity"),
    ("servo.kp: {distribution: gauss, mean: 1, std: 1}\n", "distribution"),
    ("servo.kp: {distribution: normal, mean: 1, std: 1, unit: deg}\n", "allowed"),
    ("servo.kp: {distribution: uniform, low: 2, high: 1}\n", "low <= high"),
])
def test_bad_sweep_files_name_the_key(tmp_path, vary, match):
    with pytest.raises(UserError, match=match):
        load_sweep(_files(tmp_path, vary))


def test_an_unphysical_draw_is_refused_with_its_run(tmp_path):
    sw = load_sweep(_files(tmp_path, "gimbal.pitch.coulomb: {distribution: list, values: [1.0], "
                                     "unit: N m}\n"))
    with pytest.raises(UserError, match="run 0"):
        run_chunk(sw, load_scenario(sw.scenario_path), np.array([0]))
