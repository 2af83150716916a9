"""Scenario files: the schema's errors, the input and wind signals, the frame time base."""

from __future__ import annotations

import copy
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from finrocket_sim.cli import main
from finrocket_sim.params import ParamError
from finrocket_sim.runs.scenario import (
    ScenarioError,
    frame_steps,
    load_scenario,
    scenario_from_dict,
)

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"

BASE = {
    "name": "t",
    "preset": "paper",
    "config": "ideal",
    "duration": {"value": 2, "unit": "s"},
    "sample_rate": {"value": 100, "unit": "Hz"},
    "seed": 0,
    "inputs": [{"channel": "pitch", "signal": "step", "amplitude": {"value": 8, "unit": "deg"}}],
}


def doc(**changes) -> dict:
    d = copy.deepcopy(BASE)
    d.update(changes)
    return d


def term(**kw) -> dict:
    t = {"channel": "pitch", "signal": "step", "amplitude": {"value": 1, "unit": "deg"}}
    t.update(kw)
    return t


def build(d: dict, base_dir: Path | str = ".", source: str = "case.yaml"):
    return scenario_from_dict(d, source=source, base_dir=base_dir)


# ---------------------------------------------------------------------------------------
# the shipped files
# ---------------------------------------------------------------------------------------
def test_every_shipped_scenario_loads():
    files = sorted(SCENARIOS.glob("*.yaml"))
    names = {f.stem for f in files}
    assert {"paper_pitch_step", "paper_yaw_step", "paper_roll_step", "analysis_pitch_step",
            "analysis_yaw_step", "analysis_roll_step", "pitch_chirp", "yaw_doublet",
            "pitch_step_30deg"} <= names
    for f in files:
        s = load_scenario(f)
        assert s.name == f.stem
        assert s.fin_commands().shape == (s.n_samples, 4)


def test_paper_inputs_are_eq47():
    """Eq. (47): U_theta = [8 0 -8 0], U_psi = [0 8 0 -8] deg for 13 s, U_phi = -20 deg x4."""
    expect = {"paper_pitch_step": ([8, 0, -8, 0], 13.0), "paper_yaw_step": ([0, 8, 0, -8], 13.0),
              "paper_roll_step": ([-20, -20, -20, -20], 30.0)}
    for name, (fins, duration) in expect.items():
        s = load_scenario(SCENARIOS / f"{name}.yaml")
        assert s.duration == duration
        u = np.degrees(s.fin_commands())
        np.testing.assert_allclose(u, np.tile(fins, (s.n_samples, 1)), atol=1e-12)
    for axis, pattern in (("pitch", [1, 0, -1, 0]), ("yaw", [0, 1, 0, -1]),
                          ("roll", [1, 1, 1, 1])):
        s = load_scenario(SCENARIOS / f"analysis_{axis}_step.yaml")
        np.testing.assert_allclose(np.degrees(s.fin_commands()[0]), pattern, atol=1e-12)


# ---------------------------------------------------------------------------------------
# errors: each names the file, the key path and the fix
# ---------------------------------------------------------------------------------------
ERROR_CASES = [
    ("unknown top key", dict(colour="red"), ["unknown key 'colour'", "allowed here"]),
    ("missing name", {"name": None}, ["'name'"]),
    ("bad config", dict(config="real"), ["'config' is 'real'", "ideal, rig"]),
    ("duration not a mapping", dict(duration=13), ["'duration' must be a mapping", "unit: s"]),
    ("negative duration", dict(duration={"value": -1, "unit": "s"}),
     ["'duration' is -1 s", "must be > 0"]),
    ("zero duration", dict(duration={"value": 0, "unit": "s"}), ["'duration'", "> 0"]),
    ("duration wrong unit", dict(duration={"value": 2, "unit": "deg"}),
     ["'duration.unit' is 'deg'", "s, ms"]),
    ("duration string", dict(duration={"value": "2", "unit": "s"}),
     ["'duration.value' must be a finite number"]),
    ("duration extra key", dict(duration={"value": 2, "unit": "s", "units": "s"}),
     ["unknown key 'duration.units'"]),
    ("rate not whole steps", dict(sample_rate={"value": 300, "unit": "Hz"}),
     ["'sample_rate' 300 Hz", "not a whole multiple of the physics step of preset paper (1 ms)",
      "e.g. 333.33333333 Hz"]),
    ("duration not whole samples", dict(duration={"value": 2.005, "unit": "s"}),
     ["'duration' 2.005 s is not a whole multiple of the sample period (0.01 s)",
      "give a multiple of 0.01 s, e.g. 2 s"]),
    ("negative seed", dict(seed=-1), ["'seed' is -1; it must be a whole number >= 0"]),
    ("bool seed", dict(seed=True), ["'seed'"]),
    ("inputs not a list", dict(inputs={"channel": "pitch"}), ["'inputs' must be a list"]),
    ("unknown input key", dict(inputs=[term(amplitud=1)]), ["unknown key 'inputs[0].amplitud'"]),
    ("no target", dict(inputs=[{"signal": "step", "amplitude": {"value": 1, "unit": "deg"}}]),
     ["'inputs[0]' needs exactly one target", "channel: pitch|yaw|roll", "fin: 1|2|3|4"]),
    ("two targets", dict(inputs=[term(fin=1)]), ["'inputs[0]' needs exactly one target"]),
    ("bad channel", dict(inputs=[term(channel="U_theta")]),
     ["'inputs[0].channel' is 'U_theta'", "pitch, yaw, roll"]),
    ("bad fin", dict(inputs=[{**term(), "fin": 5, "channel": None}]), ["inputs[0]"]),
    ("bad signal", dict(inputs=[term(signal="sine")]),
     ["'inputs[0].signal' is 'sine'", "step, doublet, ramp, chirp, table"]),
    ("amplitude in metres", dict(inputs=[term(amplitude={"value": 8, "unit": "m"})]),
     ["'inputs[0].amplitude.unit' is 'm'", "deg, rad"]),
    ("amplitude bare number", dict(inputs=[term(amplitude=8)]),
     ["'inputs[0].amplitude' must be a mapping", "deg|rad"]),
    ("amplitude missing", dict(inputs=[{"channel": "yaw", "signal": "step"}]),
     ["'inputs[0].amplitude' is missing"]),
    ("negative start", dict(inputs=[term(start={"value": -1, "unit": "s"})]),
     ["'inputs[0].start' is -1 s", ">= 0"]),
    ("stop before start", dict(inputs=[term(start={"value": 1, "unit": "s"},
                                            stop={"value": 0.5, "unit": "s"})]),
     ["'inputs[0].stop'", "must come after 'start'"]),
    ("doublet without width", dict(inputs=[term(signal="doublet")]),
     ["'inputs[0].width' is missing"]),
    ("step with width", dict(inputs=[term(width={"value": 1, "unit": "s"})]),
     ["unknown key 'inputs[0].width'"]),
    ("ramp negative duration", dict(inputs=[term(signal="ramp",
                                                 duration={"value": -2, "unit": "s"})]),
     ["'inputs[0].duration' is -2 s", "> 0"]),
    ("chirp above nyquist", dict(inputs=[term(signal="chirp", duration={"value": 1, "unit": "s"},
                                              f0={"value": 1, "unit": "Hz"},
                                              f1={"value": 60, "unit": "Hz"})]),
     ["'inputs[0].f1' 60 Hz must be below half the sample rate (50 Hz)"]),
    ("chirp bad sweep", dict(inputs=[term(signal="chirp", duration={"value": 1, "unit": "s"},
                                          f0={"value": 1, "unit": "Hz"},
                                          f1={"value": 2, "unit": "Hz"}, sweep="cubic")]),
     ["'inputs[0].sweep' is 'cubic'", "logarithmic, linear"]),
    ("chirp frequency in rad/s", dict(inputs=[term(signal="chirp",
                                                   duration={"value": 1, "unit": "s"},
                                                   f0={"value": 1, "unit": "rad/s"},
                                                   f1={"value": 2, "unit": "Hz"})]),
     ["'inputs[0].f0.unit' is 'rad/s'", "Hz"]),
    ("wind unknown key", dict(wind={"sped": {"value": 1, "unit": "m/s"}}),
     ["unknown key 'wind.sped'"]),
    ("wind speed in km/h", dict(wind={"speed": {"value": 40, "unit": "km/h"}}),
     ["'wind.speed.unit' is 'km/h'", "m/s"]),
    ("wind negative speed", dict(wind={"speed": {"value": -3, "unit": "m/s"}}),
     ["'wind.speed' is -3 m/s"]),
    ("gust vector size", dict(wind={"gusts": [{"start": {"value": 1, "unit": "s"},
                                               "duration": {"value": 1, "unit": "s"},
                                               "peak": {"value": [1, 0], "unit": "m/s"}}]}),
     ["'wind.gusts[0].peak.value' must be a list of 3 finite numbers"]),
    ("gust missing duration", dict(wind={"gusts": [{"start": {"value": 1, "unit": "s"},
                                                    "peak": {"value": [1, 0, 0],
                                                             "unit": "m/s"}}]}),
     ["'wind.gusts[0].duration' is missing"]),
    ("wind steps not a list", dict(wind={"steps": {"time": 1}}), ["'wind.steps' must be a list"]),
    ("turbulence negative length", dict(wind={"turbulence": {
        "intensity": {"value": 0.3, "unit": "m/s"},
        "length_scale": {"value": -1, "unit": "m"}}}),
     ["'wind.turbulence.length_scale' is -1 m", "> 0"]),
    ("initial unknown key", dict(initial_state={"theta": 1}),
     ["unknown key 'initial_state.theta'"]),
    ("initial euler size", dict(initial_state={"euler": {"value": [0, 1], "unit": "deg"}}),
     ["'initial_state.euler.value' must be a list of 3"]),
    ("initial rates unit", dict(initial_state={"euler_rates": {"value": [0, 1, 0],
                                                               "unit": "deg"}}),
     ["'initial_state.euler_rates.unit' is 'deg'", "deg/s, rad/s"]),
    ("initial beyond travel", dict(config="rig", initial_state={
        "euler": {"value": [0, 45, 0], "unit": "deg"}}),
     ["'initial_state.euler' pitch 45 deg is beyond the rig's travel limit 30 deg"]),
]


@pytest.mark.parametrize("label,changes,expect", ERROR_CASES, ids=[c[0] for c in ERROR_CASES])
def test_schema_errors_name_file_key_and_fix(label, changes, expect):
    d = doc(**changes)
    if label == "missing name":
        del d["name"]
    if label == "bad fin":
        del d["inputs"][0]["channel"]
    with pytest.raises(ScenarioError) as exc:
        build(d)
    msg = str(exc.value)
    assert msg.startswith("case.yaml: "), msg
    for part in expect:
        assert part in msg, f"{part!r} not in {msg!r}"


def test_not_a_mapping_and_bad_yaml(tmp_path):
    with pytest.raises(ScenarioError, match="a scenario is a mapping"):
        build([1, 2])
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: [unclosed\n")
    with pytest.raises(ScenarioError, match=r"bad\.yaml: not valid YAML"):
        load_scenario(bad)
    with pytest.raises(ScenarioError, match="no such scenario file"):
        load_scenario(tmp_path / "missing.yaml")


def test_file_guards_and_strict_yaml(tmp_path):
    with pytest.raises(ScenarioError, match="is a directory, not a scenario file"):
        load_scenario(tmp_path)
    path = tmp_path / "dup.yaml"
    path.write_text(yaml.safe_dump(BASE, sort_keys=False) + "duration: {value: 5, unit: s}\n")
    with pytest.raises(ScenarioError, match=r"dup\.yaml: not valid YAML: .*key 'duration' is "
                                            r"given twice \(first on line 4\)"):
        load_scenario(path)
    path = tmp_path / "exp.yaml"
    path.write_text(yaml.safe_dump(doc(duration={"value": "DUR", "unit": "ms"}))
                    .replace("DUR", "2e3"))
    # 2e3 ms written without a dot is a number (YAML 1.1 would read a string)
    assert load_scenario(path).duration == 2.0


def test_override_through_a_non_mapping_is_an_error(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(doc(seed=3)))
    with pytest.raises(ScenarioError, match=r"cannot set 'seed.value': 'seed' is 3"):
        load_scenario(path, overrides={"seed.value": 1})
    assert load_scenario(path, overrides={"duration.value": 3}).duration == 3.0


def test_importing_scenarios_loads_neither_control_nor_mujoco():
    code = ("import sys, finrocket_sim.runs.scenario as s; s.load_scenario; "
            "print(sorted(m for m in ('control', 'mujoco') if m in sys.modules))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       timeout=120, cwd=Path(__file__).resolve().parents[2])
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "[]"


def test_unknown_preset_is_a_param_error():
    with pytest.raises(ParamError, match="unknown preset 'nope'"):
        build(doc(preset="nope"))


TABLE_HEAD = "t_s,u_deg\n"


@pytest.mark.parametrize("label,csv_text,extra,expect", [
    ("empty cell", TABLE_HEAD + "0,0\n1,\n2,3\n", {}, ["line 3, column 'u_deg'", "fill the gap"]),
    ("short row", TABLE_HEAD + "0,0\n1\n2,3\n", {}, ["line 3 has 1 fields", "fill the gap"]),
    ("not a number", TABLE_HEAD + "0,0\n1,abc\n", {}, ["line 3", "'abc' is not a number"]),
    ("unsorted", TABLE_HEAD + "0,0\n2,1\n1,3\n", {},
     ["line 4: t_s = 1 does not increase (previous 2)", "sort the table by time"]),
    ("duplicate time", TABLE_HEAD + "0,0\n1,1\n1,3\n", {}, ["line 4", "remove duplicate times"]),
    ("no time column", "time,u_deg\n0,0\n", {}, ["no 't_s' column"]),
    ("two value columns", "t_s,a,b\n0,0,0\n", {"column": None},
     ["'inputs[0].column' is missing", "has 2 value columns (a, b)"]),
    ("wrong column", TABLE_HEAD + "0,0\n", {"column": "v"},
     ["'inputs[0].column' is 'v'", "choose one of u_deg"]),
    ("header only", TABLE_HEAD, {}, ["needs a header row and at least one data row"]),
    ("no unit", TABLE_HEAD + "0,0\n", {"unit": None},
     ["'inputs[0].unit' is missing", "allowed: deg, rad"]),
    ("missing file", None, {}, ["'inputs[0].file' names", "does not exist"]),
])
def test_table_errors(tmp_path, label, csv_text, extra, expect):
    if csv_text is not None:
        (tmp_path / "u.csv").write_text(csv_text)
    t = {"channel": "roll", "signal": "table", "file": "u.csv", "unit": "deg"}
    t.update(extra)
    t = {k: v for k, v in t.items() if v is not None}
    with pytest.raises(ScenarioError) as exc:
        build(doc(inputs=[t]), base_dir=tmp_path)
    msg = str(exc.value)
    for part in expect:
        assert part in msg, f"{part!r} not in {msg!r}"


def test_cli_bad_scenario_exits_2_without_traceback(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(doc(duration={"value": -3, "unit": "s"})))
    r = subprocess.run([sys.executable, "-m", "finrocket_sim", "run", str(path),
                        "--out", str(tmp_path / "o")], capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 2
    assert "Traceback" not in r.stderr
    assert f"{path}: 'duration' is -3 s; it must be > 0" in r.stderr
    assert not (tmp_path / "o").exists()


def test_cli_bad_options_exit_2(tmp_path, capsys):
    scen = str(SCENARIOS / "table_roll.yaml")
    with pytest.raises(SystemExit) as exc:
        main(["run", scen, "--backend", "linear,quantum"])
    assert exc.value.code == 2
    assert "unknown backend(s) quantum" in capsys.readouterr().err
    assert main(["run", scen, "--out", str(tmp_path), "--video", str(tmp_path / "v.avi")]) == 2
    assert "suffix must be one of .mp4, .gif" in capsys.readouterr().err
    assert main(["run", scen, "--out", str(tmp_path), "--video", str(tmp_path / "v.mp4"),
                 "--width", "161"]) == 2
    assert "even width and height" in capsys.readouterr().err
    assert main(["run", scen, "--out", str(tmp_path), "--video", str(tmp_path / "v.mp4"),
                 "--camera", "nose"]) == 2
    assert "choose one of side, front, oblique" in capsys.readouterr().err
    assert main(["run", scen, "--backend", "linear", "--video", str(tmp_path / "v.mp4")]) == 2
    assert "add 'nonlinear' to --backend" in capsys.readouterr().err


# ---------------------------------------------------------------------------------------
# signals
# ---------------------------------------------------------------------------------------
def _inputs(*terms, duration=4.0, rate=100):
    return build(doc(inputs=list(terms), duration={"value": duration, "unit": "s"},
                     sample_rate={"value": rate, "unit": "Hz"}))


def test_step_doublet_ramp_and_sum():
    s = _inputs(term(amplitude={"value": 2, "unit": "deg"}, start={"value": 1, "unit": "s"},
                     stop={"value": 2, "unit": "s"}),
                {"fin": 2, "signal": "doublet", "amplitude": {"value": 3, "unit": "deg"},
                 "start": {"value": 0.5, "unit": "s"}, "width": {"value": 0.5, "unit": "s"}},
                {"channel": "roll", "signal": "ramp", "amplitude": {"value": 0.1, "unit": "rad"},
                 "start": {"value": 2, "unit": "s"}, "duration": {"value": 1, "unit": "s"}})
    t = np.array([0.0, 0.5, 0.99, 1.0, 1.5, 2.0, 2.5, 3.0, 3.5])
    u = np.degrees(s.fin_commands(t))
    step = np.array([0, 0, 0, 2, 2, 0, 0, 0, 0])
    doublet = np.array([0, 3, 3, -3, 0, 0, 0, 0, 0])
    ramp = np.degrees(0.1) * np.array([0, 0, 0, 0, 0, 0, 0.5, 1, 1])
    np.testing.assert_allclose(u[:, 0], step + ramp, atol=1e-12)
    np.testing.assert_allclose(u[:, 1], doublet + ramp, atol=1e-12)
    np.testing.assert_allclose(u[:, 2], -step + ramp, atol=1e-12)
    np.testing.assert_allclose(u[:, 3], ramp, atol=1e-12)


@pytest.mark.parametrize("sweep", ["linear", "logarithmic"])
def test_chirp_frequency_sweep(sweep):
    f0, f1, dur = 0.5, 4.0, 8.0
    s = _inputs({"channel": "pitch", "signal": "chirp", "amplitude": {"value": 2, "unit": "deg"},
                 "duration": {"value": dur, "unit": "s"}, "f0": {"value": f0, "unit": "Hz"},
                 "f1": {"value": f1, "unit": "Hz"}, "sweep": sweep}, duration=10.0, rate=1000)
    t = s.times()
    y = np.degrees(s.fin_commands()[:, 0])
    assert y[0] == 0.0 and np.all(y[t > dur + 1e-9] == 0.0)
    assert np.max(np.abs(y)) == pytest.approx(2.0, rel=1e-3)
    # instantaneous frequency from the zero crossings, against the sweep law
    m = (t > 0) & (t < dur)
    tt, yy = t[m], y[m]
    i = np.nonzero(np.signbit(yy[:-1]) != np.signbit(yy[1:]))[0]
    zc = tt[i] - yy[i] * (tt[i + 1] - tt[i]) / (yy[i + 1] - yy[i])
    f_est = 0.5 / np.diff(zc)
    tm = 0.5 * (zc[1:] + zc[:-1])
    law = f0 + (f1 - f0) * tm / dur if sweep == "linear" else f0 * (f1 / f0) ** (tm / dur)
    # a half period between zero crossings is the mean frequency over it, taken at its
    # midpoint: exact for the linear sweep, off by ~(k T)^2/24 < 0.3 % for the logarithmic
    # one (k = ln(f1/f0)/dur = 0.26 /s, T <= 1 s); 3 % is headroom over that bound
    np.testing.assert_allclose(f_est, law, rtol=0.03)


def test_table_linear_previous_and_hold(tmp_path):
    (tmp_path / "u.csv").write_text("t_s,u_deg,other\n0.5,0,9\n1.0,-4,9\n2.0,6,9\n")
    base = {"channel": "roll", "signal": "table", "file": "u.csv", "unit": "deg",
            "column": "u_deg"}
    t = np.array([0.0, 0.5, 0.75, 1.0, 1.5, 2.0, 3.0])
    lin = build(doc(inputs=[base]), base_dir=tmp_path).fin_commands(t)
    np.testing.assert_allclose(np.degrees(lin[:, 0]), [0, 0, -2, -4, 1, 6, 6], atol=1e-12)
    prev = build(doc(inputs=[{**base, "interpolation": "previous"}]),
                 base_dir=tmp_path).fin_commands(t)
    np.testing.assert_allclose(np.degrees(prev[:, 3]), [0, 0, 0, -4, -4, 6, 6], atol=1e-12)


def test_shipped_table_scenario():
    s = load_scenario(SCENARIOS / "table_roll.yaml")
    u = np.degrees(s.fin_commands(np.array([0.75, 2.0, 3.25, 6.0])))
    np.testing.assert_allclose(u[:, 0], [-2.5, -5, 0, 0], atol=1e-12)


def test_time_base():
    s = _inputs(term(), duration=2.0, rate=50)
    assert s.steps_per_sample == 20 and s.n_samples == 101 and s.total_steps == 2000
    np.testing.assert_allclose(s.times()[-1], 2.0)


# ---------------------------------------------------------------------------------------
# wind
# ---------------------------------------------------------------------------------------
def test_wind_steps_gusts_and_mean_speed():
    s = build(doc(duration={"value": 4, "unit": "s"}, wind={
        "speed": {"value": 12, "unit": "m/s"},
        "constant": {"value": [0, 0.5, 0], "unit": "m/s"},
        "steps": [{"time": {"value": 2, "unit": "s"},
                   "change": {"value": [2, 0, 0], "unit": "m/s"}}],
        "gusts": [{"start": {"value": 1, "unit": "s"}, "duration": {"value": 0.5, "unit": "s"},
                   "peak": {"value": [0, 0, 1], "unit": "m/s"}}]}))
    air = s.air_velocity(np.array([0.0, 1.25, 1.5, 2.0, 3.0]))
    np.testing.assert_allclose(air[:, 0], [-12, -12, -12, -14, -14])
    np.testing.assert_allclose(air[:, 1], 0.5)
    np.testing.assert_allclose(air[:, 2], [0, 1, 0, 0, 0], atol=1e-12)
    # speed 12 for t < 2 s (200 samples), 14 from 2 s (201 samples)
    assert s.mean_air_speed() == pytest.approx((200 * 12 + 201 * 14) / 401)
    assert s.wind.varies and s.wind.has_crossflow


def test_wind_off_scenario_is_still_air_and_not_for_the_linear_model():
    """Speed 0 (tunnel off, a swing test) is a valid scenario: the air is still; the paper's
    linear model, linearised about flight, refuses it with one line."""
    from finrocket_sim.core.errors import UserError
    from finrocket_sim.runs.runner import LinearBackend

    s = build(doc(wind={"speed": {"value": 0, "unit": "m/s"}}))
    np.testing.assert_array_equal(s.air_velocity(np.array([0.0, 1.0])), 0.0)
    assert s.mean_air_speed() == 0.0
    with pytest.raises(UserError, match="nonlinear backend"):
        LinearBackend().model(s)


def test_turbulence_statistics_and_seed():
    d = doc(duration={"value": 600, "unit": "s"}, seed=3, wind={
        "speed": {"value": 10, "unit": "m/s"},
        "turbulence": {"intensity": {"value": [0.5, 0.2, 0.2], "unit": "m/s"},
                       "length_scale": {"value": 2, "unit": "m"}}})
    s = build(d)
    air = s.air_velocity()
    u = -air[:, 0] - 10.0
    # 600 s of noise correlated over tau = 0.2 s: ~1500 independent samples, so the sample
    # standard deviation is within ~1.8 % (1/sqrt(2N)) of the intensity; 10 % is ~5 sigma
    assert np.std(u) == pytest.approx(0.5, rel=0.1)
    assert np.std(air[:, 1]) == pytest.approx(0.2, rel=0.1)
    # first-order: lag-one correlation exp(-dt/tau), tau = L/V = 0.2 s
    rho = np.corrcoef(u[:-1], u[1:])[0, 1]
    # the lag-one estimate's standard error is ~(1 - rho^2)/sqrt(N_eff) ~ 0.003: abs 0.01
    assert rho == pytest.approx(math.exp(-0.01 / 0.2), abs=0.01)
    np.testing.assert_array_equal(air, build(d).air_velocity())
    other = build({**d, "seed": 4}).air_velocity()
    assert not np.array_equal(air, other)


# ---------------------------------------------------------------------------------------
# frame time base of the video
# ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("duration,fps,dt", [(30.0, 10, 0.001), (13.0, 30, 0.001),
                                             (2.0, 24, 0.0015), (1.0, 7, 0.002)])
def test_frame_steps_are_k_over_fps(duration, fps, dt):
    k, steps = frame_steps(duration, fps, dt)
    assert k.size == math.floor(duration * fps + 1e-9) + 1
    assert np.all(np.abs(steps * dt - k / fps) <= dt / 2 + 1e-12)
    assert np.all(np.diff(steps) > 0)


# ---------------------------------------------------------------------------------------
# closed loop: controller and references
# ---------------------------------------------------------------------------------------
CONTROLLERS = SCENARIOS.parent / "controllers"


def ref(**kw) -> dict:
    r = {"track": "pitch", "signal": "step", "amplitude": {"value": 5, "unit": "deg"}}
    r.update(kw)
    return r


CLOSED_LOOP_ERRORS = [
    ("references without controller", dict(references=[ref()]),
     ["'references' need a 'controller'"]),
    ("missing controller file", dict(controller="nope.yaml", references=[ref()]),
     ["'controller' names", "nope.yaml, which does not exist"]),
    ("controller not a mapping", dict(controller=5), ["'controller' must be a controller file"]),
    ("inline controller bad key", dict(controller={"type": "pid", "rate": {
        "value": 100, "unit": "Hz"}, "pid": {}, "gain": 1}),
     ["'controller': case.yaml: controller: unknown key 'gain'"]),
    ("controller rate off the physics grid", dict(controller={"type": "pid", "rate": {
        "value": 300, "unit": "Hz"}, "pid": {}}), ["'controller'", "whole multiple"]),
    ("roll angle on a rate controller", dict(controller=str(CONTROLLERS / "pid.yaml"),
                                             references=[ref(track="roll_angle")]),
     ["'references[0].track' is 'roll_angle'", "use 'roll_rate'"]),
    ("unknown track", dict(controller=str(CONTROLLERS / "pid.yaml"),
                           references=[ref(track="heave")]),
     ["'references[0].track' is 'heave'; allowed: pitch, yaw, roll_rate, roll_angle"]),
    ("rate reference in degrees", dict(controller=str(CONTROLLERS / "pid.yaml"),
                                       references=[ref(track="roll_rate")]),
     ["'references[0].amplitude.unit' is 'deg'", "deg/s"]),
    ("reference unknown key", dict(controller=str(CONTROLLERS / "pid.yaml"),
                                   references=[ref(width={"value": 1, "unit": "s"})]),
     ["unknown key 'references[0].width'"]),
    ("reference beyond travel", dict(config="rig", controller=str(CONTROLLERS / "pid.yaml"),
                                     references=[ref(amplitude={"value": 40, "unit": "deg"})]),
     ["'references' ask for pitch 40 deg, beyond the rig's travel limit 30 deg"]),
    ("references not a list", dict(controller=str(CONTROLLERS / "pid.yaml"), references=ref()),
     ["'references' must be a list"]),
]


@pytest.mark.parametrize("label,changes,expect", CLOSED_LOOP_ERRORS,
                         ids=[c[0] for c in CLOSED_LOOP_ERRORS])
def test_closed_loop_errors_name_file_key_and_fix(label, changes, expect):
    with pytest.raises(ScenarioError) as exc:
        build(doc(**changes))
    msg = str(exc.value)
    assert msg.startswith("case.yaml: "), msg
    for part in expect:
        assert part in msg, f"{part!r} not in {msg!r}"


def test_references_use_the_input_signal_shapes(tmp_path):
    """A reference is the same shape as an input term: the same values at the same times."""
    (tmp_path / "r.csv").write_text("t_s,r\n0,0\n1,15\n2,15\n")
    # the inputs' sum stays within the +-90 deg a fin command may ask for
    shapes = [
        {"signal": "ramp", "amplitude": {"value": 40, "unit": "deg/s"},
         "start": {"value": 0.5, "unit": "s"}, "duration": {"value": 1, "unit": "s"}},
        {"signal": "doublet", "amplitude": {"value": 10, "unit": "deg/s"},
         "start": {"value": 2, "unit": "s"}, "width": {"value": 0.5, "unit": "s"}},
        {"signal": "table", "file": "r.csv", "unit": "deg/s", "interpolation": "previous"},
    ]
    refs = [{"track": "roll_rate", **s} for s in shapes]
    inputs = [{"channel": "roll", **s, **({"unit": "deg"} if s["signal"] == "table" else {}),
               **({"amplitude": {"value": s["amplitude"]["value"], "unit": "deg"}}
                  if "amplitude" in s else {})} for s in shapes]
    sc = build(doc(controller=str(CONTROLLERS / "pid.yaml"), references=refs, inputs=inputs,
                   duration={"value": 4, "unit": "s"}), base_dir=tmp_path)
    assert sc.closed_loop and sc.tracked == ("theta", "psi", "phidot")
    t = np.linspace(0, 4, 81)
    r = sc.reference_values(t)
    np.testing.assert_array_equal(r["theta"], 0.0)
    # the roll pattern is [1 1 1 1]: fin 1 carries the summed input signals, in rad as the
    # rates are in rad/s; the same numbers
    np.testing.assert_allclose(r["phidot"], sc.fin_commands(t)[:, 0], rtol=0, atol=1e-15)
    assert r["phidot"].max() == pytest.approx(math.radians(40 + 10 + 15))  # all three add


def test_a_controller_file_is_read_relative_to_the_scenario(tmp_path):
    d = doc(controller="../controllers/lqr.yaml", references=[ref()])
    sc = build(d, base_dir=SCENARIOS)
    assert sc.controller.name == "lqr" and sc.references[0].target == "theta"
    a, b = sc.new_controller(), sc.new_controller()
    assert a is not b and a is not sc.controller  # every run takes its own copy
    a.update(np.zeros(6), {"theta": 0.1})
    assert b.state is None and sc.controller.state is None
