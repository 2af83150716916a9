"""`rig replay`: a log's commands into the models on the log's own (uneven) time base."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from finrocket_sim.cli import main
from finrocket_sim.compare.metrics import nrmse_fit
from finrocket_sim.io.riglog import RigLogWriter, read_rig_log
from finrocket_sim.rig.replay import replay
from finrocket_sim.runs.runner import run_scenario
from finrocket_sim.runs.scenario import load_scenario

SCENARIO = Path(__file__).resolve().parents[2] / "scenarios" / "paper_pitch_step.yaml"


@pytest.fixture(scope="module")
def synth_log(tmp_path_factory):
    path = tmp_path_factory.mktemp("replay") / "pitch.csv"
    assert main(["synth-log", str(SCENARIO), "--out", str(path)]) == 0
    return path


def test_replay_of_a_synthetic_log_reproduces_its_source(synth_log, tmp_path):
    # the synthetic log is the rig configuration's own output (seed 0): replayed on the
    # same configuration and seed, the nonlinear model reproduces it to round-off
    out = tmp_path / "report"
    assert main(["rig", "replay", str(synth_log), "--out", str(out), "--config", "rig",
                 "--seed", "0", "--no-plots"]) == 0
    table = json.loads((out / "table.json").read_text())
    assert table["synthetic"] is True and "SYNTHETIC" in table["title"]
    nl = table["axes"]["pitch"]["models"]["nonlinear"]
    assert nl["e_p"] < 1e-9  # deg: both are the same RK4 run, the log stores %.9g digits
    # the linear replay against the (noisy) log scores what the runner scores linear against
    # the noise-free rig: 0.05 deg of attitude noise on a ~2 deg-std signal adds in
    # quadrature to a ~26 % error norm and moves the fit by ~0.1 % (0.5 leaves 4x margin)
    lin = table["axes"]["pitch"]["models"]["linear"]
    sc = load_scenario(SCENARIO)
    y_lin = run_scenario(sc, "linear")["theta_deg"]
    y_rig = run_scenario(sc, "nonlinear")["theta_deg"]

    assert lin["nrmse_fit_pct"] == pytest.approx(nrmse_fit(y_rig, y_lin), abs=0.5)
    assert lin["nrmse_fit_pct"] < 90.0  # and the rig is visibly not the linear model


def test_uneven_time_base_holds_commands_between_rows(synth_log, tmp_path):
    data, meta = read_rig_log(synth_log)
    keep = np.ones(data["t_s"].size, dtype=bool)
    keep[1::3] = False  # drop every third row: uneven spacing 10 ms / 20 ms
    keep[2::7] = False
    uneven = tmp_path / "uneven.csv"
    cols = list(meta["columns"])
    wmeta = {k: meta[k] for k in ("rig_id", "air_speed_m_s", "sample_rate_hz", "synthetic")}
    with RigLogWriter(uneven, wmeta, cols) as w:
        for k in np.nonzero(keep)[0]:
            w.write_row({c: data[c][k] for c in cols})
    full, _, _ = replay(synth_log, config="ideal")
    part, _, _ = replay(uneven, config="ideal")
    t_full = full[1].traj.t
    t_part = part[1].traj.t
    idx = np.searchsorted(t_full, t_part)
    # a step input is the same held command whichever rows carry it: at the shared times
    # the linear replay agrees (exact ZOH in both; only the step count per advance differs)
    np.testing.assert_allclose(part[1].traj["theta_deg"], full[1].traj["theta_deg"][idx],
                               rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(part[2].traj["theta_deg"], full[2].traj["theta_deg"][idx],
                               rtol=1e-9, atol=1e-9)


def test_missing_log_is_a_user_error(tmp_path, capsys):
    assert main(["rig", "replay", str(tmp_path / "nope.csv")]) == 2
    assert "no such rig log" in capsys.readouterr().err
