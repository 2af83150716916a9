"""Closed-loop scenarios on both backends: the shipped ones meet their targets, the sampled-
data loop obeys linearity and the exact hold, the CLI runs them unchanged.

Independent truths: superposition (the linear plant and an unsaturated linear law), the
zero-order hold (sampling the same loop twice as often changes nothing at the controller
instants), `run_closed_loop` (the loop already checked against python-control's feedback),
the open-loop rig at its best for the roll spin-up.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from finrocket_sim.cli import main
from finrocket_sim.control.mixing import COMMAND_NAMES, mix
from finrocket_sim.core.trajectory import Trajectory
from finrocket_sim.runs import closed_loop
from finrocket_sim.runs.loop_checks import fastest_spin_up
from finrocket_sim.runs.runner import run_scenario, summarize
from finrocket_sim.runs.scenario import load_scenario, scenario_from_dict
from finrocket_sim.runs.tracking import settling_time

ROOT = Path(__file__).resolve().parents[2]
SCEN = ROOT / "scenarios"


def _doc(**kw) -> dict:
    d = {"name": "cl", "config": "ideal", "duration": {"value": 3, "unit": "s"},
         "controller": "../controllers/lqr.yaml",
         "references": [{"track": "pitch", "signal": "step",
                         "amplitude": {"value": 2, "unit": "deg"},
                         "start": {"value": 0.2, "unit": "s"}}]}
    d.update(kw)
    return d


def _sc(**kw):
    return scenario_from_dict(_doc(**kw), source="cl.yaml", base_dir=SCEN)


DIST = [{"channel": "yaw", "signal": "step", "amplitude": {"value": 1, "unit": "deg"},
         "start": {"value": 1, "unit": "s"}, "stop": {"value": 1.5, "unit": "s"}}]


def test_linear_closed_loop_scenario_is_run_closed_loop():
    sc = _sc()
    traj = run_scenario(sc, "linear")
    ref = closed_loop.run_closed_loop(sc.new_controller(), sc.params, "linear",
                                      sc.references, sc.duration)
    for col in ("theta_deg", "ref_theta_deg", "err_theta_deg", "U_theta_deg", "delta1_deg"):
        np.testing.assert_array_equal(traj[col], ref[col], err_msg=col)
    assert traj.backend == "linear" and traj.meta["closed_loop"]["controller"] == "lqr"


def test_disturbance_inputs_add_to_the_controller_command():
    """Linear plant, linear law, nothing saturates: (reference) + (disturbance) = (both)."""
    both = run_scenario(_sc(inputs=DIST), "linear")
    ref_only = run_scenario(_sc(), "linear")
    dist_only = run_scenario(_sc(inputs=DIST, references=[]), "linear")
    for col in ("theta_deg", "psi_deg", "U_psi_deg", "delta2_deg"):
        # round-off of three recursions of ~300 products
        np.testing.assert_allclose(both[col], ref_only[col] + dist_only[col], rtol=0,
                                   atol=1e-12, err_msg=col)
    # the applied command is the controller's (its channels mixed; the linear model does not
    # roll, so no roll resolution) plus the yaw pattern [0 1 0 -1] during the disturbance
    assert np.max(np.abs(dist_only["psi_deg"])) > 0.05  # the controller has work to do
    u = np.column_stack([dist_only[f"{n}_deg"] for n in COMMAND_NAMES])
    fins = np.column_stack([dist_only[f"delta{i}_deg"] for i in range(1, 5)])
    on = ((dist_only.t >= 1.0) & (dist_only.t < 1.5)).astype(float)
    np.testing.assert_allclose(fins - mix(u), np.outer(on, [0, 1, 0, -1]), atol=1e-12)


def test_faster_output_sampling_changes_nothing_at_the_controller_instants():
    slow, fast = (run_scenario(_sc(inputs=DIST, sample_rate={"value": r, "unit": "Hz"}),
                               "linear") for r in (100, 500))
    every = fast.t[::5]
    np.testing.assert_allclose(every, slow.t, atol=1e-12)
    for col in ("theta_deg", "psi_deg", "thetadot_deg_s", "U_theta_deg"):
        # the hold is exact: split 10 ms into 2 ms blocks, only round-off differs
        np.testing.assert_allclose(fast[col][::5], slow[col], rtol=0, atol=1e-10, err_msg=col)


def test_closed_loop_recording_is_the_same_run_and_records_poses():
    sc = _sc(inputs=DIST)
    from finrocket_sim.runs.runner import NonlinearBackend

    plain = NonlinearBackend().run(sc)
    traj, frames = NonlinearBackend().run_recording(sc, fps=10)
    for col in traj.names:
        np.testing.assert_array_equal(traj[col], plain[col], err_msg=col)
    assert len(frames) == 31 and frames.times[-1] == pytest.approx(3.0)  # 3 s at 10 fps, t = 0 too
    assert frames.qpos.shape[0] == 31 and np.any(frames.qpos[-1] != 0.0)


def test_lqr_pitch_step_meets_its_targets_and_makes_the_linear_model_predictive(tmp_path):
    """`finrocket-sim run scenarios/lqr_pitch_step.yaml --backend linear,nonlinear`: on
    `rig`, 2 % settling <= 2.0 s, overshoot <= 15 %, steady-state error <= 0.2 deg; the
    linear model fits the nonlinear pitch far better than in the open-loop paper step."""
    out = tmp_path / "lqr"
    assert main(["run", str(SCEN / "lqr_pitch_step.yaml"), "--out", str(out),
                 "--no-plots"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    nl = summary["backends"]["nonlinear"]["tracking"]["pitch"]
    assert nl["reference_final"] == 10.0 and nl["change_time_s"] == pytest.approx(0.5)
    # the design targets of docs/control.md (measured 1.08 s, 1.4 %, 0.011 deg)
    assert nl["settling_time_s"] <= 2.0
    assert nl["overshoot_pct"] <= 15.0
    assert abs(nl["steady_state_error"]) <= 0.2
    csv = Trajectory.read_csv(out / "nonlinear.csv")
    for col in ("ref_theta_deg", "err_theta_deg", "ref_phidot_deg_s", "U_theta_deg",
                "U_phi_deg", "imu_theta_deg"):
        assert col in csv, col
    fit_cl = summary["comparison"]["models"]["linear"]["pitch"]["theta_deg"]["nrmse_fit_pct"]
    open_loop = load_scenario(SCEN / "paper_pitch_step.yaml")
    s_ol = summarize(open_loop, {b: run_scenario(open_loop, b) for b in ("linear",
                                                                         "nonlinear")})
    fit_ol = s_ol["comparison"]["models"]["linear"]["pitch"]["theta_deg"]["nrmse_fit_pct"]
    print(f"\nNRMSE fit theta, linear vs nonlinear: closed loop {fit_cl:.1f} %, open loop "
          f"{fit_ol:.1f} %")
    # measured 97.7 % against 74.2 % (docs/control.md): 95 % is what "predictive" is taken
    # to mean, and 15 points is the least gain that still says closing the loop helped
    assert fit_cl >= 95.0 and fit_cl - fit_ol >= 15.0


def test_pid_pitch_step_tracks():
    sc = load_scenario(SCEN / "pid_pitch_step.yaml")
    s = summarize(sc, {"nonlinear": run_scenario(sc, "nonlinear")})
    nl = s["backends"]["nonlinear"]["tracking"]["pitch"]
    # the same targets as the LQR's (docs/control.md; measured 1.29 s, 0.009 deg)
    assert nl["settling_time_s"] <= 2.0 and abs(nl["steady_state_error"]) <= 0.2


def test_roll_rate_reaches_360_within_13_tenths_of_the_rigs_best_spin_up():
    """Within 5 % of 360 deg/s no later than 1.3 x the fastest open-loop spin-up (constant
    deflection, stall and friction included), and held within 5 % after."""
    sc = load_scenario(SCEN / "lqr_roll_rate.yaml")
    best_d, best_t = fastest_spin_up(sc.params, math.radians(360),
                                     np.radians(np.arange(15.0, 35.5, 1.0)))
    traj = run_scenario(sc, "nonlinear")
    t0 = sc.references[0].start
    m = traj.t >= t0
    err = np.abs(traj["phidot_deg_s"][m] - 360.0)
    t_cl = settling_time(traj.t[m], err, 0.05 * 360.0, t0)  # enters the band and stays
    print(f"\nfastest open-loop spin-up: {best_t:.3f} s at {math.degrees(best_d):.0f} deg; "
          f"closed loop within 5 %: {t_cl:.3f} s")
    assert t_cl is not None and t_cl <= 1.3 * best_t
    # the rig at its best is not at the servo's end stop: the lift stalls past 25 deg
    assert math.degrees(best_d) < 30.0
    s = summarize(sc, {"nonlinear": traj})["backends"]["nonlinear"]["tracking"]["roll"]
    assert abs(s["steady_state_error"]) < 0.02 * 360  # the 2 % band (measured 0.003 deg/s)


def test_gust_hold_keeps_the_attitude_and_the_linear_model_says_what_it_ignored():
    sc = load_scenario(SCEN / "lqr_gust_hold.yaml")
    lin, nl = run_scenario(sc, "linear"), run_scenario(sc, "nonlinear")
    assert any("gusts" in n for n in lin.notes)
    assert np.max(np.abs(lin["theta_deg"])) == 0.0  # no wind input, no reference
    # the gusts move the rocket (a 2 m/s cross-wind at 13 m/s is ~9 deg of incidence):
    # ten times the IMU's attitude noise (0.05 deg) and less than the incidence itself
    # (5 deg: the loop fights back); 3 s after the last gust ends (4.1 s) the loop has the
    # attitude back under 1 deg, what the turbulence (0.3 m/s, ~1.3 deg of incidence) leaves
    for col in ("theta_deg", "psi_deg"):
        assert 0.5 < np.max(np.abs(nl[col])) < 5.0, col
        assert np.max(np.abs(nl[col][nl.t >= 7.0])) < 1.0, col
    # the 2 m/s gust peaks reached the rig (turbulence adds or takes a few tenths)
    assert np.ptp(nl["wind_v_m_s"]) > 1.5 and np.ptp(nl["wind_w_m_s"]) > 1.5
