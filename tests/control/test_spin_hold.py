"""scenarios/lqr_spin_hold.yaml: the LQR spins the rig up to 720 deg/s and takes a 5 deg
pitch step while spinning; it runs on the linear model (which says it has no spin) and on
the nonlinear rig, which holds the step."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from finrocket_sim.runs.closed_loop import fly_scenario
from finrocket_sim.runs.scenario import load_scenario
from finrocket_sim.runs.tracking import tracking_summary

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def scenario():
    return load_scenario(ROOT / "scenarios" / "lqr_spin_hold.yaml")


def test_the_rig_holds_a_pitch_step_while_spinning(scenario):
    traj, _ = fly_scenario(scenario, "nonlinear")
    t, rate = traj.t, traj["phidot_deg_s"]
    theta, psi = traj["theta_deg"], traj["psi_deg"]
    spinning = t >= 4.5
    # the spin is held through the step: within 2 % of 720 deg/s from 4.5 s (the fins
    # reach it after 3.7 s at their limit), the roll loop's 2 % band
    assert np.all(np.abs(rate[spinning] - 720.0) <= 0.02 * 720.0), np.ptp(rate[spinning])
    # before the step pitch and yaw are held at 0 while the rocket spins up (0.5 deg:
    # 10 % of the step, IMU noise and the spin-up's transients well inside)
    before = (t >= 4.5) & (t < 5.0)
    assert np.max(np.abs(theta[before])) < 0.5 and np.max(np.abs(psi[before])) < 0.5
    fig = tracking_summary(traj)["pitch"]  # times from the step at 5 s
    assert fig["change_time_s"] == 5.0
    # the targets of the pitch step at rest (docs/control.md: 15 % overshoot, 2 % settling
    # within 2.0 s, steady-state error 0.2 deg) hold while spinning
    assert fig["overshoot_pct"] <= 15.0
    assert fig["settling_time_s"] is not None and fig["settling_time_s"] <= 2.0
    assert abs(fig["steady_state_error"]) <= 0.2
    # the yaw the spin couples in stays small: at most 30 % of the step
    after = t >= 5.0
    assert np.max(np.abs(psi[after])) <= 0.3 * 5.0


def test_the_linear_model_runs_and_says_it_has_no_spin(scenario):
    traj, _ = fly_scenario(scenario, "linear")
    notes = " ".join(traj.notes)
    assert "720 deg/s" in notes and "no spin" in notes and "roll resolution" in notes
    # it does spin its roll rate up (the roll channel is in the model) ...
    assert traj["phidot_deg_s"][-1] == pytest.approx(720.0, rel=0.02)
    # ... and its pitch misses the step: the resolver turns commands its plant does not
    # turn, which is what the note warns of (1 deg: far from the 5 deg step)
    assert abs(traj["theta_deg"][-1] - 5.0) > 1.0
    assert math.isfinite(float(np.max(np.abs(traj["theta_deg"]))))
