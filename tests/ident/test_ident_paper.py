"""The paper-consistency study's pieces against independent truth: the closed-form roll
breakaway against a simulation, the frictionless half turn against rigid-body kinematics,
and the study's observations of the shipped preset against the numbers it was fitted to."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from finrocket_sim.ident import consistency as C
from finrocket_sim.ident.logdata import LogData
from finrocket_sim.ident.parameters import Case
from finrocket_sim.ident.simulate import simulate_log
from finrocket_sim.params import load_preset, paper
from finrocket_sim.params.keys import with_value


@pytest.fixture(scope="module")
def rig():
    return load_preset("paper")


def _roll_run(p, delta_deg, duration_s):
    t = np.arange(0.0, duration_s + 0.005, 0.01)
    log = LogData(name="roll", path="", t=t, commands=np.full((t.size, 4),
                                                              math.radians(delta_deg)),
                  outputs=np.zeros((t.size, 6)), fins0=np.zeros(4), air_speed=p.air.speed,
                  synthetic=True)
    case = Case(params=p, scales={"fin_lift": 1.0, "body_lift": 1.0, "drag": 1.0},
                speed=p.air.speed)
    return t, simulate_log(log, [case], p, "rig", imu_lag_steps=0)[0]


def test_the_shipped_rig_breaks_away_at_15_deg(rig):
    """The preset's static roll friction was fitted to 15 deg (paper_preset); the closed
    form gives it back, and the simulated rig holds 0.5 deg below and rolls 0.5 deg above
    (the margin covers the servo's 1 % settling and the bearing's stiff-constraint creep)."""
    # 1e-9: the preset's static friction was computed from this deflection (paper_preset);
    # only round-off and the digits the preset stores separate the two
    assert C.breakaway_deg(rig) == pytest.approx(paper.ROLL_STICTION_AVG_DEFLECTION_DEG,
                                                 rel=1e-9)
    _, held = _roll_run(rig, -(15.0 - 0.5), 1.0)
    _, rolls = _roll_run(rig, -(15.0 + 0.5), 1.0)
    # held: only the stiff constraint's creep (hundredths of a degree); rolling: 0.5 deg of
    # excess deflection over the breakaway turns the rocket through degrees within 1 s
    assert np.max(np.abs(np.degrees(held[:, 0]))) < 0.05
    assert np.max(np.abs(np.degrees(rolls[:, 0]))) > 1.0


def test_frictionless_half_turn_matches_rigid_body_kinematics(rig):
    """Without roll friction, 180 deg at -20 deg: bounded below by pure acceleration under
    the fins' moment at rest (pi = a t^2 / 2, a = M / J_xx), which the rate damping
    c = 4 r_cp^2 S q C_la / v only slows. With the damping, J r' = M - c r has the closed
    form phi(t) = (M / c) (t - (J / c) (1 - exp(-c t / J))); the servo is the only lag left,
    and it delays the moment by at most its slew time plus its position loop's kv / kp."""
    free = rig
    for k in ("coulomb", "static", "damping"):
        free = with_value(free, f"gimbal.roll.{k}", 0.0)
    t, sim = _roll_run(free, -20.0, 1.5)
    t180 = C._first_crossing(t, sim[:, 0], math.pi)
    f = rig.fins
    moment = 4 * f.r_cp * f.area * rig.q * f.lift_slope * math.radians(20.0)
    t_pure = math.sqrt(2 * math.pi * rig.inertia[0, 0] / moment)
    assert t_pure < t180 < 1.1 * t_pure  # damping and the 33 ms servo slew add < 10 %
    c = 4 * f.r_cp**2 * f.area * rig.q * f.lift_slope / rig.air.speed
    j = rig.inertia[0, 0]
    t_damped = brentq(lambda x: moment / c * (x - j / c * (1 - math.exp(-c * x / j)))
                      - math.pi, t_pure, 2 * t_pure)
    s = rig.servo
    servo_lag = math.radians(20.0) / s.rate_limit + s.kv / s.kp
    assert t_damped < t180 < t_damped + servo_lag, (t_damped, t180, servo_lag)


def test_observations_of_the_shipped_rig(rig):
    """The preset's roll friction was fitted to 1483 deg/s at 20 deg in closed form; the
    simulated 30 s roll reaches it within 0.5 % (the rate is still rising at 30 s)."""
    o = C.observe([rig], rig)
    assert o["roll_peak_rate"][0] == pytest.approx(paper.EXPERIMENT["roll"]["y_p"], rel=5e-3)
    # pitch and yaw are alike in the axisymmetric preset (the rings differ: 0.2 % here)
    assert o["yaw_peak"][0] == pytest.approx(o["pitch_peak"][0], rel=5e-3)
