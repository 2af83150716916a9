"""The runner and the `run` command: paper scenarios on both backends, agreement, determinism."""

from __future__ import annotations

import json
import math
from pathlib import Path

import control
import numpy as np
import pytest

from finrocket_sim.cli import main
from finrocket_sim.compare.stepinfo import step_info
from finrocket_sim.core.trajectory import Trajectory
from finrocket_sim.linear import analysis
from finrocket_sim.linear.model import linear_model
from finrocket_sim.runs.runner import (
    Backend,
    LinearBackend,
    NonlinearBackend,
    run_scenario,
    summarize,
)
from finrocket_sim.runs.scenario import load_scenario

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios"
BASE_COLUMNS = ["t_s", "delta1_deg", "delta2_deg", "delta3_deg", "delta4_deg", "phi_deg",
                "theta_deg", "psi_deg", "phidot_deg_s", "thetadot_deg_s", "psidot_deg_s"]
NONLINEAR_EXTRA = ["p_deg_s", "q_deg_s", "r_deg_s", "fin1_deg", "fin2_deg", "fin3_deg",
                   "fin4_deg", "imu_p_deg_s", "imu_q_deg_s", "imu_r_deg_s", "imu_phi_deg",
                   "imu_theta_deg", "imu_psi_deg"]


def _header(path: Path) -> list[str]:
    return path.read_text().splitlines()[0].split(",")


@pytest.mark.parametrize("name,axis,plots", [("paper_pitch_step", "pitch", True),
                                             ("paper_yaw_step", "yaw", False),
                                             ("paper_roll_step", "roll", False)])
def test_paper_scenarios_run_on_both_backends(tmp_path, capsys, name, axis, plots):
    args = ["run", str(SCENARIOS / f"{name}.yaml"), "--out", str(tmp_path)]
    if not plots:
        args.append("--no-plots")
    assert main(args) == 0
    lin, non = _header(tmp_path / "linear.csv"), _header(tmp_path / "nonlinear.csv")
    assert lin == BASE_COLUMNS
    assert non[:len(BASE_COLUMNS)] == BASE_COLUMNS and set(NONLINEAR_EXTRA) <= set(non)
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["scenario"] == name and summary["config"] == "rig"
    duration = 30.0 if axis == "roll" else 13.0
    for backend in ("linear", "nonlinear"):
        a = summary["backends"][backend]["axes"][axis]
        assert a["excited"] is True
        assert a["signal"] == {"pitch": "theta_deg", "yaw": "psi_deg",
                               "roll": "phidot_deg_s"}[axis]  # roll: the rate
        for key in ("peak", "steady_state", "rise_time_s", "settling_time_s"):
            assert key in a
        others = [x for x in ("pitch", "yaw", "roll") if x != axis]
        assert all(not summary["backends"][backend]["axes"][o]["excited"] for o in others)
        traj = Trajectory.read_csv(tmp_path / f"{backend}.csv")
        assert traj.t[-1] == pytest.approx(duration) and len(traj) == round(duration * 100) + 1
    comp = summary["comparison"]
    assert comp["reference"] == "nonlinear"
    assert comp["models"]["linear"][axis][a["signal"]]["nrmse_fit_pct"] is not None
    if plots:
        for png in ("pitch.png", "yaw.png", "roll.png", "inputs.png"):
            assert (tmp_path / png).stat().st_size > 10_000
    out = capsys.readouterr().out
    assert "linear vs nonlinear" in out


def test_linear_pitch_step_agrees_with_analyze():
    """Paper pitch input u = 8 deg on U_theta: the per-unit step information times 8 deg."""
    s = load_scenario(SCENARIOS / "paper_pitch_step.yaml",
                      overrides={"duration": {"value": 40, "unit": "s"}})
    traj = run_scenario(s, "linear")
    info = analysis.step_information(linear_model(s.params))["pitch"]
    u_deg = 8.0
    ours = step_info(traj.t, traj["theta_deg"], y_final=info.dc_gain * u_deg)
    # analyze's step information comes from python-control on its automatic time grid
    # (about 0.09 s here): agreement within one of its grid steps
    grid = 40.0 / 285 * 0.64  # ~0.09 s
    assert ours.peak == pytest.approx(info.peak * u_deg, rel=3e-3)
    assert ours.peak_time_s == pytest.approx(info.peak_time_s, abs=grid)
    assert ours.settling_time_s == pytest.approx(info.settling_time_s, abs=grid)
    assert ours.rise_time_s == pytest.approx(info.rise_time_s, abs=grid)
    # against the same channel's continuous step response on a fine grid: tight (the ZOH
    # discretisation of a constant input is exact; what is left is the 10 ms sampling)
    t_fine = np.linspace(0.0, 40.0, 40_001)
    fine = control.step_info(linear_model(s.params).channel("pitch"), T=t_fine,
                             SettlingTimeThreshold=0.02)
    assert abs(ours.peak) == pytest.approx(fine["Peak"] * u_deg, rel=1e-4)
    assert ours.settling_time_s == pytest.approx(fine["SettlingTime"], abs=0.011)
    assert ours.rise_time_s == pytest.approx(fine["RiseTime"], abs=0.011)
    # and the 13 s scenario's summary reports the same peak (it does not settle in 13 s)
    short = load_scenario(SCENARIOS / "paper_pitch_step.yaml")
    summ = summarize(short, {"linear": run_scenario(short, "linear")})
    assert summ["backends"]["linear"]["axes"]["pitch"]["peak"] == pytest.approx(ours.peak,
                                                                                rel=1e-12)


def _fit(scenario) -> tuple[float, dict]:
    trajs = {"linear": run_scenario(scenario, "linear"),
             "nonlinear": run_scenario(scenario, "nonlinear")}
    summ = summarize(scenario, trajs)
    return summ["comparison"]["models"]["linear"]["pitch"]["theta_deg"]["nrmse_fit_pct"], summ


def test_ideal_backends_agree_at_8deg_and_differ_at_30deg():
    # lead's measurement ~95.8 % (closed-form linear model); small angles: tight
    s8 = load_scenario(SCENARIOS / "paper_pitch_step.yaml", overrides={"config": "ideal"})
    fit8, _ = _fit(s8)
    assert fit8 >= 95.0
    # at 30 deg the pitch angle peaks near 50 deg: the small-angle model is visibly off
    s30 = load_scenario(SCENARIOS / "pitch_step_30deg.yaml")
    fit30, summ = _fit(s30)
    assert fit30 < 60.0
    peaks = {b: summ["backends"][b]["axes"]["pitch"]["peak"] for b in ("linear", "nonlinear")}
    assert abs(peaks["nonlinear"] - peaks["linear"]) > 2.0  # deg


def test_same_seed_gives_identical_bytes(tmp_path):
    """The gusty scenario: rig config (IMU noise) and seeded turbulence."""
    scen = str(SCENARIOS / "gusty_pitch.yaml")
    for run in ("a", "b"):
        assert main(["run", scen, "--out", str(tmp_path / run), "--no-plots"]) == 0
    for backend in ("linear", "nonlinear"):
        a = (tmp_path / "a" / f"{backend}.csv").read_bytes()
        b = (tmp_path / "b" / f"{backend}.csv").read_bytes()
        assert a == b
    s = load_scenario(scen, overrides={"seed": 8})
    other = run_scenario(s, "nonlinear")
    first = Trajectory.read_csv(tmp_path / "a" / "nonlinear.csv")
    assert not np.allclose(other["imu_q_deg_s"], first["imu_q_deg_s"])


def test_linear_backend_reports_ignored_wind():
    s = load_scenario(SCENARIOS / "gusty_pitch.yaml")
    lin = run_scenario(s, "linear")
    assert any("wind varies in time" in n and "mean air speed" in n for n in lin.notes)
    assert any("lateral/vertical wind" in n for n in lin.notes)
    assert lin.meta["air_speed_m_s"] == pytest.approx(s.mean_air_speed())
    assert s.mean_air_speed() > s.wind.speed  # the +1.5 m/s step from 4 s
    non = run_scenario(s, "nonlinear")
    # the nonlinear rig feels the lateral gust (yaw) that the linear model cannot
    assert np.max(np.abs(non["psi_deg"])) > 0.1
    assert np.max(np.abs(lin["psi_deg"][s.times() < 5.0])) == 0.0
    np.testing.assert_allclose(non["air_speed_m_s"][s.times() < 1.0].mean(), 13.2, atol=0.3)
    assert non["theta_deg"][0] == pytest.approx(2.0) and lin["theta_deg"][0] == pytest.approx(2.0)
    summ = summarize(s, {"linear": lin, "nonlinear": non})
    assert summ["backends"]["linear"]["notes"] == list(lin.notes)


def test_backend_protocol_and_strip_matched_model():
    assert isinstance(LinearBackend(), Backend) and isinstance(NonlinearBackend(), Backend)
    s = load_scenario(SCENARIOS / "analysis_pitch_step.yaml")

    class Scaled:
        name = "scaled"

        def run(self, scenario, *, progress=None):
            t = LinearBackend().run(scenario)
            return Trajectory(backend=self.name, scenario=scenario.name,
                              columns={k: 2 * v if k != "t_s" else v
                                       for k, v in t.columns.items()})

    assert isinstance(Scaled(), Backend)
    tr = run_scenario(s, Scaled())
    closed = run_scenario(s, LinearBackend())
    np.testing.assert_allclose(tr["theta_deg"], 2 * closed["theta_deg"])
    strips = run_scenario(s, LinearBackend(n_strips=s.params.body.n_strips))
    assert strips.meta["body_integrals"] == f"{s.params.body.n_strips}_strips"
    assert closed.meta["body_integrals"] == "closed_form"
    # the strip sums differ from the closed form by a 1/N^2 term in L2 only
    assert 0 < np.max(np.abs(strips["theta_deg"] - closed["theta_deg"])) < 0.01
    # the progress callback runs from 0 to 1
    seen = []
    LinearBackend().run(s, progress=seen.append)
    assert seen[0] == 0.0 and seen[-1] == 1.0


def test_trajectory_csv_round_trip(tmp_path):
    t = np.arange(5) * 0.01
    tr = Trajectory(backend="x", scenario="s", columns={
        "t_s": t, "theta_deg": np.array([0.0, -0.0, 1 / 3, 1e-20, -12.5]),
        "phidot_deg_s": np.ones(5), "air_speed_m_s": np.full(5, 13.2)})
    assert tr.unit("theta_deg") == "deg" and tr.unit("phidot_deg_s") == "deg/s"
    assert tr.unit("air_speed_m_s") == "m/s" and tr.unit("t_s") == "s"
    np.testing.assert_allclose(tr.si("theta_deg"), np.radians(tr["theta_deg"]))
    path = tr.write_csv(tmp_path / "x.csv")
    text = path.read_text()
    assert text.splitlines()[0] == "t_s,theta_deg,phidot_deg_s,air_speed_m_s"
    assert "-0," not in text and "0.333333333" in text
    back = Trajectory.read_csv(path)
    assert back.names == tr.names and back.backend == "x"
    np.testing.assert_allclose(back["theta_deg"], tr["theta_deg"], rtol=1e-9)
    with pytest.raises(KeyError, match="has no column 'psi_deg'"):
        tr["psi_deg"]
    with pytest.raises(ValueError, match="t_s"):
        Trajectory(backend="x", scenario="s", columns={"a": t})


def test_diverged_run_exits_1(tmp_path, capsys, monkeypatch):
    from finrocket_sim.nonlinear import simulator

    real_step = simulator.RigSimulator.step

    def step(self, fins=None, nstep=1):
        real_step(self, fins, nstep)
        if self.time > 0.5:
            raise simulator.SimulationDiverged(f"non-finite state at t = {self.time:.4f} s")

    monkeypatch.setattr(simulator.RigSimulator, "step", step)
    code = main(["run", str(SCENARIOS / "table_roll.yaml"), "--out", str(tmp_path),
                 "--no-plots"])
    assert code == 1
    err = capsys.readouterr().err
    assert "check failed: the run diverged" in err
    assert "scenario 'table_roll', nonlinear backend (ideal): non-finite state at t = 0.5" in err


def test_roll_rate_in_summary_is_the_rate():
    s = load_scenario(SCENARIOS / "analysis_roll_step.yaml")
    lin = run_scenario(s, "linear")
    summ = summarize(s, {"linear": lin})
    roll = summ["backends"]["linear"]["axes"]["roll"]
    dc = analysis.step_information(linear_model(s.params))["roll"].dc_gain  # rad/s per rad
    # 1 deg on U_phi: steady rate dc * 1 deg [deg/s]. The summary's steady state is the mean
    # over the last 10 % (36-40 s); with the roll time constant 1/p = 5.6 s the rate there
    # is still short of its final value by e^(-36/5.6) ~ 1.6e-3: hence rel=2e-3
    assert roll["steady_state"] == pytest.approx(dc * 1.0, rel=2e-3)
    assert math.isfinite(roll["settling_time_s"])
