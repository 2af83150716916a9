"""Closed loop on the (emulated) rig: ``rig drive`` with a closed-loop scenario puts the
controller in the real-time loop on the rig's telemetry, the models beside it fly their own
copies; a lost telemetry stream and a broken controller end the run neutral with exit 1.

The emulator runs as a subprocess on a pseudo-terminal (POSIX only), as in
tests/rig/test_rig_drive.py, whose helpers these tests share. Behaviour is asserted, not timing.
"""

from __future__ import annotations

import math
import os
import time
from pathlib import Path

import numpy as np
import pytest
from test_rig_drive import ROBUST, ROBUST_ARGS, _check_log, _last_row_neutral, emulator_process

from finrocket_sim.cli import main
from finrocket_sim.io.riglog import read_rig_log
from finrocket_sim.params import load_preset
from finrocket_sim.rig.drive import RigFault, drive
from finrocket_sim.rig.drive.options import DriveOptions
from finrocket_sim.rig.schedule import schedule_from_scenario

posix_only = pytest.mark.skipif(os.name != "posix", reason="the pty link is POSIX only")
ROOT = Path(__file__).resolve().parents[2]
PITCH = ROOT / "scenarios" / "lqr_pitch_step.yaml"
P = load_preset("paper")


@posix_only
@pytest.mark.slow
def test_lqr_pitch_step_tracks_on_the_emulated_rig(tmp_path):
    log = tmp_path / "lqr.csv"
    schedule = schedule_from_scenario(PITCH)
    assert schedule.loop is not None and schedule.config == "rig"
    with emulator_process(tmp_path, "--config", "rig", "--seed", "3") as emu:
        result = drive(schedule, emu.device(), log, params=P,
                       options=DriveOptions(rate_hz=200.0, seed=5, nonlinear_config="rig",
                                            **ROBUST), out=lambda s: None)
        rec = emu.stop()
    assert result.outcome == "completed"
    data, meta, _ = _check_log(log)
    assert meta["controller"] == "lqr" and "closed loop" in meta["notes"]
    t = data["t_s"]
    for col in ("ref_theta_deg", "ref_phidot_deg_s", "U_theta_deg", "linear_U_theta_deg",
                "nonlinear_U_theta_deg", "linear_delta1_cmd_deg", "nonlinear_delta1_cmd_deg"):
        assert col in data, col
    assert np.all(data["ref_theta_deg"][(t > 0.6) & (t < 4.9)] == 10.0)
    tail = (t > 4.0) & (t < t[-1])  # the last row is the stop cycle
    for prefix in ("", "linear_", "nonlinear_"):
        err = data["ref_theta_deg"][tail] - data[f"{prefix}theta_deg"][tail]
        # the rig (IMU attitude), and beside it the two models on their own loops
        # 0.5 deg: the offline target is 0.2 deg (docs/control.md); the real-time loop on a
        # shared machine skips cycles, which the margin absorbs
        assert abs(np.mean(err)) <= 0.5, prefix
    # the command sent is the rig controller's: its pitch pattern [1 0 -1 0] carries the
    # U_theta it logged (roll resolution by an IMU roll of ~0.1 deg changes it by < 1e-3,
    # the log's float32 command by ~1e-6 deg)
    mid = (t > 1.0) & (t < 4.0)
    u_theta = (data["delta1_cmd_deg"][mid] - data["delta3_cmd_deg"][mid]) / 2
    np.testing.assert_allclose(u_theta, data["U_theta_deg"][mid], atol=0.01)
    assert np.max(np.abs(u_theta)) > 1.0  # 100 times the atol: the comparison means something
    _last_row_neutral(data)
    assert rec["last_command"]["neutral"] is True


def _cli(tmp_path: Path, scenario: Path, device: str, *extra: str) -> tuple[int, Path]:
    log = tmp_path / "fault.csv"
    rc = main(["rig", "drive", str(scenario), "--device", device, "--log", str(log),
               "--quiet", "--no-nonlinear", *ROBUST_ARGS, *extra])
    return rc, log


@posix_only
def test_telemetry_loss_ends_the_closed_loop_neutral(tmp_path, capsys):
    with emulator_process(tmp_path, "--config", "ideal", "--stall-imu-after", "1") as emu:
        rc, log = _cli(tmp_path, PITCH, emu.device())
        time.sleep(0.1)
        rec = emu.stop()
    assert rc == 1
    assert "IMU stalled" in capsys.readouterr().err
    data, _, summary = _check_log(log, nonlinear=False)
    assert 0.9 < data["t_s"][-1] < 4.5 and "U_theta_deg" in data
    _last_row_neutral(data)
    assert summary["outcome"] == "fault" and summary["commands"]["neutral_sent"] >= 1
    assert rec["last_command"]["neutral"] is True


@posix_only
def test_nan_controller_output_ends_neutral_with_an_intact_log(tmp_path):
    schedule = schedule_from_scenario(PITCH)
    ctl = schedule.loop.controller
    real = ctl.update

    def broken(meas, refs=None):
        fins = real(meas, refs)
        return fins * np.nan if ctl.last["r"][0, 0] > 0 and broken.calls > 150 else fins

    def counting(meas, refs=None):
        broken.calls += 1
        return broken(meas, refs)

    broken.calls = 0
    ctl.update = counting
    log = tmp_path / "nan.csv"
    with emulator_process(tmp_path, "--config", "ideal") as emu:
        with pytest.raises(RigFault, match="non-finite") as exc:
            drive(schedule, emu.device(), log, params=P,
                  options=DriveOptions(nonlinear_config=None, **ROBUST), out=lambda s: None)
        rec = emu.stop()
    assert exc.value.result is not None and exc.value.result.outcome == "fault"
    data, meta = read_rig_log(log)  # the whole log reads back: every row valid
    assert 1.4 < data["t_s"][-1] < 2.5  # sample 151 of the 100 Hz controller, ~1.5 s
    assert np.all(np.isfinite(data["U_theta_deg"]))
    _last_row_neutral(data)
    assert rec["last_command"]["neutral"] is True


@posix_only
def test_out_of_range_controller_output_exits_1(tmp_path, capsys):
    """A controller without a fin limit whose command grows (an unstable state) beyond the
    servo range: the CLI ends the run neutral, exit 1."""
    scen = tmp_path / "grow.yaml"
    scen.write_text(
        "name: grow\nconfig: ideal\nduration: {value: 3, unit: s}\n"
        "controller:\n  type: state_space\n  rate: {value: 100, unit: Hz}\n"
        "  state_space: {A: [[1.05]], B: [[1.0]], C: [[1.0]], D: [[0.0]],\n"
        "                inputs: [ref_theta], outputs: [U_theta]}\n"
        "references:\n  - {track: pitch, signal: step, amplitude: {value: 1, unit: deg}}\n")
    with emulator_process(tmp_path, "--config", "ideal") as emu:
        rc, log = _cli(tmp_path, scen, emu.device())
        emu.stop()
    assert rc == 1
    err = capsys.readouterr().err
    assert "beyond the servo range" in err and "fin_limit" in err
    data, _, _ = _check_log(log, nonlinear=False)
    _last_row_neutral(data)
    # x[k] = r (1.05^k - 1) / 0.05 with r = 1 deg passes the 35 deg range after 21 samples
    # (later in wall time when a loaded machine skips cycles, so only "well before the end")
    assert data["t_s"][-1] < 2.0
    # the last accepted command was the largest within the range: one 5 % step below it
    u = data["U_theta_deg"]
    lim = math.degrees(P.servo.deflection_range)
    assert lim / 1.05 - 1.0 < np.max(u) <= lim
