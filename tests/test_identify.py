"""The identification re-run: it regenerates the shipped preset and meets its targets."""

from __future__ import annotations

import math

import pytest
import yaml

from finrocket_sim import identify, paper
from finrocket_sim.params import preset_path


def _leaves(node, prefix=""):
    for k, v in node.items():
        key = f"{prefix}.{k}" if prefix else k
        if isinstance(v, dict) and "value" in v:
            yield key, v
        elif isinstance(v, dict):
            yield from _leaves(v, key)


def test_rerun_reproduces_shipped_preset():
    fresh = yaml.safe_load(identify.paper_preset_yaml())
    shipped = yaml.safe_load(preset_path("paper").read_text())
    fresh_leaves, shipped_leaves = dict(_leaves(fresh)), dict(_leaves(shipped))
    assert fresh_leaves.keys() == shipped_leaves.keys()
    for key, leaf in fresh_leaves.items():
        # YAML round-trips Python floats exactly (repr); allow only re-run round-off
        assert shipped_leaves[key]["value"] == pytest.approx(leaf["value"], rel=1e-9), key
        assert shipped_leaves[key]["source"] == leaf["source"], key
        assert shipped_leaves[key]["unit"] == leaf["unit"], key


def test_identified_channel_shapes():
    idf = identify.identify()
    # NOTES.md: wn ~ 2.83 rad/s, zeta ~ 0.097, DC gain ~ -0.91 per unit input
    assert idf.wn == pytest.approx(2.83, abs=0.005)
    assert idf.zeta == pytest.approx(0.097, abs=0.0005)
    assert idf.k_pitch / idf.wn**2 == pytest.approx(10 ** (-0.807 / 20), rel=1e-12)
    # the steady roll rate per unit input is v / L_y = K_r / p
    assert idf.speed / paper.FIN_R_CP_M == pytest.approx(idf.k_roll / idf.p_roll, rel=1e-12)
    assert idf.j_xx / idf.j_yy == pytest.approx(0.1206, abs=0.0005)


def test_identified_rig_is_physically_consistent():
    idf = identify.identify()
    lwb = identify.ASSUMED["body.width"][0]
    # the fin's trailing edge is flush with the tail and its CP at quarter chord
    tail = idf.x_nose - idf.length
    assert tail == pytest.approx(paper.FIN_X_CP_M - 0.75 * idf.chord, rel=1e-12)
    assert idf.span == pytest.approx(2 * (paper.FIN_R_CP_M - lwb / 2), rel=1e-12)
    assert 0.01 < idf.chord < 0.2 and 0.5 < idf.length < 3.0
    assert idf.race_mass > 0 and idf.ballast_mass > 0 and idf.tube_mass > 0
    assert 0 < idf.roll_coulomb < idf.roll_static


def test_friction_fit_meets_its_two_published_numbers():
    idf = identify.identify()
    q = 0.5 * identify.ASSUMED["air.density"][0] * idf.speed**2
    kf = idf.area * q * paper.FIN_LIFT_SLOPE_PER_RAD
    ly = paper.FIN_R_CP_M
    # breakaway exactly at 15 deg average deflection
    assert ly * kf * 4 * math.radians(15) == pytest.approx(idf.roll_static, rel=1e-12)
    # at 20 deg the linear aerodynamics balance the sliding friction at 1483 deg/s
    w = math.radians(1483.0)
    fric = (idf.roll_coulomb + (idf.roll_static - idf.roll_coulomb)
            * math.exp(-((w / identify.ROLL_STRIBECK_VELOCITY) ** 2))
            + identify.ROLL_DAMPING * w)
    drive = ly * kf * 4 * math.radians(20) - 4 * ly**2 * kf / idf.speed * w
    assert drive == pytest.approx(fric, rel=1e-9)
