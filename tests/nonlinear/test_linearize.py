"""Finite-difference linearization of the MuJoCo rig against the paper's analytic A, B."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from finrocket_sim.linear.model import STATE_NAMES, linear_model
from finrocket_sim.nonlinear.linearize import linearize
from finrocket_sim.nonlinear.linearize_audit import audit, max_rel_diff
from finrocket_sim.params import load_preset
from tests.conftest import params_with

# Central differences with eps = 1e-6 on forces that are smooth in the state: truncation
# ~ eps^2 * (third derivative) ~ 1e-12 relative, round-off ~ 1e-16 / 1e-6 = 1e-10 relative.
# The issue asks for 1e-6 relative on non-zero entries and 1e-9 absolute on zeros.
REL, ZERO = 1e-6, 1e-9


def _different():
    """A very different rig: faster air, longer lever, wider body, bigger fins."""
    return params_with({
        "air.speed": 31.0, "air.density": 1.0, "fins.x_cp": -0.9, "fins.r_cp": 0.2,
        "fins.area": 0.02, "fins.chord": 0.1, "fins.span": 0.2, "fins.lift_slope": 4.5,
        "body.width": 0.15, "body.length": 1.8, "body.x_nose": 0.8, "body.lift_slope": 1.3,
        "body.n_strips": 7, "parts.servo_x": -0.85, "parts.ballast_x": 0.7,
        "fins.stall_alpha": [], "fins.stall_cl": [],
    }, recentre=True)


@pytest.mark.parametrize("make", [lambda: load_preset("paper"), _different],
                         ids=["paper", "different"])
def test_ideal_fd_matches_analytic(make):
    p = make()
    fd = linearize(p, "ideal")
    an = linear_model(p, n_strips=p.body.n_strips)
    assert max_rel_diff(fd.A12, an.A) < REL
    assert max_rel_diff(fd.B12, an.B) < REL
    assert np.max(np.abs(fd.A12[np.abs(an.A) <= ZERO])) < ZERO
    assert np.max(np.abs(fd.B12[np.abs(an.B) <= ZERO])) < ZERO
    # not vacuous: 6 kinematic ones + 9 aerodynamic entries (4 force, 5 moment) are compared
    assert np.count_nonzero(np.abs(an.A) > ZERO) == 15


def test_step_size_independence():
    p = load_preset("paper")
    a1 = linearize(p, "ideal", eps=1e-5).A12
    a2 = linearize(p, "ideal", eps=1e-7).A12
    assert max_rel_diff(a1, a2) < 1e-6


def test_closed_form_gap_is_the_strip_integration():
    p = load_preset("paper")
    fd = linearize(p, "ideal")
    closed = linear_model(p)
    gap = max_rel_diff(fd.A12, closed.A)
    assert 1e-4 < gap < 1e-2  # visible, small: L2 differs by L_wb L_hb^3/(12 N^2)
    # doubling the strips divides the gap by four
    p32 = params_with({"body.n_strips": 32})
    gap32 = max_rel_diff(linearize(p32, "ideal").A12, closed.A)
    assert gap / gap32 == pytest.approx(4.0, rel=0.02)


def test_measured_rdot_blocks_are_reported_not_used():
    fd = linearize(load_preset("paper"), "ideal")
    # Eq. (44) zeroes them on both sides ...
    assert not np.any(fd.A[np.ix_([3, 4, 5, 9, 10, 11], [3, 4, 5])])
    # ... but the physics has them: a sinking CM raises the angle of attack (d thetadd/d zd)
    assert abs(fd.rdot_columns[STATE_NAMES.index("thetadot"), 2]) > 0.1


def test_rig_reports_servo_states_and_margins():
    rep = audit(load_preset("paper"), "rig")
    assert rep["extra_states"][:2] == ["fin1", "fin1dot"]
    assert "servo command" in rep["input_meaning"]
    for axis in ("pitch", "yaw", "roll"):
        assert rep["margins"][axis]["fd"]["pm_deg"] is not None
    # the servo lag costs pitch phase margin; the rings make yaw differ from pitch
    # the servo channel reduces to attitude + driven fins (no translational near-integrator)
    # and keeps the DC phase crossover; a position servo has DC gain 1, so its gain margin
    # (taken at DC) is that of the same rig with the fin angle as input
    gm = rep["margins"]["pitch"]["fd"]["gm_db"]
    servo = {e["effect"].split(" (")[0]: e for e in rep["effects"]}["servo dynamics"]
    assert gm is not None and 0.0 < gm < 3.0
    from finrocket_sim.linear.analysis import margins
    from finrocket_sim.nonlinear.linearize_audit import fin_angle_input

    direct = fin_angle_input(linearize(load_preset("paper"), "rig"))
    # equal up to the fins' static inertial coupling to the pitch angle (~4e-5 of the gain)
    assert gm == pytest.approx(margins(direct.channel("pitch")).gm_db, rel=1e-3)
    assert servo["margins"]["pitch"]["pm_deg_with_servo"] < (
        servo["margins"]["pitch"]["pm_deg_fin_angle_input"] - 3.0)  # servo lag costs PM
    pm_pitch = rep["margins"]["pitch"]["fd"]["pm_deg"]
    pm_yaw = rep["margins"]["yaw"]["fd"]["pm_deg"]
    assert pm_pitch < 16.9 and pm_pitch != pytest.approx(pm_yaw, abs=1e-3)
    effects = {e["effect"].split(" (")[0]: e for e in rep["effects"]}
    ring = effects["ring inertia"]["entries"][0]
    assert ring["row"] == "psidot" and ring["col"] == "psi"
    # yaw inertia grows by the rings' m R^2/2: the stiffness entry shrinks by that ratio
    p = load_preset("paper")
    g = p.gimbal
    jz = p.inertia[2, 2]
    extra = (g.yaw_ring_mass * g.yaw_ring_radius**2 + g.pitch_ring_mass
             * g.pitch_ring_radius**2) / 2
    assert ring["with"] / ring["without"] == pytest.approx(jz / (jz + extra), rel=1e-6)


def test_discrete_version():
    fd = linearize(load_preset("paper"), "ideal")
    d = fd.discrete(0.01)
    assert d.dt == 0.01 and d.A.shape == (12, 12)


def test_cli_json():
    r = subprocess.run([sys.executable, "-m", "finrocket_sim", "linearize", "--preset",
                        "paper", "--config", "ideal", "--json"], capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert np.array(out["A_fd"]).shape == (12, 12) and np.array(out["B_fd"]).shape == (12, 4)
    assert np.array(out["A_analytic"]).shape == (12, 12)
    assert out["state_names"] == list(STATE_NAMES)
    assert out["max_rel_diff_A"] < REL and out["max_rel_diff_B"] < REL


def test_modes_and_discrete_output():
    rep = audit(load_preset("paper"), "ideal", dt=0.01)
    pitch = [m for m in rep["modes_fd"] if set(m["shape"]) == {"theta", "thetadot"}]
    assert len(pitch) == 1
    # the strip-matched pitch mode: the identified wn 2.829 rad/s, zeta 0.0968 within the
    # 1.5e-3 strip gap of the damping term
    assert pitch[0]["wn_rad_s"] == pytest.approx(2.8286, rel=2e-3)
    assert pitch[0]["zeta"] == pytest.approx(0.0968, rel=5e-3)
    from scipy.linalg import expm

    ad = np.array(rep["discrete"]["Ad_fd"])
    assert np.allclose(ad, expm(np.array(rep["A_fd"]) * 0.01), rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("order", ["zxy", "yzx"])
def test_other_euler_orders_agree_to_first_order(order):
    # the hinge order changes the large-angle kinematics only: at trim every order gives
    # the paper's A, B (the gimbal angles equal body angles to first order)
    p = params_with({"gimbal.euler_order": order})
    fd = linearize(p, "ideal")
    an = linear_model(p, n_strips=p.body.n_strips)
    assert max_rel_diff(fd.A12, an.A) < REL and max_rel_diff(fd.B12, an.B) < REL


def test_roll_trim_matches_the_linear_balance_at_low_rate():
    """The fins that hold a roll rate r balance the roll damping: from the paper's roll row,
    -L_y S q C (4 L_y r / v + sum delta) = 0, delta = -L_y r / v. The plugin's exact local
    flow angle departs from the small-angle one as r^2: 2.8e-6 relative at 20 deg/s,
    2.8e-4 at 200 deg/s (measured), hence 1e-5 at 20 deg/s and a quadratic growth."""
    from finrocket_sim.nonlinear.linearize import trim_roll_rate

    p = load_preset("paper")
    gaps = []
    for rate_deg_s in (20.0, 200.0):
        r = np.radians(rate_deg_s)
        delta = trim_roll_rate(p, "ideal", r)
        assert np.all(delta == delta[0])
        gaps.append(delta[0] / (-p.fins.r_cp * r / p.air.speed) - 1.0)
    assert abs(gaps[0]) < 1e-5
    assert 50 < gaps[1] / gaps[0] < 200  # 10x the rate, ~100x the gap


def test_trim_root_finder_against_closed_forms():
    from finrocket_sim.nonlinear.linearize import _bracketed_root

    def solve(f, a, b):
        return _bracketed_root(f, a, b, f(a), f(b), tol=1e-12)

    # cubic x^3 - 2 (root 2^(1/3)), falling tanh, a root on an end, a kink (|x| - 0.3);
    # 1e-12: the tolerance asked for, the bracket around the root ends narrower than that
    assert solve(lambda x: x**3 - 2.0, 0.0, 3.0) == pytest.approx(2 ** (1 / 3), rel=1e-12)
    assert solve(lambda x: -np.tanh(5 * (x - 0.1)), -1.0, 1.0) == pytest.approx(0.1, abs=1e-12)
    assert solve(lambda x: x - 1.0, 1.0, 2.0) == 1.0
    assert solve(lambda x: abs(x) - 0.3, 0.0, 1.5) == pytest.approx(0.3, abs=1e-12)


def test_trim_out_of_range_is_refused():
    from finrocket_sim.nonlinear.linearize import trim_roll_rate

    with pytest.raises(ValueError, match="no common fin deflection"):
        trim_roll_rate(load_preset("paper"), "ideal", np.radians(1e5))


def test_gyroscopic_coupling_at_a_trimmed_spin_is_j_xx_over_j_yy_times_the_rate():
    """Spinning at r about x, a symmetric body's pitch and yaw couple by J_xx r / J_yy
    (Euler's equations with J_yy = J_zz). The rings' inertia is removed in the effects
    table's base; the fin plates and servos (part of J) spin with the rocket, so the closed
    form holds to the finite difference's accuracy and the small ring stand-in (1e-12)."""
    from finrocket_sim.nonlinear.linearize_audit import rig_effects
    from finrocket_sim.params.mass import mass_properties

    p = load_preset("paper")
    _, _, j = mass_properties(p)
    expect = j[0, 0] / j[1, 1] * np.radians(1200.0)
    gyro = next(e for e in rig_effects(p) if e["effect"].startswith("gyroscopic"))
    got = {(x["row"], x["col"]): x["change"] for x in gyro["entries"]}
    assert got[("psidot", "thetadot")] == pytest.approx(expect, rel=2e-3)
    assert got[("thetadot", "psidot")] == pytest.approx(-expect, rel=2e-3)


def test_linearize_at_an_operating_point_from_the_command_line(capsys):
    """--trim-roll-rate sets the rate and the fins that hold it (the same numbers as
    trim_roll_rate); a spinning point says that B turns with the roll angle."""
    from finrocket_sim.cli import main
    from finrocket_sim.nonlinear.linearize import trim_roll_rate

    assert main(["linearize", "--trim-roll-rate", "600", "--euler", "0,2,0", "--json"]) == 0
    op = json.loads(capsys.readouterr().out)["operating_point"]
    assert op["euler_rates_deg_s"][0] == pytest.approx(600.0, rel=1e-15)
    assert op["euler_deg"][1] == pytest.approx(2.0, rel=1e-15)
    want = np.degrees(trim_roll_rate(load_preset("paper"), "ideal", np.radians(600.0)))
    np.testing.assert_allclose(op["command_deg"], want, rtol=1e-15)
    assert "periodic" in op["note"]
    # a usage error (argparse exits 2) or a user error (main returns 2)
    for bad in (["--euler", "1,2"], ["--command", "1,1,1,1", "--trim-roll-rate", "100"],
                ["--rates", "0,0,9999"]):
        try:
            code = main(["linearize", *bad])
        except SystemExit as exc:
            code = exc.code
        assert code == 2, bad
