"""The identification re-run: it regenerates the shipped preset and meets its targets."""

from __future__ import annotations

import math

import pytest
import yaml

from finrocket_sim.params import paper, preset_path
from finrocket_sim.params import paper_preset as identify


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


def test_regeneration_is_idempotent():
    # the shipped file is exactly what a regeneration writes (identified values rounded to
    # their 12 significant digits, so a solver's last-bit difference elsewhere changes
    # nothing)
    assert identify.paper_preset_yaml() == preset_path("paper").read_text()


def test_identified_channel_shapes():
    idf = identify.identify()
    # docs/model.md section 6: wn ~ 2.83 rad/s, zeta ~ 0.097, DC gain ~ -0.91 per unit input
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


def test_friction_fit_uses_the_plugins_fin_model():
    """The closed-form fin roll moment of the fit equals the C plugin's at a spinning state
    (rig: stall table, fin drag), so the fitted friction is what the simulator balances."""
    import mujoco

    from finrocket_sim.nonlinear.model import build_model
    from finrocket_sim.params import load_preset

    p = load_preset("paper")
    m = build_model(p, "rig", dry_friction=False)
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    omega, delta = 25.0, -math.radians(20.0)
    d.qvel[m.joint("roll").dofadr[0]] = omega
    for i in range(1, 5):
        d.qpos[m.joint(f"fin{i}").qposadr[0]] = delta
    m.dof_damping[:] = 0.0  # aerodynamics only
    mujoco.mj_forward(m, d)
    plugin = d.qfrc_passive[m.joint("roll").dofadr[0]]
    closed = identify.fin_roll_moment(omega, delta, area=p.fins.area, q=p.q, v=p.air.speed)
    assert plugin == pytest.approx(closed, rel=1e-9)
    # and the breakaway is the fins' moment at rest at 15 deg
    # (the preset's q is made of values written to 12 digits: agreement to ~1e-11)
    idf = identify.identify()
    assert identify.fin_roll_moment(0.0, -math.radians(15.0), area=idf.area, q=p.q,
                                    v=idf.speed) == pytest.approx(idf.roll_static, rel=1e-10)
