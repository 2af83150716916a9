"""The linear-validity envelope: a quick grid through the CLI, and its bookkeeping."""

from __future__ import annotations

import json

import pytest

from finrocket_sim.cli import main
from finrocket_sim.runs import envelope as E
from finrocket_sim.runs.runner import LinearBackend


def test_quick_envelope_cli(tmp_path, capsys):
    assert main(["envelope", "--quick", "--jobs", "2", "--out", str(tmp_path)]) == 0
    env = json.loads((tmp_path / "envelope.json").read_text())
    png = tmp_path / "envelope.png"
    assert 10_000 < png.stat().st_size < 300_000
    assert env["amplitudes_deg"] == list(E.QUICK_AMPLITUDES_DEG)
    assert env["speeds_m_s"] == list(E.QUICK_SPEEDS_M_S)
    assert env["runs"] == 2 * 2 * 2 * 2
    ideal = env["results"]["ideal"]
    rig = env["results"]["rig"]
    # small steps in ideal: the linear model holds; 20 deg pitch: large-angle effects
    for si in range(2):
        assert ideal["pitch"]["fit_pct"][si][0] > 99.0
        assert ideal["pitch"]["fit_pct"][si][1] < ideal["pitch"]["fit_pct"][si][0]
        assert ideal["roll"]["fit_pct"][si][0] > 99.0
    # rig: 2 deg average deflection is below the roll breakaway at both speeds
    assert rig["roll"]["stuck"][0][0] and rig["roll"]["stuck"][1][0]
    assert rig["roll"]["fit_pct"][0][0] is None
    # 20 deg at 16 m/s breaks away (the aerodynamic moment grows as V^2); 11 m/s does not
    assert not rig["roll"]["stuck"][1][1] and rig["roll"]["stuck"][0][1]
    assert env["boundary"]["rig"]["roll"]["11"]["stuck_amplitudes_deg"] == [2.0, 20.0]
    out = capsys.readouterr().out
    assert "friction holds roll still" in out and "wrote" in out


def test_step_scenario_rebuilds_the_linear_model_at_the_speed():
    sc = E.step_scenario("pitch", 4.0, 16.0, "ideal", duration_s=1.0)
    assert LinearBackend().model(sc).speed == pytest.approx(16.0)
    assert sc.config == "ideal" and sc.duration == 1.0


def test_boundary_and_findings_on_a_hand_made_grid():
    env = {"amplitudes_deg": [1.0, 10.0, 20.0], "speeds_m_s": [10.0, 20.0],
           "threshold_pct": 90.0,
           "results": {"rig": {"roll": {
               "fit_pct": [[None, None, 95.0], [None, 85.0, 60.0]],
               "stuck": [[True, True, False], [True, False, False]]}}}}
    b = E._boundary(env)["rig"]["roll"]
    assert b["10"]["first_amplitude_below_deg"] is None
    assert b["10"]["stuck_amplitudes_deg"] == [1.0, 10.0]
    assert b["20"]["amplitudes_below_deg"] == [10.0, 20.0] and b["20"]["min_fit_pct"] == 60.0
    env["boundary"] = E._boundary(env)
    (line,) = E.findings(env)
    assert "20 m/s: below 90 % at 10, 20 deg (min 60.0 %)" in line
    assert "10 m/s: <= 10 deg" in line and "20 m/s: <= 1 deg" in line


def test_the_batched_grid_is_the_runs_one_at_a_time():
    """The grid on the batch engine gives every point's figures exactly as its own serial
    run (the runner's one rig, a batch of one): the same physics steps in the same order."""
    kw = dict(amplitudes=(2.0, 20.0), speeds=(11.0, 16.0), duration_s=2.0, jobs=2)
    env = E.run_envelope(**kw)
    for cfg in env["configs"]:
        for ch in env["channels"]:
            r = env["results"][cfg][ch]
            for si, v in enumerate(env["speeds_m_s"]):
                for ai, a in enumerate(env["amplitudes_deg"]):
                    ref = E.envelope_point((ch, a, v, cfg, 2.0, "paper"))
                    for key in ("fit_pct", "stuck", "diverged", "linear_peak",
                                "nonlinear_peak"):
                        assert r[key][si][ai] == ref[key], (cfg, ch, v, a, key)
    assert env["steps"] == env["runs"] * 2000  # 2 s at 1 ms per run
