"""The design's margins mean what they say: the nonlinear rig loop, broken one channel at a
time, goes unstable at the delay and the gain `design` predicts on the linearised rig.

The linear figures are python-control's margins of the finite-difference `rig` plant
(`finrocket_sim.control.design.analyse`); the nonlinear ones are measured by bisection on
the MuJoCo rig with friction, servo slew, stall and IMU noise
(`finrocket_sim.runs.loop_checks`). Measured (LQR, paper preset, pitch / yaw / roll):
DM 220 / 225 / 149 ms against 210 / 214 / 149 ms; GM 19.0 / 19.1 / 16.3 dB against
20.0 / 20.2 / 17.1 dB.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from finrocket_sim.control import mixing
from finrocket_sim.control.files import load_controller
from finrocket_sim.params import load_preset
from finrocket_sim.runs.loop_checks import ChannelPerturbation, check_margins

ROOT = Path(__file__).resolve().parents[2]
P = load_preset("paper")


def test_channel_perturbation_delays_and_scales_one_channel_only():
    pert = ChannelPerturbation("yaw", delay_steps=2, gain=3.0)
    u = [np.array([0.1, 0.2 * k, 0.05]) for k in range(1, 5)]
    out = [mixing.unmix(pert(mixing.mix(x))) for x in u]
    for k, o in enumerate(out):
        np.testing.assert_allclose(o[[0, 2]], u[k][[0, 2]], atol=1e-15)  # untouched
        want = 3.0 * u[k - 2][1] if k >= 2 else 0.0  # two steps late, tripled
        assert o[1] == pytest.approx(want, abs=1e-15)


@pytest.mark.slow
def test_nonlinear_margins_match_the_linear_design_within_8_percent_and_1_5_db():
    """About 80 s: three axes, two bisections each, 12 s of closed loop per trial."""
    checks = check_margins(lambda: load_controller(ROOT / "controllers" / "lqr.yaml", P), P,
                           rel_tol=0.02)
    for c in checks:
        print(f"{c.axis}: DM {c.nonlinear_dm_s * 1e3:.0f} ms (linear {c.linear_dm_s * 1e3:.0f}),"
              f" GM {c.nonlinear_gm_db:.1f} dB (linear {c.linear_gm_db:.1f})")
        # the linear rig model leaves out friction, slew and stall; measured within 5.1 %
        # and 1.1 dB: 8 % and 1.5 dB hold that with the bisection's 2 % resolution on top
        assert c.dm_ratio == pytest.approx(1.0, abs=0.08), c
        assert abs(c.nonlinear_gm_db - c.linear_gm_db) <= 1.5, c
        # a margin below the perturbation resolution would be no measurement at all
        assert c.nonlinear_dm_s > 50 * P.simulation.timestep and math.isfinite(c.gm_ratio)
