"""The controller interface and the shipped laws against independent truth: closed forms,
scipy's Riccati solver, the 3-2-1 kinematics, element-wise loops for the batch form."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg

from finrocket_sim.control import mixing
from finrocket_sim.control.interface import (
    Controller,
    ControllerError,
    body_rates_from_euler,
    euler_rates_from_body,
)
from finrocket_sim.control.lqr import LQRSpec, design_lqr
from finrocket_sim.control.pid import PIDGains, pid_law
from finrocket_sim.control.state_space import state_space_law
from finrocket_sim.params import load_preset

DT = 0.01


def _meas(theta=0.0, q=0.0, phi=0.0):
    return np.array([phi, theta, 0.0, 0.0, q, 0.0])


def test_kinematics_round_trip_and_small_angle_limit():
    rng = np.random.default_rng(3)
    e = rng.uniform(-1.0, 1.0, (20, 3))
    rates = rng.normal(size=(20, 3))
    np.testing.assert_allclose(euler_rates_from_body(e, body_rates_from_euler(e, rates)), rates,
                               rtol=1e-12, atol=1e-12)
    # at zero attitude body rates are the Euler rates
    np.testing.assert_array_equal(euler_rates_from_body(np.zeros(3), rates[0]), rates[0])


def test_one_sample_delay_is_seen_in_the_response():
    """A pure gain U_theta = 2 e_theta: with delay 1 the command answers the measurement of
    the previous sample, with delay 0 the same sample."""
    for delay in (0, 1, 2):
        law = state_space_law([], [], [], [[2.0]], dt=DT, inputs=["e_theta"],
                              outputs=["U_theta"], delay=delay)
        ctl = Controller(law)
        errs = [0.1, 0.2, -0.3, 0.05, 0.0]
        out = [ctl.update(_meas(theta=-e))[0] for e in errs]  # fin 1 carries +U_theta
        expect = [0.0] * delay + [2.0 * e for e in errs][:len(errs) - delay]
        np.testing.assert_allclose(out, expect, rtol=0, atol=1e-15)


def test_pid_on_a_first_order_plant_matches_the_closed_form():
    """PI (delay 0) on y' = (K u - y)/tau held over dt: y[k+1] = a y + b u with
    a = exp(-dt/tau), b = K (1 - a). The closed loop is second order; its step response
    is r + c1 z1^k + c2 z2^k with z1, z2 the roots of
    z^2 - (a - b kp + 1) z + (a - b kp + b ki dt) and y[0] = 0, y[1] = b kp r."""
    tau, gain, kp, ki, r = 0.3, 2.0, 0.8, 3.0, 0.1
    a = math.exp(-DT / tau)
    b = gain * (1 - a)
    law = pid_law({"pitch": PIDGains(kp=kp, ki=ki)}, dt=DT, delay=0)
    ctl = Controller(law)
    y, ys = 0.0, []
    for _ in range(300):
        ys.append(y)
        u = mixing.unmix(ctl.update(_meas(theta=y), {"theta": r}))[0]
        y = a * y + b * u
    z1, z2 = np.roots([1.0, -(a - b * kp + 1), a - b * kp + b * ki * DT])
    c = np.linalg.solve([[1, 1], [z1, z2]], [-r, b * kp * r - r])
    k = np.arange(300)
    closed = (r + c[0] * z1**k + c[1] * z2**k).real
    np.testing.assert_allclose(ys, closed, rtol=0, atol=1e-13)  # round-off over 300 steps


def test_pid_derivative_filter_on_a_ramp_matches_its_closed_form():
    """Measurement y = s t: the backward-Euler filter of kd s/(Tf s + 1) gives
    D[k] = kd s (1 - a^k), a = Tf / (Tf + dt); U = -D with kp = ki = 0."""
    kd, tf, slope = 0.5, 0.05, 0.3
    ctl = Controller(pid_law({"pitch": PIDGains(kd=kd, filter_time=tf)}, dt=DT, delay=0))
    a = tf / (tf + DT)
    for k in range(50):
        u = mixing.unmix(ctl.update(_meas(theta=slope * k * DT)))[0]
        assert math.isclose(u, -kd * slope * (1 - a**k), rel_tol=1e-12, abs_tol=1e-15)


def test_anti_windup_bounds_the_integrator():
    """A constant error the saturated output cannot remove: without a limit the integrator
    grows as ki dt e per sample; with the fin limit it stops once the output saturates."""
    ki, e, lim = 5.0, 0.2, math.radians(10)
    runs = {}
    for limit in (None, lim):
        ctl = Controller(pid_law({"pitch": PIDGains(kp=0.1, ki=ki)}, dt=DT), fin_limit=limit)
        for _ in range(500):
            fins = ctl.update(_meas(), {"theta": e})
        runs[limit] = (ctl.state[0, 0], fins)
    assert math.isclose(runs[None][0], 500 * ki * DT * e, rel_tol=1e-12)
    integ, fins = runs[lim]
    assert np.max(np.abs(fins)) == pytest.approx(lim, rel=1e-12)  # clipped: exact to round-off
    # it stopped within one sample's increment of where kp e + I reaches the limit
    assert lim - 0.1 * e <= integ <= lim - 0.1 * e + ki * DT * e


def test_batched_update_equals_separate_loops():
    p = load_preset("paper")
    spec = LQRSpec(dt=DT, servo="params", max_state={"theta": 0.1, "psi": 0.1, "phidot": 0.5,
                                                     "int_theta": 0.05, "int_psi": 0.05,
                                                     "int_phidot": 0.1},
                   max_input={"U_theta": 0.1, "U_psi": 0.1, "U_phi": 0.1})
    law = design_lqr(p, spec).law
    rng = np.random.default_rng(0)
    meas = rng.normal(scale=0.1, size=(30, 4, 6))
    refs = rng.normal(scale=0.1, size=(30, 4))
    batch = Controller(law, fin_limit=0.2)
    batch.reset(batch=4)
    singles = [Controller(law, fin_limit=0.2) for _ in range(4)]
    for k in range(30):
        out = batch.update(meas[k], {"theta": refs[k]})
        for i, c in enumerate(singles):
            np.testing.assert_allclose(out[i], c.update(meas[k, i], {"theta": refs[k, i]}),
                                       rtol=0, atol=1e-15)


def test_lqr_gain_equals_the_riccati_solution_of_the_augmented_model():
    """The augmented model is rebuilt here from the preset (pitch channel block, servo of
    params.servo, ZOH by the matrix exponential, one delay state, one integrator) and
    solved with scipy's DARE; the pitch rows of the design's K must match."""
    from finrocket_sim.linear.model import linear_model

    p = load_preset("paper")
    spec = LQRSpec(dt=DT, delay=1, servo="params",
                   max_state={"theta": 0.05, "thetadot": 0.3, "psi": 0.05, "phidot": 0.5,
                              "int_theta": 0.03, "int_psi": 0.03, "int_phidot": 0.1},
                   max_input={"U_theta": 0.1, "U_psi": 0.1, "U_phi": 0.08})
    des = design_lqr(p, spec)
    m = linear_model(p)
    i_th, i_thd = 7, 10  # theta, thetadot in the paper's order (names in core.names)
    pitch_b = (m.B @ np.array([1.0, 0, -1, 0]))[i_thd]
    s, f = p.servo, p.fins
    js = s.armature + f.mass * f.chord**2 / 12
    a_c = np.array([[0, 1, 0, 0],
                    [m.A[i_thd, i_th], m.A[i_thd, i_thd], pitch_b, 0],
                    [0, 0, 0, 1],
                    [0, 0, -s.kp / js, -s.kv / js]])
    b_c = np.array([[0], [0], [0], [s.kp / js]])
    big = scipy.linalg.expm(np.block([[a_c, b_c], [np.zeros((1, 5))]]) * DT)
    ad, bd = big[:4, :4], big[:4, 4:]
    a = np.zeros((6, 6))
    a[:4, :4], a[:4, 4:5] = ad, bd
    a[5, 0], a[5, 5] = DT, 1.0
    b = np.zeros((6, 1))
    b[4, 0] = 1.0
    q = np.diag([1 / 0.05**2, 1 / 0.3**2, 0, 0, 0, 1 / 0.03**2])
    r = np.array([[1 / 0.1**2]])
    x = scipy.linalg.solve_discrete_are(a, b, q, r)
    k_ref = np.linalg.solve(r + b.T @ x @ b, b.T @ x @ a)
    names = des.aug_names
    cols = [names.index(n) for n in ("theta", "thetadot", "servo_delta_U_theta",
                                     "servo_deltadot_U_theta", "pending0_U_theta",
                                     "int_theta")]
    # 1e-8: two DARE solutions (the design's and scipy's on this rebuilt model) agree to
    # the solver's residual; a wrong weight, delay or servo term moves K by percents
    np.testing.assert_allclose(des.K[0, cols], k_ref[0], rtol=1e-8)
    others = [i for i in range(len(names)) if i not in cols]
    assert np.max(np.abs(des.K[0, others])) < 1e-9 * np.max(np.abs(k_ref))  # decoupled


def test_period_must_be_a_whole_number_of_physics_steps():
    ctl = Controller(pid_law({}, dt=0.0075))
    with pytest.raises(ControllerError, match="7.5 ms is not a whole multiple"):
        ctl.steps_per_sample(0.001)
    assert Controller(pid_law({}, dt=0.01)).steps_per_sample(0.001) == 10


def test_unknown_reference_is_an_error():
    ctl = Controller(pid_law({}, dt=DT, roll_mode="rate"))
    with pytest.raises(ControllerError, match="no reference phi"):
        ctl.update(_meas(), {"phi": 1.0})
