"""The MuJoCo rig: compilation, conservation, limits, friction, IMU, determinism, and the
first-order agreement of its aerodynamic generalized forces with the analytic model."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from finrocket_sim.linear.model import linear_model
from finrocket_sim.nonlinear.batch import RigBatch
from finrocket_sim.nonlinear.model import build_model
from finrocket_sim.nonlinear.readouts import SimulationDiverged
from finrocket_sim.params import load_preset

P = load_preset("paper")


def _rig(config: str, p=P, *, seed: int = 0) -> RigBatch:
    """The one rig of a preset, on its own MjData (``live``: its model and data are read
    here by joint name)."""
    return RigBatch(p, config, live=True, seeds=[seed])


def _hold(rig: RigBatch, fins, nstep: int) -> None:
    """nstep physics steps holding the fin command [rad]."""
    rig.command(fins)
    rig.advance(nstep)


@pytest.mark.parametrize("config", ["ideal", "rig"])
@pytest.mark.parametrize("scene", [False, True])
def test_every_scene_compiles_and_runs_random_commands_without_warning(config, scene):
    sim = RigBatch(P, config, live=True, scene=scene, seeds=[3])
    rng = np.random.default_rng(0)
    lim = P.servo.deflection_range
    for _ in range(20):  # 1 s in 50 ms holds of random in-range commands
        _hold(sim, rng.uniform(-lim, lim, 4), 50)  # raises on any MuJoCo warning
    assert sim.time == pytest.approx(1.0)
    assert all(w.number == 0 for w in sim.data.warning)


def test_composite_inertia_is_the_presets():
    """At trim the joint-space mass matrix holds J (+ rings where they turn)."""
    for config in ("ideal", "rig"):
        m = build_model(P, config)
        d = mujoco.MjData(m)
        mujoco.mj_resetDataKeyframe(m, d, 0)
        mujoco.mj_forward(m, d)
        full = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, full)
        dof = {n: m.joint(n).dofadr[0] for n in ("roll", "pitch", "yaw")}
        j = P.inertia
        g = P.gimbal
        rings_pitch = g.pitch_ring_mass * g.pitch_ring_radius**2 / 2 if config == "rig" else 0
        rings_yaw = rings_pitch + (g.yaw_ring_mass * g.yaw_ring_radius**2 / 2
                                   if config == "rig" else 0)
        assert full[dof["roll"], dof["roll"]] == pytest.approx(j[0, 0], rel=1e-12)
        assert full[dof["pitch"], dof["pitch"]] == pytest.approx(j[1, 1] + rings_pitch,
                                                                 rel=1e-12)
        assert full[dof["yaw"], dof["yaw"]] == pytest.approx(j[2, 2] + rings_yaw, rel=1e-12)


def test_energy_conserved_without_aero_and_friction():
    m = build_model(P, "rig", aero=False, dry_friction=False)
    m.dof_damping[:] = 0.0
    m.actuator_gainprm[:] = 0.0  # servos off: free fins, no actuator work
    m.actuator_biasprm[:] = 0.0
    m.jnt_limited[:] = 0  # no limit impacts
    m.opt.enableflags |= mujoco.mjtEnableBit.mjENBL_ENERGY
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    d.qvel[:] = np.random.default_rng(1).uniform(-2, 2, m.nv)
    mujoco.mj_forward(m, d)
    e0 = d.energy.sum()
    mujoco.mj_step(m, d, 2000)
    mujoco.mj_forward(m, d)
    # RK4 at 1 ms on a smooth, non-stiff rigid-body system: the 2 s drift is at round-off
    # level of the local error O(dt^5); 1e-8 relative leaves two orders of headroom
    assert abs(d.energy.sum() - e0) / e0 < 1e-8


def test_pitch_and_yaw_limits_hold():
    sim = _rig("rig")
    big = P.servo.deflection_range
    _hold(sim, np.array([-big, big, big, -big]), 3000)
    lim = P.gimbal.pitch_limit
    # soft limit constraint: allow 1 deg of penetration at the stop
    pitch = []
    for _ in range(100):
        sim.advance(10)
        pitch.append(sim.data.qpos[sim.model.joint("pitch").qposadr[0]])
    assert max(np.abs(pitch)) < lim + math.radians(1.0)
    assert max(np.abs(pitch)) > lim - math.radians(3.0)  # it really drove into the stop


@pytest.mark.parametrize("config", ["ideal", "rig"])
def test_skipping_collisions_and_islands_changes_no_bit(config):
    """The models skip collision detection and constraint islands (a fifth of a step):
    nothing can touch (every geom has contype and conaffinity 0, the scene's too), and a
    run that drives the rig into its pitch stop, with its fins moving and the
    bearings' friction sticking and slipping, gives the same bits with both back on."""
    skipped = int(mujoco.mjtDisableBit.mjDSBL_CONTACT) | int(mujoco.mjtDisableBit.mjDSBL_ISLAND)
    for scene in (False, True):
        m = build_model(P, config, scene=scene)
        assert m.opt.disableflags & skipped == skipped
        assert not np.any(m.geom_contype) and not np.any(m.geom_conaffinity)
    runs = []
    for flags in (None, 0):
        m = build_model(P, config)
        if flags is not None:
            m.opt.disableflags = flags
        d = mujoco.MjData(m)
        mujoco.mj_resetDataKeyframe(m, d, 0)
        out = []
        for k in range(3000):
            d.ctrl[:] = 0.5 * math.sin(0.004 * k) * np.array([1.0, 1.0, -1.0, -1.0])
            mujoco.mj_step(m, d)
            out.append(np.concatenate([d.qpos, d.qvel]))
        runs.append(np.array(out))
    np.testing.assert_array_equal(runs[0], runs[1])
    pitch = runs[0][:, m.joint("pitch").qposadr[0]]
    assert np.max(np.abs(pitch)) > P.gimbal.pitch_limit - math.radians(3.0)  # at the stop


def test_roll_sticks_below_the_friction_threshold_and_spins_above():
    def roll_rate_after(avg_deg, seconds=3.0):
        sim = _rig("rig")
        _hold(sim, np.radians([-avg_deg] * 4), int(seconds * 1000))
        return math.degrees(sim.data.qvel[sim.model.joint("roll").dofadr[0]])

    # held by static friction (breakaway fitted to 15 deg): the stiff friction constraint
    # leaves a creep of ~2e-5 deg/s (measured); 0.01 deg/s is "stopped" with margin
    assert abs(roll_rate_after(10.0)) < 0.01
    assert abs(roll_rate_after(14.0)) < 0.01
    assert abs(roll_rate_after(16.0)) > 50.0  # just above the threshold it breaks away
    assert abs(roll_rate_after(20.0)) > 300.0


def test_same_seed_same_trajectory_and_noise_depends_on_seed():
    def run(seed):
        sim = RigBatch(P, "rig", nthread=1, seeds=[seed])
        rows = []
        for _ in range(50):
            _hold(sim, np.radians([5, 0, -5, 0]), 10)
            o = sim.outputs()
            rows.append(np.concatenate([o.euler[0], o.imu_gyro[0], o.imu_euler[0]]))
        return np.array(rows)

    a, b, c = run(7), run(7), run(8)
    assert np.array_equal(a, b)
    assert not np.array_equal(a[:, 3:], c[:, 3:])
    assert np.array_equal(a[:, :3], c[:, :3])  # the noise is in the IMU only


def test_imu_saturates_and_body_rates_follow_euler_kinematics():
    sim = RigBatch(P, "rig", nthread=1)
    sim.reset(euler_rates=(math.radians(2500.0), 0.0, 0.0))
    gyro = sim.outputs().imu_gyro[0]
    assert abs(gyro[0]) == pytest.approx(P.imu.gyro_range, rel=1e-12)
    sim = RigBatch(P, "ideal", nthread=1)
    phi, th, ps = 0.3, -0.2, 0.1
    dphi, dth, dps = 0.5, -0.7, 0.9
    sim.reset(euler=(phi, th, ps), euler_rates=(dphi, dth, dps))
    p_ = dphi - math.sin(th) * dps
    q_ = math.cos(phi) * dth + math.sin(phi) * math.cos(th) * dps
    r_ = -math.sin(phi) * dth + math.cos(phi) * math.cos(th) * dps
    assert sim.body_rates()[0] == pytest.approx([p_, q_, r_], rel=1e-12)
    o = sim.outputs()  # perfect IMU in ideal
    gyro, att = o.imu_gyro[0], o.imu_euler[0]
    assert gyro == pytest.approx([p_, q_, r_], rel=1e-12)
    assert att == pytest.approx([phi, th, ps], rel=1e-12)


def test_small_angle_generalized_forces_match_the_linear_model_to_first_order():
    """qfrc_passive at a small state x equals J (A x + B u) (rotational rows) + O(|x|^2)."""
    m = build_model(P, "ideal")
    d = mujoco.MjData(m)
    lin = linear_model(P, n_strips=P.body.n_strips)
    rows = [9, 10, 11]  # phidot, thetadot, psidot
    direction = np.random.default_rng(2).normal(size=10)
    errors = []
    for eps in (1e-3, 5e-4):
        x = np.zeros(12)
        x[[6, 7, 8, 9, 10, 11]] = eps * direction[:6]
        u = eps * direction[6:]
        mujoco.mj_resetDataKeyframe(m, d, 0)
        for k, name in enumerate(("roll", "pitch", "yaw")):
            d.qpos[m.joint(name).qposadr[0]] = x[6 + k]
            d.qvel[m.joint(name).dofadr[0]] = x[9 + k]
        d.ctrl[:] = u
        mujoco.mj_forward(m, d)
        gen = np.array([d.qfrc_passive[m.joint(n).dofadr[0]] for n in ("roll", "pitch", "yaw")])
        expected = P.inertia @ (lin.A[rows] @ x + lin.B[rows] @ u)
        errors.append(np.linalg.norm(gen - expected) / np.linalg.norm(expected))
    assert errors[0] < 1e-2
    # halving the amplitude quarters... the relative error halves: it is second order
    assert errors[0] / errors[1] == pytest.approx(2.0, rel=0.2)


@pytest.mark.parametrize("steps_before", [0, 5])
def test_divergence_is_reported(steps_before):
    sim = _rig("ideal")
    sim.advance(steps_before)
    sim.data.qvel[:] = np.inf
    with pytest.raises(SimulationDiverged, match=r"simulation\(s\) 0 diverged"):
        sim.advance(1)


def test_euler_order_is_a_parameter():
    from tests.conftest import params_with

    p = params_with({"gimbal.euler_order": "zxy"})
    sim = RigBatch(p, "rig", nthread=1)
    m = sim.model
    # outer ring turns about z (yaw), inner ring about x (roll), the rocket about y (pitch)
    assert m.joint("yaw").bodyid[0] == m.body("outer_ring").id
    assert m.joint("roll").bodyid[0] == m.body("inner_ring").id
    assert m.joint("pitch").bodyid[0] == m.body("rocket").id
    assert np.array_equal(m.joint("roll").axis, [1.0, 0.0, 0.0])
    _hold(sim, np.radians([5, 5, -5, -5]), 1000)  # runs without a MuJoCo warning


def test_post_stall_fin_drag_is_the_flat_plate_closed_form():
    """Air rising straight through the rig (flow 90 deg to fins 1 and 3): no lift (the
    table's C_L(90 deg) = 0), flat-plate drag C_D = 2 sin^2(90 deg) = 2 on fins 1 and 3,
    none on the edge-on fins 2 and 4, viscous cross-flow on the body, axial drag share of
    the flow-aligned drag: every term in closed form, checked on the body-axis z force."""
    m = build_model(P, "rig", free_cm=True, dry_friction=False)
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    w = 7.0  # m/s
    from finrocket_sim.nonlinear.plugins import aero_state_slice

    # world z is up; the tunnel (and body) z points down: an upward wind is +z in the world
    d.plugin_state[aero_state_slice(m, "aero")][:3] = (0.0, 0.0, w)
    mujoco.mj_forward(m, d)
    fz = d.qfrc_passive[m.joint("tz").dofadr[0]]
    rho, f, b = P.air.density, P.fins, P.body
    q = 0.5 * rho * w**2
    expected = -(2 * q * f.area * 2.0 + q * b.width * b.length * b.crossflow_cdc
                 + q * b.axial_area * b.axial_cd0)
    assert fz == pytest.approx(expected, rel=1e-12)


def test_rig_roll_reaches_the_papers_peak_rate_at_20_deg():
    """The sliding friction is fitted so that 20 deg gives the paper's 1483 deg/s; the
    simulator gets there within 1 %: the remaining ~0.45 % is the servo giving way to the
    centrifugal hinge moment of the spinning fin plates (~0.07 deg at kp = 0.6 N m/rad),
    which the closed-form fit leaves out."""
    sim = _rig("rig")
    _hold(sim, np.radians([-20.0] * 4), 40000)  # 40 s: ~7 roll time constants
    rate = math.degrees(sim.data.qvel[sim.model.joint("roll").dofadr[0]])
    assert rate == pytest.approx(1483.0, rel=0.01)


def test_the_engine_steps_without_the_profiler_clock():
    # importing the model module clears mjcb_time (the bindings' clock for MjData.timer,
    # called at every stage of a step, which nothing reads): the engine then counts its
    # stages with zero durations; a clock left in place would give a positive duration
    import mujoco

    from finrocket_sim.nonlinear.model import build_model

    m = build_model(load_preset("paper"), "rig")
    d = mujoco.MjData(m)
    mujoco.mj_step(m, d, 10)
    step = d.timer[int(mujoco.mjtTimer.mjTIMER_STEP)]
    assert step.number == 10
    assert step.duration == 0.0
