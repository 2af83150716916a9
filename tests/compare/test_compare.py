"""The compare table on hand-computed trajectories, rig-log input, grids, and the paper table.

Hand-computed case: the reference is Y = 2 + s with s = +1, -1, +1, ... (n = 200 samples,
10 ms apart): mean 2, ||Y - mean Y|| = sqrt(n), Y_p = 3 (first +1), Y_s = 2 (the last
10 % of the record holds 20 samples, half of each sign).

- offset model Ŷ = Y + 0.5: e = 0.5 everywhere, so e_p = e_m = 0.5, Ŷ_p = 3.5, Ŷ_s = 2.5,
  fit_low = 100 (1 - 0.5/3), fit_mean = 100 (1 - 0.5/2) = 75, NRMSE fit = 50;
- scale model Ŷ = 1.5 Y: e = 0.5 Y, so e_p = 1.5, e_m = 0.5 sqrt((9 + 1)/2), Ŷ_p = 4.5,
  Ŷ_s = 3, fit_low = 50, fit_mean = 100 (1 - 0.5 sqrt(5)/2), NRMSE = 100 (1 - 0.5 sqrt 5).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from finrocket_sim.cli import main
from finrocket_sim.compare.align import compare
from finrocket_sim.compare.axes import AXES
from finrocket_sim.compare.entries import (
    CompareError,
    Entry,
    is_rig_log,
    resolve_entries,
    rig_log_trajectory,
)
from finrocket_sim.compare.freqresp import (
    align_phase,
    empirical_frequency_response,
    linear_frequency_response,
)
from finrocket_sim.compare.paper_table import PAPER_MODELS, paper_table
from finrocket_sim.core.trajectory import Trajectory
from finrocket_sim.io.riglog import RigLogWriter, read_rig_log, rig_log_columns
from finrocket_sim.io.tables import paper_table_markdown
from finrocket_sim.params import paper
from finrocket_sim.runs import paper_runs as PR
from finrocket_sim.runs.runner import LinearBackend, run_scenario
from finrocket_sim.runs.scenario import scenario_from_dict

N = 200
DT = 0.01
T = np.arange(N) * DT
S = np.where(np.arange(N) % 2 == 0, 1.0, -1.0)
Y = 2.0 + S

OFFSET = {"Yhat_p": 3.5, "Y_p": 3.0, "Yhat_s": 2.5, "Y_s": 2.0, "e_p": 0.5, "e_m": 0.5,
          "fit_low_pct": 100 * (1 - 0.5 / 3), "fit_mean_pct": 75.0, "nrmse_fit_pct": 50.0}
SCALE = {"Yhat_p": 4.5, "Y_p": 3.0, "Yhat_s": 3.0, "Y_s": 2.0, "e_p": 1.5,
         "e_m": 0.5 * math.sqrt(5), "fit_low_pct": 50.0,
         "fit_mean_pct": 100 * (1 - 0.5 * math.sqrt(5) / 2),
         "nrmse_fit_pct": 100 * (1 - 0.5 * math.sqrt(5))}


def _traj(name: str, t, theta, *, axis: str = "pitch", rate=None) -> Trajectory:
    """A run-CSV-like trajectory: the signal on one axis, a constant command on it."""
    n = len(t)
    cols = {"t_s": t, **{f"delta{i}_deg": np.zeros(n) for i in range(1, 5)}}
    for c in ("phi_deg", "theta_deg", "psi_deg", "phidot_deg_s", "thetadot_deg_s",
              "psidot_deg_s"):
        cols[c] = np.zeros(n)
    if axis == "pitch":
        cols["delta1_deg"], cols["delta3_deg"] = np.ones(n), -np.ones(n)
        cols["theta_deg"] = theta
        cols["thetadot_deg_s"] = np.gradient(theta, t) if rate is None else rate
    else:  # roll: the table takes the rate
        for i in range(1, 5):
            cols[f"delta{i}_deg"] = -np.ones(n)
        cols["phidot_deg_s"] = theta
        cols["phi_deg"] = np.concatenate([[0.0], np.cumsum(theta[1:] * np.diff(t))])
    return Trajectory(backend=name, scenario="hand", columns=cols)


def _write(tmp: Path, name: str, traj: Trajectory) -> Path:
    d = tmp / name
    return traj.write_csv(d / f"{name}.csv")


def _check(row: dict, want: dict) -> None:
    for k, v in want.items():
        assert row[k] == pytest.approx(v, rel=1e-9, abs=1e-12), k


def test_hand_computed_offset_and_scale_via_cli(tmp_path, capsys):
    ref = _write(tmp_path, "ref", _traj("ref", T, Y))
    off = _write(tmp_path, "offset", _traj("offset", T, Y + 0.5))
    sca = _write(tmp_path, "scale", _traj("scale", T, 1.5 * Y))
    out = tmp_path / "out"
    assert main(["compare", str(off), str(sca), "--reference", str(ref), "--out", str(out),
                 "--no-plots"]) == 0
    table = json.loads((out / "table.json").read_text())
    assert table["reference"]["label"] == "ref" and table["synthetic"] is False
    assert list(table["axes"]) == ["pitch"]  # only the commanded axis
    a = table["axes"]["pitch"]
    assert a["signal"] == "theta_deg" and a["unit"] == "deg"
    _check(a["models"]["offset"], OFFSET)
    _check(a["models"]["scale"], SCALE)
    # the CSV carries the same numbers, one row per model and axis
    rows = (out / "table.csv").read_text().splitlines()
    assert rows[0].startswith("model,reference,axis,signal,unit,Yhat_p,Y_p")
    assert len(rows) == 3 and rows[1].startswith("offset,ref,pitch,theta_deg,deg,3.5,3,")
    md = (out / "table.md").read_text()
    assert "| fit, mean [%] | 75.0 |" in md and "| NRMSE fit [%] | 50.0 |" in md
    assert "reference peak Y_p" in capsys.readouterr().out


def test_roll_is_scored_on_the_rate():
    ref = Entry("ref", _traj("ref", T, Y, axis="roll"))
    mod = Entry("m", _traj("m", T, Y + 0.5, axis="roll"))
    comp = compare([ref, mod], "ref")
    a = comp.table["axes"]["roll"]
    assert a["signal"] == "phidot_deg_s" and a["unit"] == "deg/s"
    _check(a["models"]["m"], OFFSET)


def test_model_on_another_grid_is_interpolated_onto_the_reference():
    t2 = np.arange(2 * N - 1) * DT / 2  # twice as fine, same span
    y2 = np.interp(t2, T, Y) + 0.5
    comp = compare([Entry("ref", _traj("ref", T, Y)), Entry("fine", _traj("f", t2, y2))],
                     "ref")
    assert comp.t.size == N
    _check(comp.table["axes"]["pitch"]["models"]["fine"], OFFSET)


def test_partial_overlap_uses_the_common_span_and_says_so():
    late = _traj("late", T + 1.0, np.interp(T + 1.0, T, Y, right=2.0))
    comp = compare([Entry("ref", _traj("ref", T, Y)), Entry("late", late)], "ref")
    assert comp.t[0] == pytest.approx(1.0) and comp.t[-1] == pytest.approx(T[-1])
    assert any("overlap" in n for n in comp.table["notes"])


def test_no_overlap_is_an_error(tmp_path, capsys):
    ref = _write(tmp_path, "ref", _traj("ref", T, Y))
    far = _write(tmp_path, "far", _traj("far", T + 10.0, Y))
    with pytest.raises(CompareError, match="do not overlap"):
        compare([Entry("ref", _traj("ref", T, Y)), Entry("far", _traj("f", T + 10, Y))],
                  "ref")
    assert main(["compare", str(far), "--reference", str(ref), "--out",
                 str(tmp_path / "o")]) == 2
    assert "do not overlap" in capsys.readouterr().err


def test_unknown_reference_and_missing_file_are_user_errors(tmp_path, capsys):
    ref = _write(tmp_path, "ref", _traj("ref", T, Y))
    assert main(["compare", str(ref), "--reference", "nope", "--out", str(tmp_path)]) == 2
    assert "neither a label" in capsys.readouterr().err
    assert main(["compare", str(tmp_path / "x.csv"), "--reference", str(ref)]) == 2
    assert "no such trajectory file" in capsys.readouterr().err
    assert main(["compare", str(ref), "--out", str(tmp_path)]) == 2
    assert "--reference" in capsys.readouterr().err


def test_label_clash_gets_the_folder_name(tmp_path):
    a = _traj("l", T, Y).write_csv(tmp_path / "a" / "linear.csv")
    b = _traj("l", T, Y + 0.5).write_csv(tmp_path / "b" / "linear.csv")
    entries, ref = resolve_entries([str(a), str(b)], str(b))
    assert [e.label for e in entries] == ["a/linear", "b/linear"] and ref == "b/linear"
    entries, ref = resolve_entries([f"mine={a}", str(b)], "mine")
    assert [e.label for e in entries] == ["mine", "linear"] and ref == "mine"


def _write_rig_log(path: Path, t, theta, q, phi, *, synthetic: bool) -> None:
    cols = rig_log_columns()
    meta = {"rig_id": "test", "air_speed_m_s": 13.2, "sample_rate_hz": 100.0,
            "synthetic": synthetic}
    with RigLogWriter(path, meta, cols) as w:
        for k in range(len(t)):
            row = dict.fromkeys(cols, 0.0)
            row.update(t_s=t[k], delta1_cmd_deg=1.0, delta3_cmd_deg=-1.0, theta_deg=theta[k],
                       q_deg_s=q[k], phi_deg=phi[k])
            w.write_row(row)


def test_rig_log_input_mapping_and_synthetic_label(tmp_path, capsys):
    ramp = np.linspace(0.0, 700.0, N)  # roll beyond 180 deg: the log wraps it
    wrapped = (ramp + 180.0) % 360.0 - 180.0
    rate = np.full(N, 0.25)
    log = tmp_path / "bench.csv"
    _write_rig_log(log, T, Y, rate, wrapped, synthetic=True)
    assert is_rig_log(log)
    data, meta = read_rig_log(log)
    tr = rig_log_trajectory(data, meta)
    np.testing.assert_allclose(tr["phi_deg"], ramp, atol=1e-9)  # unwrapped
    np.testing.assert_array_equal(tr["thetadot_deg_s"], rate)  # q as the pitch rate
    np.testing.assert_array_equal(tr["delta1_deg"], 1.0)

    model = _write(tmp_path, "linear", _traj("linear", T, Y + 0.5, rate=rate + 1.0))
    out = tmp_path / "out"
    assert main(["compare", str(model), str(log), "--reference", "bench", "--out", str(out)]) == 0
    table = json.loads((out / "table.json").read_text())
    assert table["synthetic"] is True and table["reference"]["kind"] == "rig-log"
    assert "SYNTHETIC" in table["title"]
    _check(table["axes"]["pitch"]["models"]["linear"], OFFSET)
    assert "SYNTHETIC" in (out / "table.md").read_text()
    assert (out / "fig7_pitch.png").stat().st_size < 300_000
    assert "synthetic" in capsys.readouterr().out


def test_rig_log_model_columns(tmp_path):
    cols = rig_log_columns(model_prefixes=("linear",))
    meta = {"rig_id": "t", "air_speed_m_s": 13.2, "sample_rate_hz": 100.0, "synthetic": False}
    log = tmp_path / "drive.csv"
    with RigLogWriter(log, meta, cols) as w:
        for k in range(N):
            row = dict.fromkeys(cols, 0.0)
            row.update(t_s=T[k], delta1_cmd_deg=1.0, delta3_cmd_deg=-1.0, theta_deg=Y[k],
                       linear_theta_deg=Y[k] + 0.5)
            w.write_row(row)
    entries, ref = resolve_entries([str(log)], "drive", log_models=True)
    assert [e.label for e in entries] == ["drive", "drive:linear"]
    comp = compare(entries, ref)
    _check(comp.table["axes"]["pitch"]["models"]["drive:linear"], OFFSET)
    assert comp.table["synthetic"] is False


def test_synth_log_is_a_synthetic_rig_log(tmp_path, capsys):
    sc = tmp_path / "short.yaml"
    sc.write_text("name: short\nconfig: rig\nduration: {value: 1, unit: s}\n"
                  "inputs:\n  - channel: pitch\n    signal: step\n"
                  "    amplitude: {value: 4, unit: deg}\n")
    log = tmp_path / "s.csv"
    assert main(["synth-log", str(sc), "--out", str(log)]) == 0
    data, meta = read_rig_log(log)
    assert meta["synthetic"] is True and "SYNTHETIC" in meta["notes"]
    assert data["t_s"].size == 101 and np.all(data["delta1_cmd_deg"] == 4.0)
    assert np.ptp(data["theta_deg"]) > 1.0  # it moved, through the noisy IMU
    assert main(["synth-log", str(sc), "--out", str(log)]) == 2  # exists
    assert "--overwrite" in capsys.readouterr().err


def test_frequency_response_of_a_linear_chirp_matches_the_analytic_bode():
    # 9 s after the chirp: the pitch mode (decay time 1/(zeta w_n) ~ 3.6 s) has rung down
    raw = {"name": "chirp", "duration": {"value": 50, "unit": "s"},
           "inputs": [{"channel": "pitch", "signal": "chirp",
                       "amplitude": {"value": 2, "unit": "deg"},
                       "start": {"value": 1, "unit": "s"},
                       "duration": {"value": 40, "unit": "s"},
                       "f0": {"value": 0.1, "unit": "Hz"}, "f1": {"value": 2, "unit": "Hz"}}]}
    sc = scenario_from_dict(raw)
    tr = run_scenario(sc, "linear")
    est = empirical_frequency_response(tr, "pitch", min_level=0.2)
    ana = linear_frequency_response(sc.params, "pitch", est.w, speed=sc.mean_air_speed())
    est = align_phase(est, ana)
    assert est.w[0] < 1.0 < 2.8 < est.w[-1]  # the band holds the pitch mode (2.83 rad/s)
    inner = (est.w > 2 * np.pi * 0.15) & (est.w < 2 * np.pi * 1.8)  # leakage at the edges
    assert np.count_nonzero(inner) > 40
    np.testing.assert_allclose(est.mag_db[inner], ana.mag_db[inner], atol=0.1)
    np.testing.assert_allclose(est.phase_deg[inner], ana.phase_deg[inner], atol=1.0)
    assert est.end_activity < 0.05
    assert LinearBackend().model(sc).speed == pytest.approx(sc.mean_air_speed())
    step = run_scenario(scenario_from_dict({**raw, "inputs": [
        {"channel": "pitch", "signal": "step", "amplitude": {"value": 1, "unit": "deg"}}]}),
        "linear")
    with pytest.raises(CompareError, match="chirp"):
        empirical_frequency_response(step, "pitch")


# --- the paper's numbers ---------------------------------------------------------------
@pytest.fixture(scope="module")
def paper_runs():
    return PR.paper_runs("paper")


def test_paper_scenarios_are_the_eq47_inputs():
    for axis in AXES:
        sc = PR.paper_scenario(axis)
        u = np.degrees(sc.fin_commands())
        np.testing.assert_allclose(u[0], paper.EXPERIMENT_INPUTS_DEG[axis])
        assert sc.duration == (30.0 if axis == "roll" else 13.0) and sc.config == "rig"


def test_paper_table_sets_models_next_to_the_measured_numbers(paper_runs):
    t = paper_table(paper_runs)
    assert t["experiment_time_series_public"] is False
    for axis in AXES:
        a = t["experiment"]["axes"][axis]
        assert a["measured"]["Y_p"] == paper.EXPERIMENT[axis]["y_p"]
        assert a["measured"]["fit_low_pct"] == paper.EXPERIMENT[axis]["fit_low"]
        for m in PAPER_MODELS:
            row = a["models"][m]
            want = 100 * (1 - abs(abs(row["Yhat_p"]) - a["measured"]["Y_p"])
                          / a["measured"]["Y_p"])
            assert row["peak_score_pct"] == pytest.approx(want)
    ex = t["experiment"]["axes"]
    # the rig model's friction brings the roll rate to the rig's 1483 deg/s
    assert ex["roll"]["models"]["nonlinear-rig"]["peak_score_pct"] > 95
    assert ex["roll"]["models"]["linear"]["peak_score_pct"] < 50
    assert ex["pitch"]["models"]["linear"]["peak_score_pct"] > 95
    sim = t["vs_rig_simulator"]["axes"]
    assert sim["pitch"]["models"]["linear"]["nrmse_fit_pct"] > 50
    md = paper_table_markdown(t)
    assert "No experimental time series" in md and "PEAK-ONLY" in t["notes"][1]
    assert "peak-only" in md.lower()


def test_compare_paper_cli(paper_runs, tmp_path, monkeypatch, capsys):
    from finrocket_sim.cli import compare as compare_cli

    monkeypatch.setattr(PR, "paper_runs", lambda preset, progress=None: paper_runs)
    monkeypatch.setattr(compare_cli, "_paper_chirp", lambda *a, **k: None)
    assert main(["compare", "--paper", "--out", str(tmp_path)]) == 0
    for f in ("paper_table.md", "paper_table.csv", "paper_table.json",
              "paper_table_fig7_pitch.png", "paper_table_fig7_yaw.png",
              "paper_table_fig7_roll.png"):
        assert (tmp_path / f).is_file(), f
    for png in tmp_path.glob("*.png"):
        assert png.stat().st_size < 300_000
    assert "No experimental time series" in capsys.readouterr().out
    assert main(["compare", "--paper", "x.csv"]) == 2
