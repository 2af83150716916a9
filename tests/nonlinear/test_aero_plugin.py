"""Tests of the finrocket.aero and finrocket.stribeck MuJoCo engine plugins (C library).

The aerodynamics are checked against tests/nonlinear/aero_oracle.py, an independent pure-numpy
implementation; MuJoCo is used there only to map the oracle's body wrench to generalized forces.
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import math
import os
import sys

import mujoco
import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from finrocket_sim.nonlinear.plugins import (
    AERO_NSTATE,
    AERO_PLUGIN,
    AERO_STATE,
    STRIBECK_PLUGIN,
    aero_config_attributes,
    aero_state_index,
    aero_state_slice,
    load_plugins,
    stribeck_config_attributes,
)

sys.path.insert(0, os.path.dirname(__file__))
import aero_oracle as oracle  # noqa: E402

load_plugins()

# Generalized forces of the plugin and of the oracle are the same sums of O(20) surface terms,
# evaluated in a different order with differently factored expressions; in double precision the
# difference is a few 1e-16 of the size of the terms summed. 1e-9 of that size (the oracle's
# `scale`) leaves ample margin for this while still catching any modelling difference (a wrong
# sign, factor or frame shows up at >= 1e-3). The absolute floor 1e-12 N m covers states whose
# forces are all nearly zero.
RTOL = 1e-9
ATOL = 1e-12

BASE = oracle.AeroConfig()
TABLE = dict(fin_alpha=oracle.TABLE_ALPHA, fin_cl=oracle.TABLE_CL)


# ------------------------------------------------------------------------------------------------
# models


def _aero_extension(cfg: oracle.AeroConfig) -> str:
    conf = "".join(f'<config key="{k}" value="{v}"/>' for k, v in cfg.config_items())
    return (
        f'<extension><plugin plugin="{AERO_PLUGIN}"><instance name="aero">{conf}</instance>'
        "</plugin></extension>"
    )


def _fin_bodies(cfg: oracle.AeroConfig) -> str:
    """Four fins on hinges about their outward span axes (deflection='joint')."""
    out = []
    for i in range(1, 5):
        g = (i - 1) * math.pi / 2
        c, s = round(math.cos(g)), round(math.sin(g))
        pos = f"{cfg.fin_x} {cfg.fin_r * c} {cfg.fin_r * s}"
        out.append(
            f'<body name="fin{i}_body" pos="{pos}">'
            f'<joint name="fin{i}" type="hinge" axis="0 {c} {s}"/>'
            '<geom type="box" size="0.02 0.005 0.005" mass="0.01"/></body>'
        )
    return "".join(out)


_DUMMY_ACTUATORS = (
    "<actuator>"
    + "".join(f'<general name="fin{i}" joint="roll" gear="0"/>' for i in range(1, 5))
    + "</actuator>"
)


@functools.cache
def gimbal_model(cfg: oracle.AeroConfig) -> mujoco.MjModel:
    """Rocket on yaw(z)-pitch(y)-roll(x) hinges inside a tunnel body rotated pi about x."""
    fins = _fin_bodies(cfg) if cfg.deflection == "joint" else ""
    acts = _DUMMY_ACTUATORS if cfg.deflection == "ctrl" else ""
    xml = f"""
    <mujoco model="gimbal">
      <option timestep="0.001" integrator="RK4"/>
      {_aero_extension(cfg)}
      <worldbody>
        <body name="tunnel" pos="0 0 1" quat="0 1 0 0">
          <body name="rocket">
            <plugin instance="aero"/>
            <joint name="yaw" type="hinge" axis="0 0 1"/>
            <joint name="pitch" type="hinge" axis="0 1 0"/>
            <joint name="roll" type="hinge" axis="1 0 0"/>
            <geom type="capsule" fromto="-0.3 0 0 0.3 0 0" size="0.03" mass="0.8"/>
            {fins}
          </body>
        </body>
      </worldbody>
      {acts}
    </mujoco>"""
    return mujoco.MjModel.from_xml_string(xml)


@functools.cache
def free_model(cfg: oracle.AeroConfig) -> mujoco.MjModel:
    """Free-flying rocket (ctrl deflections): exercises a moving body origin (v0 != 0)."""
    xml = f"""
    <mujoco model="free">
      <option timestep="0.001" integrator="RK4" gravity="0 0 0"/>
      {_aero_extension(cfg)}
      <worldbody>
        <body name="rocket" pos="0 0 1">
          <plugin instance="aero"/>
          <freejoint name="free"/>
          <geom type="capsule" fromto="-0.3 0 0 0.3 0 0" size="0.03" mass="0.8"/>
          <body name="dummy" pos="0 0 0"><joint name="roll" type="hinge" axis="1 0 0"/>
            <geom type="sphere" size="0.01" mass="0.01"/></body>
        </body>
      </worldbody>
      {_DUMMY_ACTUATORS}
    </mujoco>"""
    return mujoco.MjModel.from_xml_string(xml)


def _state_slice(m: mujoco.MjModel) -> slice:
    return aero_state_slice(m, "aero")


def _deltas(m: mujoco.MjModel, d: mujoco.MjData, cfg: oracle.AeroConfig) -> np.ndarray:
    if cfg.deflection == "ctrl":
        return np.array([d.actuator(f"fin{i}").ctrl[0] for i in range(1, 5)])
    return np.array([d.joint(f"fin{i}").qpos[0] for i in range(1, 5)])


def _generalized(m, d, body: int, force_b, moment_b) -> np.ndarray:
    """Map a body-frame wrench (about the body origin) to generalized forces via mj_jacBody."""
    R = d.xmat[body].reshape(3, 3)
    jacp = np.zeros((3, m.nv))
    jacr = np.zeros((3, m.nv))
    mujoco.mj_jacBody(m, d, jacp, jacr, body)
    return jacp.T @ (R @ force_b) + jacr.T @ (R @ moment_b)


def _quat_to_mat(q) -> np.ndarray:
    w, x, y, z = np.asarray(q) / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


# ------------------------------------------------------------------------------------------------
# interface


def test_interface_constants():
    assert AERO_PLUGIN == "finrocket.aero"
    assert STRIBECK_PLUGIN == "finrocket.stribeck"
    assert AERO_STATE == (
        "wind_x",
        "wind_y",
        "wind_z",
        "fin_lift_scale",
        "body_lift_scale",
        "drag_scale",
    )
    assert AERO_NSTATE == 6
    assert [aero_state_index(n) for n in AERO_STATE] == list(range(6))
    with pytest.raises(KeyError):
        aero_state_index("nope")
    assert set(aero_config_attributes()) == {k for k, _ in dataclasses.asdict(BASE).items()}
    assert "fin_alpha" not in aero_config_attributes(required_only=True)
    assert stribeck_config_attributes() == ("joints", "static", "coulomb", "stribeck_velocity")
    assert load_plugins() == load_plugins()  # idempotent


def test_missing_library_message(monkeypatch):
    import finrocket_sim.nonlinear.plugins as plugins

    monkeypatch.setattr(plugins.glob, "glob", lambda pattern: [])
    with pytest.raises(RuntimeError, match=r"pip install -e \."):
        plugins.plugin_library_path()


def test_reset_writes_default_state():
    m = gimbal_model(BASE)
    d = mujoco.MjData(m)
    sl = _state_slice(m)
    np.testing.assert_array_equal(d.plugin_state[sl], [-BASE.wind_speed, 0, 0, 1, 1, 1])
    d.plugin_state[sl] = [1, 2, 3, 4, 5, 6]
    mujoco.mj_resetData(m, d)
    np.testing.assert_array_equal(d.plugin_state[sl], [-BASE.wind_speed, 0, 0, 1, 1, 1])


@pytest.mark.parametrize(
    "change, message",
    [
        (dict(rho="abc"), "'rho'"),
        (dict(body_nstrips="2.5"), "'body_nstrips'"),
        (dict(drag_mode="sideways"), "'drag_mode'"),
        (dict(deflection="servo"), "'deflection'"),
        (dict(fin_alpha=(0.2, 0.1), fin_cl=(0.7, 0.3)), "'fin_alpha'"),
        (dict(fin_alpha=(0.2,), fin_cl=(0.7, 0.3)), "'fin_cl'"),
    ],
)
def test_invalid_config_is_rejected(change, message):
    cfg = dataclasses.replace(BASE, **change)
    with pytest.raises(Exception, match=message):
        gimbal_model(cfg)


def test_missing_config_is_rejected():
    items = [(k, v) for k, v in BASE.config_items() if k != "fin_cd0"]
    conf = "".join(f'<config key="{k}" value="{v}"/>' for k, v in items)
    model = f"""<mujoco><extension><plugin plugin="{AERO_PLUGIN}"><instance name="aero">{conf}
      </instance></plugin></extension><worldbody><body name="rocket"><plugin instance="aero"/>
      <joint name="roll" axis="1 0 0"/><geom size="0.1"/></body></worldbody>
      {_DUMMY_ACTUATORS}</mujoco>"""
    with pytest.raises(Exception, match="'fin_cd0'"):
        mujoco.MjModel.from_xml_string(model)


def test_missing_actuator_is_rejected():
    conf = "".join(f'<config key="{k}" value="{v}"/>' for k, v in BASE.config_items())
    model = f"""<mujoco><extension><plugin plugin="{AERO_PLUGIN}"><instance name="aero">{conf}
      </instance></plugin></extension><worldbody><body name="rocket"><plugin instance="aero"/>
      <joint name="roll" axis="1 0 0"/><geom size="0.1"/></body></worldbody></mujoco>"""
    with pytest.raises(Exception, match="fin1"):
        mujoco.MjModel.from_xml_string(model)


def test_unattached_aero_instance_is_rejected():
    conf = "".join(f'<config key="{k}" value="{v}"/>' for k, v in BASE.config_items())
    model = f"""<mujoco><extension><plugin plugin="{AERO_PLUGIN}"><instance name="aero">{conf}
      </instance></plugin></extension><worldbody><body name="rocket">
      <joint name="roll" axis="1 0 0"/><geom size="0.1"/></body></worldbody>
      {_DUMMY_ACTUATORS}</mujoco>"""
    with pytest.raises(Exception, match="attached"):
        mujoco.MjModel.from_xml_string(model)


# ------------------------------------------------------------------------------------------------
# plugin vs oracle

angle = st.floats(-math.pi, math.pi, allow_nan=False)
rate = st.floats(-15.0, 15.0, allow_nan=False)
deflection = st.floats(-0.6, 0.6, allow_nan=False)
wind_component = st.floats(-25.0, 25.0, allow_nan=False)
scale = st.floats(0.0, 2.0, allow_nan=False)


def _check_against_oracle(m, d, cfg, body, R, omega_b, v0_b):
    mujoco.mj_forward(m, d)
    state = d.plugin_state[_state_slice(m)].copy()
    deltas = _deltas(m, d, cfg)
    wind_b = R.T @ state[:3]
    if not cfg.fin_alpha:
        # without a table C_L jumps from +cla*pi to -cla*pi at alpha = +-pi: stay away from it
        for i in range(1, 5):
            a = oracle.fin_alpha(cfg, i, deltas[i - 1], wind_b, v0_b, omega_b)
            assume(math.pi - abs(a) > 1e-6)
    force, moment, term_scale = oracle.body_wrench(cfg, R, omega_b, v0_b, state[:3], deltas, state)
    expected = _generalized(m, d, body, force, moment)
    tol = RTOL * max(term_scale, np.abs(expected).max()) + ATOL
    np.testing.assert_allclose(d.qfrc_passive, expected, rtol=0, atol=tol)


@settings(max_examples=250, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    table=st.booleans(),
    drag_mode=st.sampled_from(["axial", "flow"]),
    deflection_mode=st.sampled_from(["ctrl", "joint"]),
    q=st.tuples(angle, angle, angle),
    qdot=st.tuples(rate, rate, rate),
    deltas=st.tuples(deflection, deflection, deflection, deflection),
    wind=st.tuples(wind_component, wind_component, wind_component),
    scales=st.tuples(scale, scale, scale),
)
def test_gimbal_matches_oracle(table, drag_mode, deflection_mode, q, qdot, deltas, wind, scales):
    cfg = dataclasses.replace(
        BASE, drag_mode=drag_mode, deflection=deflection_mode, **(TABLE if table else {})
    )
    m = gimbal_model(cfg)
    d = mujoco.MjData(m)
    for name, value, rate_ in zip(("yaw", "pitch", "roll"), q, qdot, strict=True):
        d.joint(name).qpos = value
        d.joint(name).qvel = rate_
    for i, delta in enumerate(deltas, start=1):
        if deflection_mode == "ctrl":
            d.actuator(f"fin{i}").ctrl = delta
        else:
            d.joint(f"fin{i}").qpos = delta
            d.joint(f"fin{i}").qvel = 0.3 * delta  # fin rates must not matter
    d.plugin_state[_state_slice(m)] = [*wind, *scales]
    mujoco.mj_kinematics(m, d)

    body = m.body("rocket").id
    R = oracle.gimbal_rotation(*q)
    # the rig kinematics of the oracle agree with MuJoCo's (checks the frame conventions)
    np.testing.assert_allclose(d.xmat[body].reshape(3, 3), R, atol=1e-12)
    omega_b = oracle.gimbal_omega(*q, *qdot)
    _check_against_oracle(m, d, cfg, body, R, omega_b, np.zeros(3))
    if deflection_mode == "joint":
        fin_dofs = [m.joint(f"fin{i}").dofadr[0] for i in range(1, 5)]
        assert np.all(d.qfrc_passive[fin_dofs] == 0)  # forces act on the rocket body only


@settings(max_examples=120, deadline=None)
@given(
    table=st.booleans(),
    drag_mode=st.sampled_from(["axial", "flow"]),
    quat=st.tuples(*[st.floats(-1, 1, allow_nan=False)] * 4).filter(
        lambda x: np.linalg.norm(x) > 0.1
    ),
    vel=st.tuples(*[st.floats(-10, 10, allow_nan=False)] * 6),
    deltas=st.tuples(deflection, deflection, deflection, deflection),
    wind=st.tuples(wind_component, wind_component, wind_component),
    scales=st.tuples(scale, scale, scale),
)
def test_free_body_matches_oracle(table, drag_mode, quat, vel, deltas, wind, scales):
    cfg = dataclasses.replace(BASE, drag_mode=drag_mode, **(TABLE if table else {}))
    m = free_model(cfg)
    d = mujoco.MjData(m)
    quat = np.asarray(quat) / np.linalg.norm(quat)
    d.qpos[3:7] = quat
    d.qvel[:6] = vel  # world linear velocity of the origin, body-frame angular velocity
    for i, delta in enumerate(deltas, start=1):
        d.actuator(f"fin{i}").ctrl = delta
    d.plugin_state[_state_slice(m)] = [*wind, *scales]
    mujoco.mj_kinematics(m, d)

    body = m.body("rocket").id
    R = _quat_to_mat(quat)
    np.testing.assert_allclose(d.xmat[body].reshape(3, 3), R, atol=1e-12)
    v0_b = R.T @ np.asarray(vel[:3])
    _check_against_oracle(m, d, cfg, body, R, np.asarray(vel[3:]), v0_b)


# ------------------------------------------------------------------------------------------------
# special states


def _free_wrench(cfg, deltas, wind=None):
    """(force, moment) body frame = world frame, free rocket at rest at identity attitude."""
    m = free_model(cfg)
    d = mujoco.MjData(m)
    for i, delta in enumerate(deltas, start=1):
        d.actuator(f"fin{i}").ctrl = delta
    if wind is not None:
        d.plugin_state[_state_slice(m)][:3] = wind
    mujoco.mj_forward(m, d)
    return d.qfrc_passive[:3].copy(), d.qfrc_passive[3:6].copy()


@pytest.mark.parametrize("table", [False, True])
@pytest.mark.parametrize("drag_mode", ["axial", "flow"])
def test_zero_flow_gives_exactly_zero(table, drag_mode):
    cfg = dataclasses.replace(BASE, drag_mode=drag_mode, **(TABLE if table else {}))
    for m in (gimbal_model(cfg), free_model(cfg)):
        d = mujoco.MjData(m)
        d.qpos[:3] = [0.3, -0.2, 0.1]  # gimbal angles, or a free-body position
        d.ctrl[:] = [0.1, -0.2, 0.3, -0.4]
        d.plugin_state[_state_slice(m)][:3] = 0.0
        mujoco.mj_forward(m, d)
        assert np.all(d.qfrc_passive == 0.0)


@pytest.mark.parametrize("table", [False, True])
def test_mirror_symmetry(table):
    cfg = dataclasses.replace(BASE, **(TABLE if table else {}))
    delta = 0.08
    # Tolerances: at identity attitude with the flow along -x all cross-axis terms cancel
    # exactly in exact arithmetic (fin mount angles use exact cos/sin); what is left is round-off
    # of terms of size |F|, so 1e-12 relative is generous.
    f1, m1 = _free_wrench(cfg, [delta, 0, 0, 0])
    f3, m3 = _free_wrench(cfg, [0, 0, delta, 0])
    tol = 1e-12 * (np.abs(f1).max() + np.abs(m1).max())
    assert abs(m1[1]) > 1e-4
    np.testing.assert_allclose(m3[1], -m1[1], atol=tol)  # opposite pitch
    np.testing.assert_allclose(m3[0], m1[0], atol=tol)  # same roll
    np.testing.assert_allclose(f3[2], -f1[2], atol=tol)  # opposite normal force

    f2, m2 = _free_wrench(cfg, [0, delta, 0, 0])
    f4, m4 = _free_wrench(cfg, [0, 0, 0, delta])
    assert abs(m2[2]) > 1e-4
    np.testing.assert_allclose(m4[2], -m2[2], atol=tol)  # opposite yaw
    np.testing.assert_allclose(m4[0], m2[0], atol=tol)  # same roll
    np.testing.assert_allclose(f4[1], -f2[1], atol=tol)  # opposite side force
    # a fin on the y axis and one on the z axis are the same fin rotated by 90 deg
    np.testing.assert_allclose(m2[2], m1[1], atol=tol)
    np.testing.assert_allclose(m2[0], m1[0], atol=tol)

    fa, ma = _free_wrench(cfg, [delta] * 4)
    assert abs(ma[0]) > 1e-4
    np.testing.assert_allclose(ma[0], 4 * m1[0], rtol=1e-12)  # pure roll, 4x one fin's
    np.testing.assert_allclose([fa[1], fa[2], ma[1], ma[2]], 0, atol=tol)
    assert fa[0] < 0  # only drag remains, backwards


def test_weathercock_stability():
    """Nose up: lift is up (body -z) and the fins behind the CM pitch the nose back down."""
    theta, V = 0.1, BASE.wind_speed
    # free rocket at identity attitude, flow of a nose-up attitude: u = (-V cos, 0, -V sin)
    force, moment = _free_wrench(
        BASE, [0] * 4, wind=[-V * math.cos(theta), 0, -V * math.sin(theta)]
    )
    assert force[2] < 0 and moment[1] < 0
    # the same on the gimbal: pitch hinge +theta is nose up (body x tilts towards world +z)
    m = gimbal_model(BASE)
    d = mujoco.MjData(m)
    d.joint("pitch").qpos = theta
    mujoco.mj_forward(m, d)
    assert d.xmat[m.body("rocket").id][6] > 0  # world z component of body x
    pitch = d.qfrc_passive[m.joint("pitch").dofadr[0]]
    np.testing.assert_allclose(pitch, moment[1], rtol=1e-9)


@pytest.mark.parametrize("table", [False, True])
def test_small_deflection_pitch_moment_closed_form(table):
    cfg = dataclasses.replace(BASE, **(TABLE if table else {}))
    m = gimbal_model(cfg)
    d = mujoco.MjData(m)
    eps = 1e-3
    d.actuator("fin1").ctrl = eps
    d.actuator("fin3").ctrl = -eps
    mujoco.mj_forward(m, d)
    q = 0.5 * cfg.rho * cfg.wind_speed**2
    expected = cfg.fin_x * cfg.fin_area * q * cfg.fin_cla * (eps - (-eps))
    pitch = d.qfrc_passive[m.joint("pitch").dofadr[0]]
    # the linear closed form holds to O(eps^2) relative (here the flow is exactly axial, so the
    # lift is exactly normal and the fin drag has no pitch arm: it even holds to round-off);
    # 10*eps^2 relative bounds the O(eps^2) term.
    np.testing.assert_allclose(pitch, expected, rtol=10 * eps**2)
    assert pitch < 0  # fins behind the CM: trailing-edge-down fin 1 pitches nose down
    yaw = d.qfrc_passive[m.joint("yaw").dofadr[0]]
    roll = d.qfrc_passive[m.joint("roll").dofadr[0]]
    assert abs(yaw) < 1e-12 * abs(expected) and abs(roll) < 1e-12 * abs(expected)


def test_scales_are_linear():
    cfg = dataclasses.replace(BASE, drag_mode="flow")
    m = gimbal_model(cfg)
    d = mujoco.MjData(m)
    d.qpos[:3] = [0.2, 0.15, 0.4]
    d.qvel[:3] = [0.5, -1.0, 2.0]
    d.ctrl[:] = [0.05, -0.1, 0.02, 0.07]
    sl = _state_slice(m)

    def qfrc(scales):
        d.plugin_state[sl] = [-12.0, 1.0, 0.5, *scales]
        mujoco.mj_forward(m, d)
        return d.qfrc_passive.copy()

    parts = [qfrc(s) for s in ([1, 0, 0], [0, 1, 0], [0, 0, 1])]
    total = qfrc([1, 1, 1])
    # fin lift, body lift and all drag are separate terms: the total is their sum (round-off)
    np.testing.assert_allclose(total, sum(parts), rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(qfrc([2, 0, 0]), 2 * parts[0], rtol=1e-12, atol=1e-14)
    assert np.all(qfrc([0, 0, 0]) == 0)


# ------------------------------------------------------------------------------------------------
# determinism: copy, Batch, rollout


def _random_start(m, rng, d):
    d.qpos[:3] = rng.uniform(-0.5, 0.5, 3)
    d.qvel[:3] = rng.uniform(-2, 2, 3)
    d.ctrl[:] = rng.uniform(-0.2, 0.2, 4)


def test_copy_data_steps_identically():
    cfg = dataclasses.replace(BASE, drag_mode="flow", **TABLE)
    m = gimbal_model(cfg)
    rng = np.random.default_rng(1)
    d = mujoco.MjData(m)
    _random_start(m, rng, d)
    d.plugin_state[_state_slice(m)][:3] = [-10.0, 2.0, -1.0]
    for _ in range(20):
        mujoco.mj_step(m, d)
    d2 = copy.copy(d)
    d3 = mujoco.MjData(m)
    mujoco.mj_copyData(d3, m, d)
    for _ in range(50):
        for dd in (d, d2, d3):
            mujoco.mj_step(m, dd)
    for dd in (d2, d3):
        np.testing.assert_array_equal(dd.qpos, d.qpos)
        np.testing.assert_array_equal(dd.qvel, d.qvel)
        np.testing.assert_array_equal(dd.qfrc_passive, d.qfrc_passive)
    del d2, d3  # destroy of copied plugin data must not double-free
    assert np.all(np.isfinite(d.qpos))


def test_batch_bit_identical_to_serial():
    from mujoco.batch import Batch

    cfg = dataclasses.replace(BASE, drag_mode="flow")
    m = gimbal_model(cfg)
    nsim, nstep = 8, 40
    rng = np.random.default_rng(2)
    winds = rng.uniform(-20, 5, (nsim, 3))
    starts = []
    for k in range(nsim):
        d = mujoco.MjData(m)
        _random_start(m, rng, d)
        st_ = d.plugin_state[_state_slice(m)]
        st_[:3] = winds[k]
        st_[3:] = rng.uniform(0.5, 1.5, 3)
        starts.append(d)

    batch = Batch(m, nsim=nsim, nthread=4)
    batch.reset()
    qpos, qvel, ctrl = batch.bind("qpos"), batch.bind("qvel"), batch.bind("ctrl")
    plugin_state = batch.bind("plugin_state")
    for k, d in enumerate(starts):
        qpos[k], qvel[k], ctrl[k] = d.qpos, d.qvel, d.ctrl
        plugin_state[k] = d.plugin_state
    batch.step(nstep=nstep)

    for k, d in enumerate(starts):
        for _ in range(nstep):
            mujoco.mj_step(m, d)
        np.testing.assert_array_equal(qpos[k], d.qpos)
        np.testing.assert_array_equal(qvel[k], d.qvel)
    # different winds gave different motions
    assert len({tuple(q) for q in qpos}) == nsim


def test_rollout_bit_identical_to_serial():
    from mujoco import rollout

    cfg = dataclasses.replace(BASE, drag_mode="axial", **TABLE)
    m = gimbal_model(cfg)
    nsim, nstep = 8, 30
    rng = np.random.default_rng(3)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    size = mujoco.mj_stateSize(m, spec)
    init = np.zeros((nsim, size))
    ctrls = rng.uniform(-0.2, 0.2, (nsim, nstep, m.nu))
    serial = []
    for k in range(nsim):
        d = mujoco.MjData(m)
        _random_start(m, rng, d)
        d.plugin_state[_state_slice(m)][:3] = rng.uniform(-20, 5, 3)
        mujoco.mj_getState(m, d, init[k], spec)
        for t in range(nstep):
            d.ctrl[:] = ctrls[k, t]
            mujoco.mj_step(m, d)
        serial.append(d)
    datas = [mujoco.MjData(m) for _ in range(3)]
    state, _ = rollout.rollout(m, datas, init, ctrls)
    for k, d in enumerate(serial):
        final = np.zeros(size)
        mujoco.mj_getState(m, d, final, spec)
        np.testing.assert_array_equal(state[k, -1], final)


def test_model_switch_reparses_config():
    """One MjData stepped with two models of different config uses each model's config."""
    m1 = gimbal_model(BASE)
    m2 = gimbal_model(dataclasses.replace(BASE, rho=2 * BASE.rho))
    d = mujoco.MjData(m1)
    d.qpos[:3] = [0.1, 0.2, 0.3]
    mujoco.mj_forward(m1, d)
    f1 = d.qfrc_passive.copy()
    mujoco.mj_forward(m2, d)
    f2 = d.qfrc_passive.copy()
    mujoco.mj_forward(m1, d)
    np.testing.assert_allclose(f2, 2 * f1, rtol=1e-12)  # every term is linear in rho
    np.testing.assert_array_equal(d.qfrc_passive, f1)


# ------------------------------------------------------------------------------------------------
# Stribeck friction

F_S, F_C, W_S, DAMPING = 0.02, 0.012, 0.05, 1e-3


def stribeck_model(with_aero_body: bool = False) -> mujoco.MjModel:
    """Roll bearing with frictionloss F_s; the stribeck instance is attached to no body."""
    xml = f"""
    <mujoco>
      <option timestep="0.001" integrator="RK4" gravity="0 0 0"/>
      <extension><plugin plugin="{STRIBECK_PLUGIN}"><instance name="bearings">
        <config key="joints" value="roll"/>
        <config key="static" value="{F_S!r}"/>
        <config key="coulomb" value="{F_C!r}"/>
        <config key="stribeck_velocity" value="{W_S!r}"/>
      </instance></plugin></extension>
      <worldbody><body name="rotor">
        <joint name="roll" type="hinge" axis="1 0 0" frictionloss="{F_S!r}" damping="{DAMPING}"
               solreffriction="0.002 1" solimpfriction="0.9999 0.9999 0.001"/>
        <geom type="cylinder" size="0.04 0.2" quat="0.7071068 0 0.7071068 0" mass="1"/>
      </body></worldbody>
    </mujoco>"""
    return mujoco.MjModel.from_xml_string(xml)


def test_stribeck_static_friction_holds():
    m = stribeck_model()
    d = mujoco.MjData(m)
    d.qfrc_applied[0] = 0.9 * F_S
    for _ in range(500):
        mujoco.mj_step(m, d)
    # MuJoCo's frictionloss is a soft constraint: under a sub-static load it creeps at
    # v = (1 - d) * A * tau * timeconst / 2 (A: inverse inertia, d: solimp[0]); with the stiff
    # solref/solimp of the model that is ~2e-6 rad/s (with the defaults 0.02/0.9 it would be
    # ~0.02 rad/s, i.e. 0.5 w_s, and the Stribeck drop would feed the creep). 1e-3*w_s bounds it.
    assert abs(d.qvel[0]) < 1e-3 * W_S
    assert abs(d.qpos[0]) < 1e-5


def test_stribeck_sliding_friction_is_coulomb():
    m = stribeck_model()
    d = mujoco.MjData(m)
    w = 40 * W_S
    d.qvel[0] = w
    mujoco.mj_forward(m, d)
    plugin = d.qfrc_passive[0] + DAMPING * w  # qfrc_passive = plugin - damping * w
    expected_plugin = (F_S - F_C) * (1 - math.exp(-((w / W_S) ** 2)))
    np.testing.assert_allclose(plugin, expected_plugin, rtol=1e-12)
    total = d.qfrc_constraint[0] + d.qfrc_passive[0]
    # the frictionloss constraint saturates at F_s when sliding; the regularized solver reaches
    # the bound to ~1e-6 relative, so 1e-4 of F_s is a safe tolerance.
    np.testing.assert_allclose(total, -(F_C + DAMPING * w), atol=1e-4 * F_S)
    # at low speed the plugin vanishes: sliding friction returns to the static level
    d.qvel[0] = 1e-3 * W_S
    mujoco.mj_forward(m, d)
    assert abs(d.qfrc_passive[0] + DAMPING * d.qvel[0]) < 1e-6 * F_S


def test_stribeck_rejects_mismatched_static():
    with pytest.raises(Exception, match="frictionloss"):
        mujoco.MjModel.from_xml_string(_stribeck_xml_with_static(2 * F_S))


def _stribeck_xml_with_static(value: float, frictionloss: str = repr(F_S),
                              coulomb: float = 0.0) -> str:
    return f"""<mujoco><extension><plugin plugin="{STRIBECK_PLUGIN}"><instance name="b">
      <config key="joints" value="roll"/><config key="static" value="{value!r}"/>
      <config key="coulomb" value="{coulomb!r}"/><config key="stribeck_velocity" value="1"/>
      </instance></plugin></extension><worldbody><body><joint name="roll" axis="1 0 0"
      frictionloss="{frictionloss}"/><geom size="0.1"/></body></worldbody></mujoco>"""


def test_stribeck_static_to_the_xml_writers_precision():
    """MjSpec.to_xml writes frictionloss with 6 significant digits, the config keeps all.

    Such a pair is accepted and the drop starts from the frictionloss (what the constraint
    holds), so that fast sliding meets F_c exactly; a difference of 1e-4 relative, twenty times
    the writer's worst rounding (5e-6), is a different value and is refused.
    """
    f_s, f_c = 0.0123456789, 0.005
    written = f"{f_s:.6g}"  # the writer's "%.6g"-like output
    m = mujoco.MjModel.from_xml_string(_stribeck_xml_with_static(f_s, written, f_c))
    d = mujoco.MjData(m)
    d.qvel[0] = 3.0  # w/w_s = 3: 1 - exp(-9) = 0.99988
    mujoco.mj_forward(m, d)
    expected = (float(written) - f_c) * -math.expm1(-9.0)
    assert d.qfrc_passive[0] == pytest.approx(expected, rel=1e-15)  # the same 3 operations
    with pytest.raises(Exception, match="frictionloss"):
        mujoco.MjModel.from_xml_string(_stribeck_xml_with_static(f_s * (1 + 1e-4), written))


def test_stribeck_and_aero_together():
    """Both plugins in one model: aero on the rocket body, stribeck on no body."""
    conf = "".join(f'<config key="{k}" value="{v}"/>' for k, v in BASE.config_items())
    xml = f"""
    <mujoco>
      <extension>
        <plugin plugin="{AERO_PLUGIN}"><instance name="aero">{conf}</instance></plugin>
        <plugin plugin="{STRIBECK_PLUGIN}"><instance name="bearings">
          <config key="joints" value="yaw pitch roll"/>
          <config key="static" value="0.01 0.02 0.003"/>
          <config key="coulomb" value="0.005 0.01 0.002"/>
          <config key="stribeck_velocity" value="0.1 0.1 0.2"/>
        </instance></plugin>
      </extension>
      <worldbody><body name="tunnel" quat="0 1 0 0"><body name="rocket">
        <plugin instance="aero"/>
        <joint name="yaw" axis="0 0 1" frictionloss="0.01"/>
        <joint name="pitch" axis="0 1 0" frictionloss="0.02"/>
        <joint name="roll" axis="1 0 0" frictionloss="0.003"/>
        <geom type="capsule" fromto="-0.3 0 0 0.3 0 0" size="0.03" mass="0.8"/>
      </body></body></worldbody>
      {_DUMMY_ACTUATORS}
    </mujoco>"""
    m = mujoco.MjModel.from_xml_string(xml)
    d = mujoco.MjData(m)
    d.qpos[:3] = [0.1, 0.2, 0.3]
    d.qvel[:3] = [1.0, -1.0, 2.0]
    mujoco.mj_forward(m, d)
    aero_only = gimbal_model(BASE)
    d0 = mujoco.MjData(aero_only)
    d0.qpos[:3], d0.qvel[:3] = d.qpos[:3], d.qvel[:3]
    mujoco.mj_forward(aero_only, d0)
    w = d.qvel[:3]
    strib = np.sign(w) * ([0.005, 0.01, 0.001]) * (1 - np.exp(-((w / [0.1, 0.1, 0.2]) ** 2)))
    np.testing.assert_allclose(d.qfrc_passive, d0.qfrc_passive + strib, rtol=1e-12, atol=1e-15)
