"""The design's margins mean what they say: the nonlinear rig loop, broken one channel at a
time, goes unstable at the delay and the gain `design` predicts on the linearised rig.

The linear figures are python-control's margins of the finite-difference `rig` plant
(`finrocket_sim.control.design.analyse`); the nonlinear ones are measured by a batched
bisection on the MuJoCo rig with friction, servo slew, stall and IMU noise
(`finrocket_sim.runs.loop_checks`). Measured (LQR, paper preset, pitch / yaw / roll):
DM 220 / 222 / 148 ms against 210 / 214 / 149 ms; GM 18.9 / 19.2 / 16.3 dB against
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
from finrocket_sim.runs.loop_checks import (
    ChannelPerturbation,
    check_margins,
    fly_perturbed_loop,
)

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


def test_channel_perturbation_gives_each_run_its_own_delay_and_gain():
    pert = ChannelPerturbation("pitch", delay_steps=[0, 1, 0], gain=[1.0, 1.0, 2.0])
    first, second = np.array([0.1, 0.0, 0.0]), np.array([0.3, 0.0, 0.0])
    out = [mixing.unmix(pert(mixing.mix(np.tile(u, (3, 1)))))[:, 0] for u in (first, second)]
    np.testing.assert_allclose(out[0], [0.1, 0.0, 0.2], atol=1e-15)
    np.testing.assert_allclose(out[1], [0.3, 0.1, 0.6], atol=1e-15)


def _lqr():
    return load_controller(ROOT / "controllers" / "lqr.yaml", P)


def test_a_perturbed_run_gives_the_same_bits_alone_as_in_a_batch():
    # the batched margin search relies on it: a verdict does not depend on the batch
    delays, gains = [0, 30, 0], [1.0, 1.0, 8.0]
    t, batch = fly_perturbed_loop(_lqr, P, "pitch", delay_steps=delays, gains=gains,
                                  duration_s=1.5)
    for i, (d, k) in enumerate(zip(delays, gains, strict=True)):
        _, alone = fly_perturbed_loop(_lqr, P, "pitch", delay_steps=[d], gains=[k],
                                      duration_s=1.5)
        for key, v in alone.log.items():
            np.testing.assert_array_equal(batch.log[key][i], v[0], err_msg=key)
        np.testing.assert_array_equal(batch.controller_fins[i], alone.controller_fins[0])
    # and the perturbations act: the three runs differ
    assert not np.array_equal(batch.log["U"][0], batch.log["U"][1])
    assert not np.array_equal(batch.log["U"][0], batch.log["U"][2])


@pytest.mark.slow
def test_nonlinear_margins_match_the_linear_design_within_8_percent_and_1_5_db():
    """About 45 s: three axes, the delay and the gain search of each flown together, two
    rounds of one rig batch each (about 20 and 14 runs of 12 s)."""
    checks = check_margins(_lqr, P, rel_tol=0.02)
    for c in checks:
        print(f"{c.axis}: DM {c.nonlinear_dm_s * 1e3:.0f} ms (linear {c.linear_dm_s * 1e3:.0f}),"
              f" GM {c.nonlinear_gm_db:.1f} dB (linear {c.linear_gm_db:.1f})")
        # the linear rig model leaves out friction, slew and stall; measured within 4.8 %
        # and 1.1 dB: 8 % and 1.5 dB hold that with the search's 2 % resolution on top
        assert c.dm_ratio == pytest.approx(1.0, abs=0.08), c
        assert abs(c.nonlinear_gm_db - c.linear_gm_db) <= 1.5, c
        # a margin below the perturbation resolution would be no measurement at all
        assert c.nonlinear_dm_s > 50 * P.simulation.timestep and math.isfinite(c.gm_ratio)
