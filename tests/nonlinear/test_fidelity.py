"""The `rig` fidelity choices (docs/fidelity.md): the body's viscous cross-flow switch, the
servo's frame hold and deadband, the IMU's bias and delay, each against its closed form,
and the batch engine against live rigs (one MjData each, stepped by `mujoco.rollout`) with
all of them on."""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np
import pytest

from finrocket_sim.nonlinear.batch import RigBatch
from finrocket_sim.nonlinear.imperfections import ServoInput, frame_starts
from finrocket_sim.nonlinear.model import aero_config, build_model
from finrocket_sim.params import load_preset
from finrocket_sim.params.schema import ParamError

P = load_preset("paper")
DEG = math.pi / 180
DT = P.simulation.timestep
ALLEN_CDC = 1.2  # Allen-Perkins, circular cylinder, sub-critical: the switch's "on" value


def _with(p=P, **groups):
    """A copy of preset p with fields of its groups replaced: _with(servo={"deadband": x})."""
    return p.replace(**{g: dataclasses.replace(getattr(p, g), **ch) for g, ch in groups.items()})


# --- body viscous cross-flow -----------------------------------------------------------
def test_the_paper_preset_leaves_the_viscous_cross_flow_out_and_1_2_restores_it():
    assert P.body.crossflow_cdc == 0.0
    assert float(aero_config(P, "rig")["body_cdc"]) == 0.0
    on = _with(body={"crossflow_cdc": ALLEN_CDC})
    assert float(aero_config(on, "rig")["body_cdc"]) == ALLEN_CDC
    assert float(aero_config(on, "ideal")["body_cdc"]) == 0.0  # ideal never has it


def _body_normal_force(cdc: float, alpha: float) -> float:
    """Body-axis z force [N] of the body alone at pitch alpha, at rest in the tunnel wind
    (fins and axial drag removed: zero fin area and axial reference area)."""
    p = _with(fins={"area": 0.0}, body={"axial_area": 0.0, "crossflow_cdc": cdc})
    m = build_model(p, "rig", free_cm=True, dry_friction=False)
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    d.qpos[m.joint("pitch").qposadr[0]] = alpha
    mujoco.mj_forward(m, d)
    return float(d.qfrc_passive[m.joint("tz").dofadr[0]])


@pytest.mark.parametrize("alpha_deg", [3.0, 10.0, 12.0, 25.0])
def test_body_normal_force_is_the_papers_slope_without_and_adds_allens_term_with(alpha_deg):
    """Off: q A_b C_la sin(a) cos(a), the paper's linear slope C_la a with the plugin's exact
    local flow (normal flow V sin a, axial V cos a). On: plus q A_b C_dc sin^2(a) exactly.
    Nose up (a > 0) pushes the body up, -z in body axes (z down)."""
    a = alpha_deg * DEG
    q, area, cla = P.q, P.body.planform_area, P.body.lift_slope
    off = _body_normal_force(0.0, a)
    on = _body_normal_force(ALLEN_CDC, a)
    # 1e-12: the plugin sums 16 strips and turns the wind into body axes (round-off only)
    assert off == pytest.approx(-q * area * cla * math.sin(a) * math.cos(a), rel=1e-12)
    assert on - off == pytest.approx(-q * area * ALLEN_CDC * math.sin(a) ** 2, rel=1e-10)


# --- servo frame hold and deadband -----------------------------------------------------
def _fast_servo(**servo):
    """The rig with a slew limit no step reaches: the servo reference is its target."""
    return _with(servo={"rate_limit": 1e9, **servo})


def test_frame_starts_fall_on_the_first_step_at_or_after_each_multiple_of_the_period():
    period = 3.3e-3
    starts = np.flatnonzero(frame_starts(period, DT, 0, 40))
    expect = sorted({math.ceil(round(n * period / DT, 9)) for n in range(13)})
    np.testing.assert_array_equal(starts, [k for k in expect if k < 40])
    # the same steps when asked in pieces (the batch asks per interval)
    pieces = np.concatenate([frame_starts(period, DT, k0, 7) for k0 in range(0, 42, 7)])[:40]
    np.testing.assert_array_equal(np.flatnonzero(pieces), starts)
    assert frame_starts(0.0, DT, 5, 3).all()  # no frame hold: every step


def test_frame_hold_takes_the_command_only_at_frame_boundaries():
    """A command that changes every step reaches the servo only at steps k = ceil(n T/dt),
    where it is the command of that step, held until the next boundary."""
    period = 3.3e-3
    sim = RigBatch(_fast_servo(frame_period=period), "rig", live=True)
    cmds = DEG * 0.2 * (1 + np.arange(30))  # 0.2, 0.4, ... deg: new every step
    refs = []
    for c in cmds:
        sim.command(np.full(4, c))
        sim.advance(1)
        refs.append(sim.data.ctrl[sim.layout.actuators][0])
    starts = np.flatnonzero(frame_starts(period, DT, 0, 30))
    held = cmds[starts[np.searchsorted(starts, np.arange(30), side="right") - 1]]
    np.testing.assert_array_equal(refs, held)


def test_deadband_ignores_a_change_within_it_and_passes_a_larger_one_whole():
    band = 0.1 * DEG
    sim = RigBatch(_fast_servo(deadband=band), "rig", live=True)
    ref = lambda: sim.data.ctrl[sim.layout.actuators].copy()  # noqa: E731

    def step(c):
        sim.command(np.full(4, c))
        sim.advance(5)

    step(0.05 * DEG)
    np.testing.assert_array_equal(ref(), np.zeros(4))  # 0.05 deg < 0.1 deg: not moved
    step(0.15 * DEG)
    np.testing.assert_array_equal(ref(), np.full(4, 0.15 * DEG))  # the whole step passes
    step(0.22 * DEG)  # 0.07 deg from the target: held at 0.15 deg
    np.testing.assert_array_equal(ref(), np.full(4, 0.15 * DEG))


def test_servo_input_with_both_options_off_is_the_command_itself():
    s = ServoInput(P, DT)
    assert not s.active
    s.reset(np.zeros(4))
    c = np.array([0.1, -0.2, 0.3, 1e-9])
    np.testing.assert_array_equal(s.target_at(c, 7), c)


# --- IMU bias and delay ----------------------------------------------------------------
_QUIET = {"gyro_noise": 0.0, "attitude_noise": 0.0}


def _pitch_commands(k: int) -> np.ndarray:
    return DEG * np.array([8.0, 2.0, -8.0, -2.0]) * math.cos(0.2 * k)


def _imu(rig: RigBatch) -> tuple[np.ndarray, np.ndarray]:
    """(gyro (3,), attitude (3,)) the one rig's IMU reports now."""
    o = rig.outputs()
    return o.imu_gyro[0], o.imu_euler[0]


def test_gyro_bias_adds_exactly():
    bias = np.array([0.01, -0.02, 0.03])  # rad/s
    plain = RigBatch(_with(imu=_QUIET), "rig", nthread=1)
    biased = RigBatch(_with(imu={**_QUIET, "gyro_bias": tuple(bias)}), "rig", nthread=1)
    for k in range(20):
        for rig in (plain, biased):
            rig.command(_pitch_commands(k))
            rig.advance(10)
        g0, a0 = _imu(plain)
        g1, a1 = _imu(biased)
        np.testing.assert_array_equal(g1, g0 + bias)  # noise 0: nothing else is added
        np.testing.assert_array_equal(a1, a0)  # the bias is the gyro's alone


def test_imu_delay_reports_the_values_of_exactly_the_set_time_earlier():
    """Read-outs with a 3 ms delay at t = n dt equal the undelayed IMU at instant (n-3) dt
    (the sensors of that very state, mj_forward'ed); before t = 3 ms the reset state.
    The undelayed rig is a live one, the delayed one on the batch engine."""
    lag = 3
    now = RigBatch(_with(imu=_QUIET), "rig", live=True)
    late = RigBatch(_with(imu={**_QUIET, "filter_delay": lag * DT}), "rig", nthread=1)
    assert late.imu_delayed and not now.imu_delayed
    truth = []
    for k in range(60):
        mujoco.mj_forward(now.model, now.data)  # sensors of this instant, not the last step's
        truth.append(_imu(now))
        got = _imu(late)
        want = truth[max(k - lag, 0)]
        np.testing.assert_array_equal(got[0], want[0])
        np.testing.assert_array_equal(got[1], want[1])
        u = _pitch_commands(k // 5) * (1 + k / 20)
        for rig in (now, late):
            rig.command(u)
            rig.advance(1)
    assert np.ptp([t[0][1] for t in truth]) > 0.01  # the rig moved: the test can fail


def test_an_imu_delay_that_is_not_a_whole_number_of_steps_is_refused():
    with pytest.raises(ParamError, match=r"imu.filter_delay.*multiple of simulation.timestep"):
        RigBatch(_with(imu={"filter_delay": 1.5 * DT}), "rig", nthread=1)


def test_a_gyro_bias_needs_three_values():
    with pytest.raises(ParamError, match=r"imu.gyro_bias.*three"):
        RigBatch(_with(imu={"gyro_bias": (0.01, 0.02)}), "rig", nthread=1)


# --- batch == live rigs, options on ----------------------------------------------------
def test_batch_equals_live_rigs_bit_for_bit_with_every_option_on():
    """The batch engine against live rigs (each its own MjData, stepped by mujoco.rollout)
    of the same seeds: the same read-outs, bit for bit, every sample."""
    p = _with(servo={"frame_period": 3.3e-3, "deadband": 0.1 * DEG},
              imu={"gyro_bias": (0.002, -0.001, 0.003), "filter_delay": 2 * DT})
    nsim, per = 3, 7
    rb = RigBatch(p, "rig", nsim=nsim, nthread=2, seeds=[4, 5, 6])
    rb.reset(euler=(0.0, 0.05, -0.03))
    sims = [RigBatch(p, "rig", live=True, seeds=[4 + i]) for i in range(nsim)]
    for s in sims:
        s.reset(euler=(0.0, 0.05, -0.03))
    for k in range(40):
        i = np.arange(nsim)[:, None]
        u = DEG * np.array([8.0, 3.0, -8.0, -3.0]) * np.cos(0.3 * k + i) * (1 + 0.5 * i)
        rb.command(u)
        rb.advance(per)
        for j, s in enumerate(sims):
            s.command(u[j])
            s.advance(per)
        out = rb.outputs()
        for j, s in enumerate(sims):
            o = s.outputs()
            for name in ("euler", "euler_rates", "fin_angles", "imu_gyro", "imu_euler"):
                np.testing.assert_array_equal(getattr(out, name)[j], getattr(o, name)[0])


def test_a_scenario_run_reads_the_delayed_imu_and_keeps_the_physics():
    """The nonlinear backend with a 2 ms IMU delay: the open-loop physics (angles, rates,
    fins) is the same bits as without it (the delay is in the read-out only), while the IMU
    columns lag: at a sample during the pitch-up the delayed IMU reports the angle of 2 ms
    earlier, which the true angle's own history brackets."""
    from finrocket_sim.runs.runner import run_scenario
    from finrocket_sim.runs.scenario import scenario_from_dict

    raw = {"name": "delay", "config": "rig", "duration": {"value": 1, "unit": "s"},
           "inputs": [{"channel": "pitch", "signal": "step",
                       "amplitude": {"value": 8, "unit": "deg"}}]}
    sc = scenario_from_dict(raw)
    plain = run_scenario(dataclasses.replace(sc, params=_with(imu=_QUIET)), "nonlinear")
    late = run_scenario(dataclasses.replace(
        sc, params=_with(imu={**_QUIET, "filter_delay": 2 * DT})), "nonlinear")
    for name in ("theta_deg", "thetadot_deg_s", "fin1_deg", "psi_deg"):
        np.testing.assert_array_equal(late[name], plain[name])
    # noise off: the undelayed IMU is the true angle; the delayed one is not, and it lies
    # between the previous sample's true angle and this one's while theta moves one way
    np.testing.assert_allclose(plain["imu_theta_deg"], plain["theta_deg"], atol=1e-9)
    k = 20  # t = 0.2 s: theta still falling fast
    th = plain["theta_deg"]
    assert late["imu_theta_deg"][k] != th[k]
    assert min(th[k - 1], th[k]) < late["imu_theta_deg"][k] < max(th[k - 1], th[k])
