"""The analytic A, B against hand-derived entries, symmetry, and the strip integration."""

from __future__ import annotations

import numpy as np
import pytest

from finrocket_sim.linear.model import (
    INPUT_NAMES,
    STATE_NAMES,
    body_area_moments,
    linear_model,
)
from finrocket_sim.params import load_preset
from tests.conftest import params_with

S = {n: i for i, n in enumerate(STATE_NAMES)}


def _simple():
    """Round numbers: rho 2, v 10 -> q = 100 Pa; S = 0.01 m^2; C_la,f 2; C_la,b 0.5."""
    return params_with({
        "air.density": 2.0, "air.speed": 10.0, "fins.area": 0.01, "fins.lift_slope": 2.0,
        "fins.x_cp": -0.5, "fins.r_cp": 0.1, "body.lift_slope": 0.5, "body.width": 0.1,
        "body.length": 1.0, "body.x_nose": 0.4, "fins.stall_alpha": [], "fins.stall_cl": [],
        "parts.ballast_x": 0.35, "parts.servo_x": -0.55,
    }, recentre=True)


def test_hand_derived_moments_and_forces():
    # the moments J*Phidd do not depend on J, nor the forces m*rdd on m
    p = _simple()
    m = linear_model(p)
    jm = p.inertia @ m.A[[S["phidot"], S["thetadot"], S["psidot"]]]
    jb = p.inertia @ m.B[[S["phidot"], S["thetadot"], S["psidot"]]]
    q, s, clf, lx, ly, v, clb = 100.0, 0.01, 2.0, -0.5, 0.1, 10.0, 0.5
    kf = s * q * clf  # 2 N/rad
    # body 0.4 .. -0.6 m, width 0.1: A_b = 0.1, L1 = 0.1 * 0.5 * 1 * (0.8 - 1) = -0.01,
    # L2 = 0.1 * (1 - 1.2 + 0.48)/3 = 0.1 * 0.28 / 3
    ab, l1, l2 = 0.1, -0.01, 0.1 * 0.28 / 3
    assert body_area_moments(p) == pytest.approx((ab, l1, l2), rel=1e-12)
    # pitch row: d M_y / d theta = 2 Lx kf + q C_lb L1 = -2 - 0.5 = -2.5 N m/rad
    assert jm[1, S["theta"]] == pytest.approx(2 * lx * kf + q * clb * l1, rel=1e-12)
    assert jm[1, S["theta"]] == pytest.approx(-2.5, rel=1e-12)
    # pitch damping: -(2 Lx^2 kf + q C_lb L2)/v = -(1 + 50*0.028/3)/10
    assert jm[1, S["thetadot"]] == pytest.approx(-(1.0 + 50 * 0.028 / 3) / 10, rel=1e-12)
    # roll damping: -4 Ly^2 kf / v = -0.008; roll control: -Ly kf = -0.2 per fin
    assert jm[0, S["phidot"]] == pytest.approx(-4 * ly**2 * kf / v, rel=1e-12)
    assert jb[0] == pytest.approx([-0.2] * 4, rel=1e-12)
    # pitch control: Lx kf (d1 - d3) = -1 per rad on d1, +1 on d3
    assert jb[1] == pytest.approx([-1.0, 0, 1.0, 0], abs=1e-12)
    # translational rows: m zdd = -(2 kf + q C_lb A_b) theta ; m ydd = +(...) psi
    mf = p.mass * m.A[[S["ydot"], S["zdot"]]]
    assert mf[1, S["theta"]] == pytest.approx(-(2 * kf + q * clb * ab), rel=1e-12)
    assert mf[0, S["psi"]] == pytest.approx(2 * kf + q * clb * ab, rel=1e-12)
    # Eq. (44): no rdot columns in the acceleration rows
    acc = [S[n] for n in ("xdot", "ydot", "zdot", "phidot", "thetadot", "psidot")]
    assert not np.any(m.A[np.ix_(acc, [S["xdot"], S["ydot"], S["zdot"]])])
    # kinematic rows
    for pos, vel in (("x", "xdot"), ("phi", "phidot"), ("psi", "psidot")):
        assert m.A[S[pos], S[vel]] == 1.0


def test_pitch_yaw_mirror_symmetry():
    m = linear_model(load_preset("paper"))
    a, b = m.A, m.B
    assert a[S["thetadot"], S["theta"]] == a[S["psidot"], S["psi"]]
    assert a[S["thetadot"], S["thetadot"]] == a[S["psidot"], S["psidot"]]
    assert np.array_equal(b[S["thetadot"], [0, 2]], b[S["psidot"], [1, 3]])
    # z force under theta mirrors y force under psi with the sign of the axes
    assert a[S["zdot"], S["theta"]] == -a[S["ydot"], S["psi"]]
    # equal deflections give pure roll; delta1 and delta3 give opposite pitch
    u = np.ones(4)
    assert np.count_nonzero(b @ u) == 1 and (b @ u)[S["phidot"]] < 0
    assert b[S["thetadot"], 0] == -b[S["thetadot"], 2]


def test_state_space_has_named_states_and_inputs():
    sys = linear_model(load_preset("paper")).ss()
    assert tuple(sys.state_labels) == STATE_NAMES
    assert tuple(sys.input_labels) == INPUT_NAMES
    assert sys.A.shape == (12, 12) and sys.B.shape == (12, 4)


def test_strip_sums_converge_to_closed_form_as_one_over_n_squared():
    p = load_preset("paper")
    _, l1, l2 = body_area_moments(p)
    gaps = []
    for n in (4, 8, 16, 32):
        _, l1n, l2n = body_area_moments(p, n)
        assert l1n == pytest.approx(l1, rel=1e-12)  # midpoint rule is exact for x
        gaps.append((l2 - l2n) * n**2)
    # midpoint rule on x^2: exact gap L_wb L_hb^3 / 12 / N^2
    b = p.body
    assert gaps == pytest.approx([b.width * b.length**3 / 12] * 4, rel=1e-9)


def test_discrete_model_matches_expm():
    from scipy.linalg import expm

    m = linear_model(load_preset("paper"))
    d = m.discrete(0.01)
    assert np.allclose(d.A, expm(m.A * 0.01), rtol=1e-10, atol=1e-12)
