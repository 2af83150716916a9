"""Mixing between channel commands and fins, and the roll resolution, against first
principles: the paper's fin patterns, exact inversion, and the rig's response."""

from __future__ import annotations

import math

import numpy as np

from finrocket_sim.control import mixing
from finrocket_sim.core.names import CHANNELS


def test_mixing_columns_are_the_paper_patterns():
    for c, axis in enumerate(mixing.CHANNEL_ORDER):
        np.testing.assert_array_equal(mixing.MIX[:, c], CHANNELS[axis][0])


def test_mixing_is_exactly_invertible():
    rng = np.random.default_rng(1)
    # dyadic numbers: every product and sum in mix/unmix is exact in binary floating point
    u = rng.integers(-64, 64, size=(50, 3)) / 8.0
    np.testing.assert_array_equal(mixing.unmix(mixing.mix(u)), u)
    np.testing.assert_array_equal(mixing.UNMIX @ mixing.MIX, np.eye(3))


def test_unmix_drops_only_the_pattern_that_moves_no_axis():
    # the fourth pattern [1, -1, 1, -1] is orthogonal to the three channels
    np.testing.assert_array_equal(mixing.unmix(np.array([1.0, -1.0, 1.0, -1.0])), np.zeros(3))


def test_resolve_is_a_rotation_and_the_identity_at_zero_roll():
    u = np.array([0.3, -0.2, 0.1])
    np.testing.assert_array_equal(mixing.resolve(u, 0.0), u)
    for phi in (0.4, 2.0, -1.1):
        r = mixing.resolve(u, phi)
        assert math.isclose(np.hypot(*r[:2]), np.hypot(*u[:2]), rel_tol=1e-15)
        assert r[2] == u[2]
        np.testing.assert_allclose(mixing.resolve(r, -phi), u, rtol=0, atol=1e-15)


def test_resolved_pitch_command_pitches_the_rolled_rig():
    """At 90 deg of roll the body's pitch fins act about the gimbal's yaw axis: a resolved
    pitch command must still move theta (and hardly psi), with the sign of the unrolled
    rig's pitch response."""
    from finrocket_sim.nonlinear.batch import RigBatch
    from finrocket_sim.params import load_preset

    p = load_preset("paper")
    u = np.array([math.radians(2.0), 0.0, 0.0])
    moved = {}
    for phi in (0.0, math.pi / 2):
        sim = RigBatch(p, "ideal", nthread=1)
        sim.reset(euler=(phi, 0.0, 0.0))
        sim.command(mixing.mix(mixing.resolve(u, phi)))
        sim.advance(300)
        moved[phi] = sim.outputs().euler[0]
    th0, th90 = moved[0.0][1], moved[math.pi / 2][1]
    assert th0 < 0  # the paper's pitch channel has a negative gain
    # same sign and size within 5 %: the rolled rig differs only by second-order coupling
    # (gyroscopic terms need a roll rate; the rig is at rest in roll)
    assert math.isclose(th90, th0, rel_tol=0.05)
    assert abs(moved[math.pi / 2][2]) < 0.05 * abs(th0)  # the same 5 %: coupling into psi
