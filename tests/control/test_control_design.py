"""Design analysis against python-control's own results and against what a margin means
(scale the broken loop by its gain margin: the closed loop must reach the unit circle)."""

from __future__ import annotations

import math
import warnings

import control
import numpy as np
import pytest

from finrocket_sim.control import design
from finrocket_sim.control.files import load_controller
from finrocket_sim.linear.discrete import zoh
from finrocket_sim.params import load_preset

ROOT = __import__("pathlib").Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def lqr_report():
    p = load_preset("paper")
    ctl = load_controller(ROOT / "controllers" / "lqr.yaml", p)
    return ctl, p, design.analyse(ctl, p, "analytic")


def test_margins_equal_python_control_on_the_dumped_loop(lqr_report):
    _, _, rep = lqr_report
    for axis, entry in rep["loops"].items():
        loop = design.ss_from_dict(entry["L"])
        w = design.frequency_grid(loop.dt)
        # python-control's own evaluation of L at z = e^{j w dt}, not design's
        resp = np.asarray(loop(np.exp(1j * w * loop.dt))).ravel()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            gm, pm, _, wpc, wgc, _ = control.stability_margins(control.frd(resp, w),
                                                               returnall=True)
        i = int(np.argmin(np.abs(pm)))
        # 1e-9: two evaluations of the same rational function (a linear solve against
        # python-control's polynomial route) differ in the last digits only
        assert entry["pm_deg"] == pytest.approx(pm[i], rel=1e-9), axis
        assert entry["wc_rad_s"] == pytest.approx(wgc[i], rel=1e-9), axis
        db = 20 * np.log10(gm[np.isfinite(gm) & (gm > 0)])
        assert entry["gm_db"] == pytest.approx(db[np.argmin(np.abs(db))], rel=1e-9), axis
        # what the numbers mean: |L(j wc)| = 1 and its phase is PM - 180 deg
        lc = complex(np.asarray(loop(np.exp(1j * entry["wc_rad_s"] * loop.dt))).ravel()[0])
        assert abs(lc) == pytest.approx(1.0, abs=2e-3)  # FRD interpolation on a 6000-point grid
        phase = math.degrees(np.angle(lc))
        # the same interpolation in phase: 2e-3 of gain error at a crossover is about 0.1 deg
        assert (phase - (entry["pm_deg"] - 180) + 180) % 360 - 180 == pytest.approx(0, abs=0.2)


def test_gain_margin_puts_the_closed_loop_on_the_unit_circle(lqr_report):
    """Multiply plant input c by 10^(GM/20) with all three loops closed: the largest
    closed-loop pole must move onto |z| = 1 (and it is inside without the factor)."""
    ctl, p, rep = lqr_report
    a, b, c, _ = design.plant_model(p, "analytic", roll_mode=ctl.law.roll_mode)
    ad, bd = zoh(a, b, ctl.dt)
    k = ctl.law.lti()
    for ch, axis in enumerate(("pitch", "yaw", "roll")):
        gain = 10 ** (rep["loops"][axis]["gm_db"] / 20)
        scale = np.eye(3)
        scale[ch, ch] = gain
        pd = control.ss(ad, bd @ scale, c, np.zeros((6, 3)), ctl.dt)
        poles = np.linalg.eigvals(np.asarray(design.closed_loop(pd, k).A))
        # the phase crossover lies between grid points: 1e-3 of |z| is far below the
        # 1.5 % step in |z| a 10 % gain change makes there
        assert np.max(np.abs(poles)) == pytest.approx(1.0, abs=1e-3), axis
    assert rep["stable"] and rep["max_pole_magnitude"] < 1.0


def test_mimo_disk_margin_of_decoupled_loops_is_the_worst_siso_one(lqr_report):
    """The analytic model decouples pitch, yaw and roll; so does the LQR: then the MIMO
    balanced disk margin is the smallest of python-control's SISO disk margins."""
    _, _, rep = lqr_report
    w = design.frequency_grid(rep["controller"]["dt_s"])
    siso = [float(control.disk_margins(design.ss_from_dict(e["L"]), w)[0])
            for e in rep["loops"].values()]
    assert rep["disk"]["alpha"] == pytest.approx(min(siso), rel=1e-6)  # optimiser tolerance


def test_mu_upper_bound_of_a_diagonal_and_a_rank_one_matrix():
    # diagonal: mu = the largest |entry|; rank one a b^T: mu = sum |a_i b_i|
    # rel 1e-6 / 1e-5: Nelder-Mead over the log D-scales stops at xatol 1e-7 (mu_upper)
    assert design.mu_upper(np.diag([0.5, -2.0, 1j])) == pytest.approx(2.0, rel=1e-6)
    a, b = np.array([1.0, 2.0, -0.5]), np.array([0.3, -1.0, 2.0])
    assert design.mu_upper(np.outer(a, b)) == pytest.approx(np.sum(np.abs(a * b)), rel=1e-5)


def test_linear_step_metrics_are_those_of_the_closed_loop(lqr_report):
    ctl, p, rep = lqr_report
    a, b, c, _ = design.plant_model(p, "analytic", roll_mode=ctl.law.roll_mode)
    ad, bd = zoh(a, b, ctl.dt)
    cl = design.closed_loop(control.ss(ad, bd, c, np.zeros((6, 3)), ctl.dt), ctl.law.lti())
    # a discrete closed loop with integral action has unit DC gain from each reference
    dc = np.asarray(control.dcgain(cl))
    for ch, yi in ((0, 1), (1, 2), (2, 3)):
        assert dc[yi, ch] == pytest.approx(1.0, rel=1e-9)  # exact in theory: round-off only
        # the report's error is 1 - y at 8 s: the slowest closed-loop pole has decayed to
        # well below 1e-3 of the step by then (the loops settle in about 1.5 s)
        assert abs(rep["step"][("pitch", "yaw", "roll")[ch]]["steady_state_error"]) < 1e-3


@pytest.mark.parametrize("name", ["lqr", "pid"])
@pytest.mark.slow
def test_shipped_controllers_meet_the_margin_targets_on_both_plants(name):
    """PM >= 45 deg and GM >= 6 dB for pitch and yaw, with the delay, on the paper's model
    and on the rig's finite-difference model (servo states included)."""
    p = load_preset("paper")
    ctl = load_controller(ROOT / "controllers" / f"{name}.yaml", p)
    for plant in design.PLANTS:
        rep = design.analyse(ctl, p, plant)
        assert rep["stable"], plant
        for axis in ("pitch", "yaw", "roll"):
            m = rep["loops"][axis]
            # the design targets of docs/control.md (45 deg, 6 dB at the plant input)
            assert m["pm_deg"] >= 45 and m["gm_db"] >= 6, (plant, axis, m["pm_deg"])
