"""The column table: trajectory and rig-log columns, the mapping between them, and that the
writers and readers keep to it."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from finrocket_sim.cli import main
from finrocket_sim.compare.entries import load_entries
from finrocket_sim.control.mixing import COMMAND_NAMES
from finrocket_sim.core import columns
from finrocket_sim.core.columns import (
    RIG_LOG_READ_AS,
    RIG_LOG_TABLE,
    SIMULATED_RIG_LOG,
    TRAJECTORY_TABLE,
    backend_columns,
)
from finrocket_sim.core.trajectory import unit_of
from finrocket_sim.io.riglog import RigLogWriter, read_rig_log, rig_log_columns
from finrocket_sim.runs import runner
from finrocket_sim.runs.scenario import load_scenario

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"


def _is_subsequence(names, of) -> bool:
    rest = iter(of)
    return all(n in rest for n in names)


# --- the table itself ------------------------------------------------------------------
def test_trajectory_units_are_the_ones_their_suffixes_spell():
    assert {c.name: c.unit for c in TRAJECTORY_TABLE.values()} == \
        {name: unit_of(name) for name in TRAJECTORY_TABLE}


def test_the_table_knows_the_runner_backends_and_the_control_layer_commands():
    assert set(columns.BACKENDS) == set(runner.BACKENDS)
    assert columns.CHANNEL_COMMANDS == tuple(f"{n}_deg" for n in COMMAND_NAMES)
    with pytest.raises(ValueError, match="backend"):
        backend_columns("rig")


# --- the mapping -----------------------------------------------------------------------
def test_the_mapping_joins_columns_of_both_tables_of_the_same_unit():
    for mapping in (SIMULATED_RIG_LOG, RIG_LOG_READ_AS):
        assert len(set(mapping.values())) == len(mapping)  # one to one
        for log_name, traj_name in mapping.items():
            assert RIG_LOG_TABLE[log_name].unit == TRAJECTORY_TABLE[traj_name].unit
    # every column a log holds but its sequence number and flags is written and read
    assert set(SIMULATED_RIG_LOG) == set(RIG_LOG_READ_AS) == \
        set(RIG_LOG_TABLE) - {columns.LOG_SEQ, columns.LOG_FLAGS}
    # a simulated log is made from the nonlinear backend's columns
    assert all("nonlinear" in TRAJECTORY_TABLE[t].backends for t in SIMULATED_RIG_LOG.values())


def test_trajectory_names_round_trip_through_the_rig_log():
    log_of = {traj: log for log, traj in SIMULATED_RIG_LOG.items()}
    back = {traj: RIG_LOG_READ_AS[log_of[traj]] for traj in log_of}
    # time, commands and servo angles come back as themselves; what the IMU reported comes
    # back as what it measures: the gimbal angles, and p, q, r as the Euler rates
    assert back == {
        "t_s": "t_s",
        **{f"delta{i}_deg": f"delta{i}_deg" for i in range(1, 5)},
        **{f"fin{i}_deg": f"fin{i}_deg" for i in range(1, 5)},
        "imu_phi_deg": "phi_deg", "imu_theta_deg": "theta_deg", "imu_psi_deg": "psi_deg",
        "imu_p_deg_s": "phidot_deg_s", "imu_q_deg_s": "thetadot_deg_s",
        "imu_r_deg_s": "psidot_deg_s",
    }


# --- the writers and readers -----------------------------------------------------------
def test_a_written_rig_log_has_exactly_the_table_columns_and_units(tmp_path):
    cols = rig_log_columns(measured_fins=True, seq=True, flags=True)
    meta = {"rig_id": "t", "air_speed_m_s": 13.2, "sample_rate_hz": 100.0, "synthetic": False}
    with RigLogWriter(tmp_path / "log.csv", meta, cols) as w:
        w.write_row([0.0] * len(cols))
    data, read = read_rig_log(tmp_path / "log.csv")
    assert read["columns"] == list(RIG_LOG_TABLE)
    assert read["units"] == {c.name: c.unit for c in RIG_LOG_TABLE.values()}
    assert list(data) == list(RIG_LOG_TABLE)
    assert [c for c in RIG_LOG_TABLE.values() if c.required] == \
        [RIG_LOG_TABLE[n] for n in rig_log_columns()]


@pytest.fixture(scope="module")
def short_pitch_step(tmp_path_factory) -> Path:
    """The paper's pitch step, cut to 1 s."""
    raw = yaml.safe_load((SCENARIOS / "paper_pitch_step.yaml").read_text())
    raw["duration"] = {"value": 1.0, "unit": "s"}
    raw["seed"] = 3
    path = tmp_path_factory.mktemp("columns") / "step.yaml"
    path.write_text(yaml.safe_dump(raw))
    return path


@pytest.mark.parametrize("backend", ["linear", "nonlinear"])
def test_an_open_loop_run_writes_its_table_columns_in_order(short_pitch_step, backend):
    traj = runner.run_scenario(load_scenario(short_pitch_step), backend)
    assert traj.names == backend_columns(backend)


@pytest.mark.parametrize("backend", ["linear", "nonlinear"])
@pytest.mark.parametrize("scenario", ["pid_pitch_step", "lqr_roll_rate"])
def test_a_closed_loop_run_writes_table_columns_in_table_order(backend, scenario):
    sc = load_scenario(SCENARIOS / f"{scenario}.yaml", overrides={"duration.value": 0.2})
    names = runner.run_scenario(sc, backend).names
    assert _is_subsequence(names, backend_columns(backend, closed_loop=True))
    assert set(columns.CHANNEL_COMMANDS) <= set(names)
    tracked = [n for n in names if n.startswith("ref_")]
    assert tracked and all(
        columns.error_column(n.removeprefix("ref_")) in names for n in tracked)
    if backend == "nonlinear":  # the rig plant: every sensor and the air
        assert set(backend_columns("nonlinear")) <= set(names)


def test_a_synthetic_log_reads_back_as_its_source_columns(short_pitch_step, tmp_path):
    log = tmp_path / "step.csv"
    assert main(["synth-log", str(short_pitch_step), "--out", str(log)]) == 0
    source = runner.run_scenario(load_scenario(short_pitch_step, overrides={"config": "rig"}),
                                 "nonlinear")
    entry = load_entries(str(log))[0]
    assert read_rig_log(log)[1]["columns"] == [c for c in RIG_LOG_TABLE if c != "flags"]
    assert entry.traj.names == tuple(RIG_LOG_READ_AS.values())
    for log_name, traj_name in SIMULATED_RIG_LOG.items():
        # the log keeps every bit (repr of floats); roll stays within +-180 deg here, so
        # unwrapping it changes nothing
        np.testing.assert_array_equal(entry.traj[RIG_LOG_READ_AS[log_name]],
                                      source[traj_name], err_msg=log_name)
