"""The benchmarks' hand-written scipy model of the nonlinear ``ideal`` rig
(benchmarks/scipy_rig.py) agrees with the MuJoCo rig: an independent model of the same
physics (gimbal rigid-body dynamics, per-fin and per-strip aerodynamics), integrated by
solve_ivp, against the one rig (`RigBatch` of one simulation) stepped with the same held
commands and wind."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import mujoco
import numpy as np
import pytest

from finrocket_sim.nonlinear.batch import RigBatch
from finrocket_sim.runs.scenario import load_scenario
from finrocket_sim.runs.scenario.loader import scenario_from_dict

REPO = Path(__file__).resolve().parents[2]
_spec = importlib.util.spec_from_file_location("scipy_rig", REPO / "benchmarks" / "scipy_rig.py")
scipy_rig = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(scipy_rig)

# scipy's own error at rtol = atol = 1e-12 is ~6e-12 rad (rad/s) on these runs (against
# 1e-13), the engine's RK4 error at 1 ms ~2e-12 (1 ms against 0.5 ms): they agree to ~2e-12.
# 1e-9 leaves room for round-off on other machines and stays far below what a missing
# term costs (leaving out the body strips' cross-flow moves the 2 s pitch step by 4e-2 rad)
TOL = 1e-9
SCIPY_TOL = 1e-12


def _deg(v):
    return {"value": v, "unit": "deg"}


def _engine(s) -> np.ndarray:
    """(n, 6) gimbal angles and rates of the one rig stepped sample by sample, holding the
    scenario's fin command and air velocity over each sample period."""
    sim = RigBatch(s.params, s.config, nthread=1)
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, sim.model.body("tunnel").quat)
    sim.reset(euler=s.initial.euler, euler_rates=s.initial.euler_rates)
    u, air = s.fin_commands(), s.air_velocity()
    out = np.empty((u.shape[0], 6))
    for k in range(u.shape[0]):
        if k:
            sim.set_wind(rot.reshape(3, 3) @ air[k - 1])  # tunnel axes -> world
            sim.command(u[k - 1])
            sim.advance(s.steps_per_sample)
        o = sim.outputs()
        out[k] = np.concatenate([o.euler[0], o.euler_rates[0]])
    return out


def _check(s) -> None:
    x = scipy_rig.scipy_run(s, rtol=SCIPY_TOL, atol=SCIPY_TOL)
    ref = _engine(s)
    err = np.max(np.abs(x - ref), axis=0)
    assert np.all(err < TOL), dict(zip(("phi", "theta", "psi", "phidot", "thetadot",
                                        "psidot"), err, strict=True))


def test_paper_pitch_step_2s():
    """The paper's pitch input U_theta = [8 0 -8 0] deg, 2 s, in ``ideal``."""
    s = load_scenario(REPO / "scenarios" / "paper_pitch_step.yaml",
                      overrides={"config": "ideal", "duration.value": 2})
    assert np.ptp(s.fin_commands()) > 0.1  # the step is there (8 deg)
    _check(s)


def test_three_axes_with_side_wind():
    """All three axes moving and coupled: an initial attitude and rates, a pitch step, a
    yaw doublet, a single-fin step (roll), a steady wind with cross components."""
    s = scenario_from_dict({
        "name": "three_axes", "config": "ideal", "duration": {"value": 2, "unit": "s"},
        "inputs": [
            {"channel": "pitch", "signal": "step", "amplitude": _deg(8)},
            {"channel": "yaw", "signal": "doublet", "amplitude": _deg(5),
             "start": {"value": 0.3, "unit": "s"}, "width": {"value": 0.5, "unit": "s"}},
            {"fin": 2, "signal": "step", "amplitude": _deg(3),
             "start": {"value": 0.5, "unit": "s"}}],
        "wind": {"constant": {"value": [0.5, 1.0, -0.7], "unit": "m/s"}},
        "initial_state": {"euler": _deg([10, -5, 7]),
                          "euler_rates": {"value": [60, 20, -15], "unit": "deg/s"}}})
    _check(s)


def test_missing_physics_is_seen():
    """The comparison can fail: without the body strips' cross-flow the model disagrees
    with the engine far beyond TOL."""
    s = load_scenario(REPO / "scenarios" / "paper_pitch_step.yaml",
                      overrides={"config": "ideal", "duration.value": 2})
    original = scipy_rig.IdealRig.__init__

    def no_strips(self, p):
        original(self, p)
        self.strip_k = 0.0

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(scipy_rig.IdealRig, "__init__", no_strips)
        x = scipy_rig.scipy_run(s, rtol=SCIPY_TOL, atol=SCIPY_TOL)
    assert np.max(np.abs(x - _engine(s))) > 1e3 * TOL
