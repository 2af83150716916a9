"""scenarios/lqr_spin_hold.yaml driven by ``rig drive`` against the emulated rig: the LQR in
the real-time loop spins the rig up to 720 deg/s and holds a 5 deg pitch step while it spins
(docs/spin.md). The emulator runs as a subprocess on a pseudo-terminal, as in
tests/rig/test_rig_drive.py, whose helpers this test shares. Behaviour is asserted, not
timing."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
from test_rig_drive import ROBUST, _check_log, _last_row_neutral, emulator_process

from finrocket_sim.params import load_preset
from finrocket_sim.rig.drive import drive
from finrocket_sim.rig.drive.options import DriveOptions
from finrocket_sim.rig.schedule import schedule_from_scenario

ROOT = Path(__file__).resolve().parents[2]
SPIN = ROOT / "scenarios" / "lqr_spin_hold.yaml"


@pytest.mark.skipif(os.name != "posix", reason="the pty link is POSIX only")
@pytest.mark.slow
def test_the_emulated_rig_holds_a_pitch_step_while_spinning(tmp_path):
    log = tmp_path / "spin.csv"
    schedule = schedule_from_scenario(SPIN)
    with emulator_process(tmp_path, "--config", "rig", "--seed", "3") as emu:
        result = drive(schedule, emu.device(), log, params=load_preset("paper"),
                       options=DriveOptions(rate_hz=200.0, seed=5, nonlinear_config="rig",
                                            **ROBUST), out=lambda s: None)
        emu.stop()
    assert result.outcome == "completed"
    data, _, _ = _check_log(log)
    t = data["t_s"]
    live = t < t[-1]  # the last row is the stop cycle
    spinning = (t >= 4.5) & live
    last = (t >= 8.0) & live
    for prefix in ("", "nonlinear_"):  # the emulated rig, and the model beside it
        # 2 %: the roll loop's band (p is the body rate, phidot at theta of a few degrees)
        rate = data[f"{prefix}p_deg_s"][spinning]
        assert np.all(np.abs(rate - 720.0) <= 0.02 * 720.0), prefix
        # 0.5 deg over the last second: the closed-loop rig test's tolerance at rest
        # (tests/rig/test_closed_loop_rig.py: the real-time loop skips cycles on a shared
        # machine); measured 0.05 deg
        assert abs(np.mean(data[f"{prefix}theta_deg"][last]) - 5.0) <= 0.5, prefix
    _last_row_neutral(data)
