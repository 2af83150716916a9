"""The runner and the `run` command: paper scenarios on both backends, agreement, determinism."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import control
import numpy as np
import pytest

from finrocket_sim.cli import main
from finrocket_sim.compare.stepinfo import step_info
from finrocket_sim.core.trajectory import Trajectory
from finrocket_sim.linear import analysis
from finrocket_sim.linear.model import linear_model
from finrocket_sim.runs.runner import (
    Backend,
    LinearBackend,
    NonlinearBackend,
    run_scenario,
    summarize,
)
from finrocket_sim.runs.scenario import load_scenario

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"
BASE_COLUMNS = ["t_s", "delta1_deg", "delta2_deg", "delta3_deg", "delta4_deg", "phi_deg",
                "theta_deg", "psi_deg", "phidot_deg_s", "thetadot_deg_s", "psidot_deg_s"]
NONLINEAR_EXTRA = ["p_deg_s", "q_deg_s", "r_deg_s", "fin1_deg", "fin2_deg", "fin3_deg",
                   "fin4_deg", "imu_p_deg_s", "imu_q_deg_s", "imu_r_deg_s", "imu_phi_deg",
                   "imu_theta_deg", "imu_psi_deg"]


def _header(path: Path) -> list[str]:
    return path.read_text().splitlines()[0].split(",")


@pytest.mark.parametrize("name,axis,plots", [("paper_pitch_step", "pitch", True),
                                             ("paper_yaw_step", "yaw", False),
                                             ("paper_roll_step", "roll", False)])
def test_paper_scenarios_run_on_both_backends(tmp_path, capsys, name, axis, plots):
    args = ["run", str(SCENARIOS / f"{name}.yaml"), "--out", str(tmp_path)]
    if not plots:
        args.append("--no-plots")
    assert main(args) == 0
    lin, non = _header(tmp_path / "linear.csv"), _header(tmp_path / "nonlinear.csv")
    assert lin == BASE_COLUMNS
    assert non[:len(BASE_COLUMNS)] == BASE_COLUMNS and set(NONLINEAR_EXTRA) <= set(non)
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["scenario"] == name and summary["config"] == "rig"
    duration = 30.0 if axis == "roll" else 13.0
    for backend in ("linear", "nonlinear"):
        a = summary["backends"][backend]["axes"][axis]
        assert a["excited"] is True
        assert a["signal"] == {"pitch": "theta_deg", "yaw": "psi_deg",
                               "roll": "phidot_deg_s"}[axis]  # roll: the rate
        for key in ("peak", "steady_state", "rise_time_s", "settling_time_s"):
            assert key in a
        others = [x for x in ("pitch", "yaw", "roll") if x != axis]
        assert all(not summary["backends"][backend]["axes"][o]["excited"] for o in others)
        traj = Trajectory.read_csv(tmp_path / f"{backend}.csv")
        assert traj.t[-1] == pytest.approx(duration) and len(traj) == round(duration * 100) + 1
    comp = summary["comparison"]
    assert comp["reference"] == "nonlinear"
    assert comp["models"]["linear"][axis][a["signal"]]["nrmse_fit_pct"] is not None
    if plots:
        for png in ("pitch.png", "yaw.png", "roll.png", "inputs.png"):
            assert (tmp_path / png).stat().st_size > 10_000
    out = capsys.readouterr().out
    assert "linear vs nonlinear" in out


def test_linear_pitch_step_agrees_with_analyze():
    """Paper pitch input u = 8 deg on U_theta: the per-unit step information times 8 deg."""
    s = load_scenario(SCENARIOS / "paper_pitch_step.yaml",
                      overrides={"duration": {"value": 40, "unit": "s"}})
    traj = run_scenario(s, "linear")
    info = analysis.step_information(linear_model(s.params))["pitch"]
    u_deg = 8.0
    ours = step_info(traj.t, traj["theta_deg"], y_final=info.dc_gain * u_deg)
    # analyze's step information comes from python-control on its automatic time grid
    # (about 0.09 s here): agreement within one of its grid steps
    grid = 40.0 / 285 * 0.64  # ~0.09 s
    assert ours.peak == pytest.approx(info.peak * u_deg, rel=3e-3)
    assert ours.peak_time_s == pytest.approx(info.peak_time_s, abs=grid)
    assert ours.settling_time_s == pytest.approx(info.settling_time_s, abs=grid)
    assert ours.rise_time_s == pytest.approx(info.rise_time_s, abs=grid)
    # against the same channel's continuous step response on a fine grid: tight (the ZOH
    # discretisation of a constant input is exact; what is left is the 10 ms sampling)
    t_fine = np.linspace(0.0, 40.0, 40_001)
    fine = control.step_info(linear_model(s.params).channel("pitch"), T=t_fine,
                             SettlingTimeThreshold=0.02)
    assert abs(ours.peak) == pytest.approx(fine["Peak"] * u_deg, rel=1e-4)
    assert ours.settling_time_s == pytest.approx(fine["SettlingTime"], abs=0.011)
    assert ours.rise_time_s == pytest.approx(fine["RiseTime"], abs=0.011)
    # and the 13 s scenario's summary reports the same peak (it does not settle in 13 s)
    short = load_scenario(SCENARIOS / "paper_pitch_step.yaml")
    summ = summarize(short, {"linear": run_scenario(short, "linear")})
    assert summ["backends"]["linear"]["axes"]["pitch"]["peak"] == pytest.approx(ours.peak,
                                                                                rel=1e-12)


def _fit(scenario) -> tuple[float, dict]:
    trajs = {"linear": run_scenario(scenario, "linear"),
             "nonlinear": run_scenario(scenario, "nonlinear")}
    summ = summarize(scenario, trajs)
    return summ["comparison"]["models"]["linear"]["pitch"]["theta_deg"]["nrmse_fit_pct"], summ


def test_ideal_backends_agree_at_8deg_and_differ_at_30deg():
    # measured 95.87 %: what is left is the small-angle model (a 12.6 deg peak) and the
    # 16-strip body against the closed forms; 95 % keeps the claim "agree" with 0.9 points
    # for the change of a library's rounding
    s8 = load_scenario(SCENARIOS / "paper_pitch_step.yaml", overrides={"config": "ideal"})
    fit8, _ = _fit(s8)
    assert fit8 >= 95.0
    # at 30 deg the pitch angle peaks near 50 deg: the small-angle model is visibly off
    s30 = load_scenario(SCENARIOS / "pitch_step_30deg.yaml")
    fit30, summ = _fit(s30)
    assert fit30 < 60.0  # measured 34.5 %: far below the 90 % that counts as describing it
    peaks = {b: summ["backends"][b]["axes"]["pitch"]["peak"] for b in ("linear", "nonlinear")}
    assert abs(peaks["nonlinear"] - peaks["linear"]) > 2.0  # deg


def test_same_seed_gives_identical_bytes(tmp_path):
    """The gusty scenario: rig config (IMU noise) and seeded turbulence."""
    scen = str(SCENARIOS / "gusty_pitch.yaml")
    for run in ("a", "b"):
        assert main(["run", scen, "--out", str(tmp_path / run), "--no-plots"]) == 0
    for backend in ("linear", "nonlinear"):
        a = (tmp_path / "a" / f"{backend}.csv").read_bytes()
        b = (tmp_path / "b" / f"{backend}.csv").read_bytes()
        assert a == b
    s = load_scenario(scen, overrides={"seed": 8})
    other = run_scenario(s, "nonlinear")
    first = Trajectory.read_csv(tmp_path / "a" / "nonlinear.csv")
    assert not np.allclose(other["imu_q_deg_s"], first["imu_q_deg_s"])


def test_linear_backend_reports_ignored_wind():
    s = load_scenario(SCENARIOS / "gusty_pitch.yaml")
    lin = run_scenario(s, "linear")
    assert any("wind varies in time" in n and "mean air speed" in n for n in lin.notes)
    assert any("lateral/vertical wind" in n for n in lin.notes)
    assert lin.meta["air_speed_m_s"] == pytest.approx(s.mean_air_speed())
    assert s.mean_air_speed() > s.wind.speed  # the +1.5 m/s step from 4 s
    non = run_scenario(s, "nonlinear")
    # the nonlinear rig feels the lateral gust (yaw) that the linear model cannot
    assert np.max(np.abs(non["psi_deg"])) > 0.1
    assert np.max(np.abs(lin["psi_deg"][s.times() < 5.0])) == 0.0
    np.testing.assert_allclose(non["air_speed_m_s"][s.times() < 1.0].mean(), 13.2, atol=0.3)
    assert non["theta_deg"][0] == pytest.approx(2.0) and lin["theta_deg"][0] == pytest.approx(2.0)
    summ = summarize(s, {"linear": lin, "nonlinear": non})
    assert summ["backends"]["linear"]["notes"] == list(lin.notes)


def test_backend_protocol_and_strip_matched_model():
    assert isinstance(LinearBackend(), Backend) and isinstance(NonlinearBackend(), Backend)
    s = load_scenario(SCENARIOS / "analysis_pitch_step.yaml")

    class Scaled:
        name = "scaled"

        def run(self, scenario, *, progress=None):
            t = LinearBackend().run(scenario)
            return Trajectory(backend=self.name, scenario=scenario.name,
                              columns={k: 2 * v if k != "t_s" else v
                                       for k, v in t.columns.items()})

    assert isinstance(Scaled(), Backend)
    tr = run_scenario(s, Scaled())
    closed = run_scenario(s, LinearBackend())
    np.testing.assert_allclose(tr["theta_deg"], 2 * closed["theta_deg"])
    strips = run_scenario(s, LinearBackend(n_strips=s.params.body.n_strips))
    assert strips.meta["body_integrals"] == f"{s.params.body.n_strips}_strips"
    assert closed.meta["body_integrals"] == "closed_form"
    # the strip sums differ from the closed form by a 1/N^2 term in L2 only
    assert 0 < np.max(np.abs(strips["theta_deg"] - closed["theta_deg"])) < 0.01
    # the progress callback runs from 0 to 1
    seen = []
    LinearBackend().run(s, progress=seen.append)
    assert seen[0] == 0.0 and seen[-1] == 1.0


def test_trajectory_csv_round_trip(tmp_path):
    t = np.arange(5) * 0.01
    tr = Trajectory(backend="x", scenario="s", columns={
        "t_s": t, "theta_deg": np.array([0.0, -0.0, 1 / 3, 1e-20, -12.5]),
        "phidot_deg_s": np.ones(5), "air_speed_m_s": np.full(5, 13.2)})
    assert tr.unit("theta_deg") == "deg" and tr.unit("phidot_deg_s") == "deg/s"
    assert tr.unit("air_speed_m_s") == "m/s" and tr.unit("t_s") == "s"
    np.testing.assert_allclose(tr.si("theta_deg"), np.radians(tr["theta_deg"]))
    path = tr.write_csv(tmp_path / "x.csv")
    text = path.read_text()
    assert text.splitlines()[0] == "t_s,theta_deg,phidot_deg_s,air_speed_m_s"
    assert "-0," not in text and "0.333333333" in text
    back = Trajectory.read_csv(path)
    assert back.names == tr.names and back.backend == "x"
    np.testing.assert_allclose(back["theta_deg"], tr["theta_deg"], rtol=1e-9)
    with pytest.raises(KeyError, match="has no column 'psi_deg'"):
        tr["psi_deg"]
    with pytest.raises(ValueError, match="t_s"):
        Trajectory(backend="x", scenario="s", columns={"a": t})


def test_diverged_run_exits_1(tmp_path, capsys, monkeypatch):
    from finrocket_sim.nonlinear import batch, readouts

    real_advance = batch.RigBatch.advance

    def advance(self, nstep, **kw):  # every engine call of a run goes through here
        out = real_advance(self, nstep, **kw)
        if self.time > 0.5:
            raise readouts.SimulationDiverged(f"non-finite state at t = {self.time:.4f} s")
        return out

    monkeypatch.setattr(batch.RigBatch, "advance", advance)
    code = main(["run", str(SCENARIOS / "table_roll.yaml"), "--out", str(tmp_path),
                 "--no-plots"])
    assert code == 1
    err = capsys.readouterr().err
    assert "check failed: the run diverged" in err
    # the engine call that crosses 0.5 s raises: its end, within the first second
    assert re.search(r"scenario 'table_roll', nonlinear backend \(ideal\): non-finite state "
                     r"at t = 0\.[5-9]", err)


def test_roll_rate_in_summary_is_the_rate():
    s = load_scenario(SCENARIOS / "analysis_roll_step.yaml")
    lin = run_scenario(s, "linear")
    summ = summarize(s, {"linear": lin})
    roll = summ["backends"]["linear"]["axes"]["roll"]
    dc = analysis.step_information(linear_model(s.params))["roll"].dc_gain  # rad/s per rad
    # 1 deg on U_phi: steady rate dc * 1 deg [deg/s]. The summary's steady state is the mean
    # over the last 10 % (36-40 s); with the roll time constant 1/p = 5.6 s the rate there
    # is still short of its final value by e^(-36/5.6) ~ 1.6e-3: hence rel=2e-3
    assert roll["steady_state"] == pytest.approx(dc * 1.0, rel=2e-3)
    assert math.isfinite(roll["settling_time_s"])


# --- the engine-stepped run against stepping one physics step at a time ------------------
STATE_COLUMNS = ["phi_deg", "theta_deg", "psi_deg", "phidot_deg_s", "thetadot_deg_s",
                 "psidot_deg_s", "fin1_deg", "fin2_deg", "fin3_deg", "fin4_deg"]


def _step_by_step(scenario, fps=None):
    """The obvious reference: one mj_step per Python iteration, the servo's slew limiter
    applied before every step in `rig`, wind and command written at every sample; returns
    the state columns [deg, deg/s] per sample and qpos at the frame steps."""
    import mujoco

    from finrocket_sim.nonlinear.model import FIN_NAMES, GIMBAL_JOINTS, build_model
    from finrocket_sim.nonlinear.plugins import aero_state_slice
    from finrocket_sim.runs.scenario import frame_steps

    p, rig = scenario.params, scenario.config == "rig"
    m = build_model(p, scenario.config)
    d = mujoco.MjData(m)
    hinge_q = [m.joint(n).qposadr[0] for n in GIMBAL_JOINTS]
    hinge_v = [m.joint(n).dofadr[0] for n in GIMBAL_JOINTS]
    act = [m.actuator(n).id for n in FIN_NAMES]
    fin_q = [m.joint(n).qposadr[0] for n in FIN_NAMES] if rig else None
    mujoco.mj_resetDataKeyframe(m, d, 0)
    ini = scenario.initial
    d.qpos[hinge_q], d.qvel[hinge_v], d.ctrl[act] = ini.euler, ini.euler_rates, ini.fins
    if rig:
        d.qpos[fin_q] = ini.fins
    mujoco.mj_forward(m, d)
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, m.body("tunnel").quat)
    wind = scenario.air_velocity() @ rot.reshape(3, 3).T
    cmds = scenario.fin_commands()
    if rig:
        cmds = np.clip(cmds, -p.servo.deflection_range, p.servo.deflection_range)
    dmax = p.servo.rate_limit * m.opt.timestep
    fsteps = (frame_steps(scenario.duration, fps, p.simulation.timestep)[1] if fps
              else np.zeros(0, dtype=int))
    frames = np.empty((fsteps.size, m.nq))
    rows, step = [], 0
    frames[fsteps == 0] = d.qpos
    for i in range(cmds.shape[0]):
        d.plugin_state[aero_state_slice(m, "aero")][:3] = wind[i]
        rows.append(np.concatenate([d.qpos[hinge_q], d.qvel[hinge_v],
                                    d.qpos[fin_q] if rig else d.ctrl[act]]))
        if i == cmds.shape[0] - 1:
            break
        for _ in range(scenario.steps_per_sample):
            ref = d.ctrl[act]
            d.ctrl[act] = ref + np.clip(cmds[i] - ref, -dmax, dmax) if rig else cmds[i]
            mujoco.mj_step(m, d)
            step += 1
            frames[fsteps == step] = d.qpos
    rows = np.degrees(np.array(rows))
    return {name: rows[:, k] for k, name in enumerate(STATE_COLUMNS)}, frames


@pytest.mark.parametrize("name,config", [("paper_pitch_step", None), ("paper_yaw_step", None),
                                         ("paper_roll_step", "ideal"),
                                         ("gusty_pitch", None)])
def test_engine_run_has_the_states_of_stepping_one_step_at_a_time(name, config):
    """The run steps inside the engine (one call per stretch of constant wind, the servo
    slew precomputed); the angles, rates, fin angles and frames are the same bits as one
    mj_step at a time (gusty_pitch: the wind changes at every sample)."""
    s = load_scenario(SCENARIOS / f"{name}.yaml",
                      overrides={"config": config} if config else None)
    traj, frames = NonlinearBackend().run_recording(s, fps=24)
    ref, ref_frames = _step_by_step(s, fps=24)
    for col in STATE_COLUMNS:
        assert np.array_equal(traj[col], ref[col]), col
    assert np.array_equal(frames.qpos, ref_frames)


def test_ideal_imu_reads_the_state_of_its_own_row():
    """In `ideal` the IMU is perfect, so imu_* equals the true columns of the same row. Two
    routes to one number (gyro site vs body frame; quaternion to 3-2-1 angles vs hinge
    angles) differ only by rounding: a few ulp of the largest value, ~1e-12 deg/s at the
    roll's 1500 deg/s and ~1e-11 deg for a roll angle of 1e4 deg wrapped to +-180. Reading
    one physics step late (1 ms) would be off by ~1.5 deg at that roll rate."""
    for name in ("paper_roll_step", "paper_pitch_step", "paper_yaw_step"):
        s = load_scenario(SCENARIOS / f"{name}.yaml", overrides={"config": "ideal"})
        t = run_scenario(s, "nonlinear")
        for imu, true in (("imu_p_deg_s", "p_deg_s"), ("imu_q_deg_s", "q_deg_s"),
                          ("imu_r_deg_s", "r_deg_s"), ("imu_theta_deg", "theta_deg"),
                          ("imu_psi_deg", "psi_deg")):
            np.testing.assert_allclose(t[imu], t[true], rtol=0, atol=1e-9, err_msg=imu)
        wrapped = (t["phi_deg"] + 180.0) % 360.0 - 180.0
        err = (t["imu_phi_deg"] - wrapped + 180.0) % 360.0 - 180.0  # +-180 is one angle
        assert np.max(np.abs(err)) < 1e-9
        # and the true body rates are the Euler rates' kinematics (3-2-1)
        phi, theta = np.radians(t["phi_deg"]), np.radians(t["theta_deg"])
        p = t["phidot_deg_s"] - t["psidot_deg_s"] * np.sin(theta)
        q = t["thetadot_deg_s"] * np.cos(phi) + t["psidot_deg_s"] * np.sin(phi) * np.cos(theta)
        np.testing.assert_allclose(t["p_deg_s"], p, rtol=0, atol=1e-9)
        np.testing.assert_allclose(t["q_deg_s"], q, rtol=0, atol=1e-9)


@pytest.mark.parametrize("name,config", [("paper_pitch_step", "ideal"), ("gusty_pitch", None)])
def test_run_reads_out_what_a_live_rig_reads_out(name, config):
    """Every column, IMU noise included, equals a live rig (its own MjData, stepped by
    mujoco.rollout, not the run's batch engine) stepped sample by sample and read with
    outputs() (which recomputes the read-outs at the current state)."""
    from finrocket_sim.nonlinear.batch import RigBatch

    s = load_scenario(SCENARIOS / f"{name}.yaml",
                      overrides={"config": config} if config else None)
    traj = run_scenario(s, "nonlinear")
    sim = RigBatch(s.params, s.config, live=True, seeds=[s.rngs()[1]])
    ini = s.initial
    sim.reset(euler=ini.euler, euler_rates=ini.euler_rates, fins=ini.fins)
    rot = np.zeros(9)
    import mujoco

    mujoco.mju_quat2Mat(rot, sim.model.body("tunnel").quat)
    wind = s.air_velocity() @ rot.reshape(3, 3).T
    rows = []
    for i, u in enumerate(s.fin_commands()):
        sim.set_wind(wind[i])
        o = sim.outputs()
        rows.append(np.concatenate([o.euler[0], o.euler_rates[0], o.body_rates[0],
                                    o.fin_angles[0], o.imu_gyro[0], o.imu_euler[0]]))
        sim.command(u)
        sim.advance(s.steps_per_sample)
    rows = np.degrees(np.array(rows))
    names = (STATE_COLUMNS[:6] + ["p_deg_s", "q_deg_s", "r_deg_s"] + STATE_COLUMNS[6:]
             + ["imu_p_deg_s", "imu_q_deg_s", "imu_r_deg_s", "imu_phi_deg", "imu_theta_deg",
                "imu_psi_deg"])
    for k, col in enumerate(names):
        assert np.array_equal(traj[col], rows[:, k]), col


def test_an_advance_is_one_engine_call_with_the_same_bits():
    """RigBatch.advance hands the engine the whole interval (slew precomputed), on the
    batch engine and on a live rig alike; with commands that slew, settle and reverse, and
    outputs() read in between (which must not disturb the physics), the state equals one
    mj_step at a time, the slew limiter written out here."""
    import mujoco

    from finrocket_sim.nonlinear.batch import RigBatch
    from finrocket_sim.params import load_preset

    p = load_preset("paper")
    start = dict(euler=(0.1, 0.05, -0.02), euler_rates=(3.0, 0.0, 0.0))
    for config in ("ideal", "rig"):
        rigs = {"batch": RigBatch(p, config, nthread=1), "live": RigBatch(p, config, live=True)}
        ref = RigBatch(p, config, live=True)  # only its reset and data: mj_step by hand
        for r in (*rigs.values(), ref):
            r.reset(**start)
        m, d, act = ref.model, ref.data, ref.layout.actuators
        dmax = p.servo.rate_limit * m.opt.timestep
        for k in range(60):
            u = np.radians([8.0, -3.0, -8.0, 3.0]) * (1 if (k // 20) % 2 == 0 else -1)
            u = u * (k % 20 > 3)  # slews, holds, reverses; 0 * -x is a signed zero
            for sim in rigs.values():
                sim.command(u)
                sim.advance(7)
                if k % 3 == 0:
                    sim.outputs()
            # 8 deg is inside the rig's 25 deg range: the command is not clipped
            for _ in range(7):
                r = d.ctrl[act]
                d.ctrl[act] = r + np.clip(u - r, -dmax, dmax) if config == "rig" else u
                mujoco.mj_step(m, d)
        for name, sim in rigs.items():
            assert np.array_equal(sim.qpos()[0], d.qpos), (config, name)
            assert np.array_equal(sim.qvel()[0], d.qvel), (config, name)
            assert np.array_equal(sim.fin_angles()[0], ref.fin_angles()[0]), (config, name)
            # RigBatch.time is steps * dt, MuJoCo's clock a sum of dt: round-off apart
            assert sim.time == pytest.approx(d.time, rel=0, abs=1e-12), (config, name)
        assert rigs["live"].data.time == d.time  # the engine's own clock, bit for bit


def test_outputs_describe_the_current_instant():
    """After an advance the read-outs are those of mj_forward at the very same state, not
    of the start of the last physics step."""
    import mujoco

    from finrocket_sim.nonlinear.batch import RigBatch
    from finrocket_sim.params import load_preset

    sim = RigBatch(load_preset("paper"), "ideal", live=True)  # its model has the sensors
    sim.reset(euler_rates=(20.0, 0.5, -0.3))  # 1150 deg/s of roll: 1.1 deg per ms
    sim.command(np.radians([2.0, 0.0, -2.0, 0.0]))
    sim.advance(13)
    o = sim.outputs()
    m = sim.model
    d = mujoco.MjData(m)
    d.qpos[:], d.qvel[:], d.ctrl[:] = sim.data.qpos, sim.data.qvel, sim.data.ctrl
    mujoco.mj_forward(m, d)
    adr = int(m.sensor("imu_gyro").adr[0])
    # the gyro is the gimbal's kinematics, MuJoCo's sensor another route to the same
    # vector: a few round-offs of the 20 rad/s roll rate (1e-13 is 30 ulps of it)
    np.testing.assert_allclose(o.imu_gyro[0], d.sensordata[adr:adr + 3], rtol=0, atol=1e-13)
    res = np.zeros(6)
    mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_XBODY, m.body("rocket").id, res, 1)
    np.testing.assert_allclose(o.body_rates[0], res[:3], rtol=0, atol=1e-12)  # two routes
    np.testing.assert_allclose(o.imu_euler[0][0], o.euler[0][0], rtol=0, atol=1e-12)


def test_a_real_divergence_is_reported():
    """A fin lift 1e12 times too large blows the engine up: the run stops with the
    scenario and backend named (the engine stops stepping at the first warning)."""
    import dataclasses

    from finrocket_sim.nonlinear import readouts

    s = load_scenario(SCENARIOS / "paper_pitch_step.yaml", overrides={"config": "ideal"})
    s = dataclasses.replace(s, aero_scales=(1e12, 1.0, 1.0))
    with pytest.raises(readouts.SimulationDiverged,
                       match=r"'paper_pitch_step', nonlinear backend \(ideal\): .* t = "):
        run_scenario(s, "nonlinear")
