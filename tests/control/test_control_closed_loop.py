"""Closed-loop runs against python-control's own closed loop, the nonlinear rig against the
linear model, and the shipped controllers against their targets on the rig."""

from __future__ import annotations

import math
from pathlib import Path

import control
import numpy as np
import pytest

from finrocket_sim.compare.stepinfo import step_info
from finrocket_sim.control.files import load_controller
from finrocket_sim.linear.discrete import zoh
from finrocket_sim.linear.model import linear_model
from finrocket_sim.params import load_preset
from finrocket_sim.runs.closed_loop import run_closed_loop
from finrocket_sim.runs.scenario import ReferenceTerm

ROOT = Path(__file__).resolve().parents[2]
P = load_preset("paper")


def _ref(target, signal, amplitude, **kw):
    return ReferenceTerm(target=target, signal=signal, amplitude=amplitude, **kw)


def _lqr():
    return load_controller(ROOT / "controllers" / "lqr.yaml", P)


def test_linear_closed_loop_equals_python_control_feedback():
    """The same ZOH plant (all 12 states) and the controller's LTI form, closed with
    control.feedback (positive: the controller's output is the command as it is) and
    driven through the reference path: forced_response must give the runner's theta."""
    ctl = _lqr()
    dt, amp = ctl.dt, math.radians(5.0)
    run = run_closed_loop(ctl, P, "linear", [_ref("theta", "step", amp)], 3.0)
    m = linear_model(P)
    ad, bd = zoh(m.A, m.B, dt)
    from finrocket_sim.control.mixing import MIX

    sel = np.zeros((6, 12))
    for i, k in enumerate((6, 7, 8, 9, 10, 11)):  # phi..psidot in the paper's order
        sel[i, k] = 1.0
    plant = control.ss(ad, bd @ MIX, sel, np.zeros((6, 3)), dt)
    k = ctl.law.lti()
    k_y, k_r = k[:, :6], k[:, 6:]
    loop = control.feedback(plant, k_y, sign=1)
    t = run.t
    r = np.zeros((3, t.size))
    r[0] = amp
    y = control.forced_response(loop * k_r, T=t, U=r).outputs[1]
    # exact arithmetic on both sides; the difference is round-off of two realisations
    np.testing.assert_allclose(run["theta_deg"], np.degrees(y), rtol=0, atol=1e-9)


def test_ideal_rig_follows_the_linear_closed_loop_for_a_small_step():
    """1 deg and 0.2 deg pitch steps on the `ideal` MuJoCo rig and on the linear model.
    Measured: the largest difference is 5.9e-5 (1 deg) and 5.5e-5 (0.2 deg) of the step.
    Most of it does not depend on the amplitude: the body's 16 strips against the linear
    model's closed-form integrals (1.5e-3 in the A entries they feed, docs/model.md); the
    rest grows with it: the rig's own nonlinearity (sin, the exact local flow angle)."""
    rel = []
    for amp_deg in (1.0, 0.2):
        refs = [_ref("theta", "step", math.radians(amp_deg), start=0.1)]
        lin = run_closed_loop(_lqr(), P, "linear", refs, 3.0)
        rig = run_closed_loop(_lqr(), P, "ideal", refs, 3.0)
        rel.append(np.max(np.abs(lin["theta_deg"] - rig["theta_deg"])) / amp_deg)
        assert np.max(np.abs(rig["psi_deg"])) < 1e-9 * amp_deg  # pitch does not leak
    assert max(rel) < 2e-4  # three times the measured 5.9e-5: a model difference, no more
    # the part that grows with the amplitude is small against the part that does not
    # (the nonlinearity is second order: 5 times the step, 1.08 times the relative gap)
    assert rel[1] < rel[0] < 1.3 * rel[1]


def test_lqr_pitch_step_on_the_rig_meets_its_targets():
    """10 deg pitch reference on `rig` (friction, servo, slew, stall, IMU noise): 2 %
    settling <= 2.0 s, overshoot <= 15 %, steady-state error <= 0.2 deg."""
    run = run_closed_loop(_lqr(), P, "rig", [_ref("theta", "step", math.radians(10),
                                                  start=0.5)], 5.0)
    m = run.t >= 0.5
    info = step_info(run.t[m] - 0.5, run["theta_deg"][m], y_final=10.0)
    # the design targets of docs/control.md (measured: 1.08 s, 1.4 %, 0.011 deg)
    assert info.settling_time_s <= 2.0
    assert info.overshoot_pct <= 15.0
    tail = run.t >= 4.0
    assert abs(np.mean(run["err_theta_deg"][tail])) <= 0.2


@pytest.mark.parametrize("name", ["lqr", "pid"])
def test_roll_rate_reference_against_the_bearing_friction(name):
    """360 deg/s roll-rate reference on `rig`: the roll bearing's breakaway torque needs
    about 15 deg of average fin deflection, far more than the linear model's 3 deg; the
    integrator must find it (and anti-windup keep it sane at the 25 deg fin limit)."""
    ctl = load_controller(ROOT / "controllers" / f"{name}.yaml", P)
    run = run_closed_loop(ctl, P, "rig", [_ref("phidot", "step", math.radians(360),
                                               start=0.5)], 6.0)
    tail = run.t >= 5.0
    # within the 2 % band the roll target of docs/control.md uses (measured: 0.2 deg/s)
    assert abs(np.mean(run["err_phidot_deg_s"][tail])) < 0.02 * 360
    # the pitch and yaw loops, resolved by the roll angle, hold the rocket level (1 deg:
    # a tenth of the pitch step the same loops are asked to follow)
    assert np.max(np.abs(run["theta_deg"])) < 1.0 and np.max(np.abs(run["psi_deg"])) < 1.0


def test_reference_signals():
    t = np.arange(0, 3.0, 0.5)
    assert list(_ref("theta", "step", 1.0, start=1.0, stop=2.0).values(t)) == [0, 0, 1, 1, 0, 0]
    assert list(_ref("theta", "ramp", 2.0, start=0.5, duration=1.0).values(t)) == \
        [0, 0, 1, 2, 2, 2]
    assert list(_ref("phidot", "doublet", 1.0, start=0.5, width=0.5).values(t)) == \
        [0, 1, -1, 0, 0, 0]
    with pytest.raises(ValueError, match="tracks one of"):
        _ref("q", "step", 1.0)
    with pytest.raises(ValueError, match="width"):
        _ref("theta", "doublet", 1.0)
