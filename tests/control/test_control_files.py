"""Controller files: units at the edge, errors that name the file, the key and the fix;
the design command end to end."""

from __future__ import annotations

import json
import math
import re

import pytest
import yaml

from finrocket_sim.cli import main
from finrocket_sim.control.files import controller_from_dict, load_controller
from finrocket_sim.control.interface import ControllerError
from finrocket_sim.core.errors import UserError, exit_code

PID = {"type": "pid", "rate": {"value": 50, "unit": "Hz"}, "roll": "rate",
       "fin_limit": {"value": 20, "unit": "deg"},
       "pid": {"pitch": {"kp": {"value": -1.0, "unit": "-"},
                         "ki": {"value": -2.0, "unit": "1/s"},
                         "kd": {"value": -0.5, "unit": "s"},
                         "derivative_filter": {"value": 20, "unit": "ms"}},
               "roll": {"kp": {"value": -0.2, "unit": "s"}}}}


def test_units_are_converted_at_the_edge():
    ctl = controller_from_dict(PID)
    assert ctl.dt == pytest.approx(0.02)
    assert ctl.fin_limit == pytest.approx(math.radians(20))
    # D of the pitch row on theta: -(kp + kd / (Tf + dt)) with Tf = dt = 0.02 s
    assert ctl.law.D[0, 1] == pytest.approx(-(-1.0 - 0.5 / 0.04))


@pytest.mark.parametrize(("change", "key", "fix"), [
    ({"rate": {"value": 100, "unit": "rpm"}}, "'rate.unit'", "allowed: Hz"),
    ({"type": "fuzzy"}, "'type'", "allowed: lqr, pid, state_space"),
    ({"delay_samples": 0.5}, "'delay_samples'", "whole number"),
    ({"pid": {"pitch": {"kp": {"value": -1.0, "unit": "s"}}}}, "'pid.pitch.kp.unit'",
     "allowed: -"),
    ({"pid": {"roll": {"kq": {"value": 1, "unit": "s"}}}}, "'pid.roll.kq'", "allowed here"),
    ({"roll": "spin"}, "'roll'", "allowed: rate, angle"),
])
def test_bad_files_name_the_file_the_key_and_the_fix(tmp_path, change, key, fix):
    doc = {**PID, **change}
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(doc))
    with pytest.raises(ControllerError) as exc:
        load_controller(path)
    msg = str(exc.value)
    assert str(path) in msg and key in msg and fix in msg
    assert exit_code(exc.value) == 2


def test_lqr_file_needs_every_input_weight(tmp_path):
    doc = {"type": "lqr", "rate": {"value": 100, "unit": "Hz"},
           "lqr": {"max_state": {"int_theta": {"value": 1, "unit": "deg s"}},
                   "max_input": {"U_theta": {"value": 5, "unit": "deg"}}}}
    path = tmp_path / "l.yaml"
    path.write_text(yaml.safe_dump(doc))
    with pytest.raises(UserError, match="lqr.max_input.U_psi"):
        load_controller(path)


def test_design_command_json(capsys, tmp_path):
    ctl = tmp_path / "pid.yaml"
    ctl.write_text(yaml.safe_dump(PID))
    assert main(["design", str(ctl), "--plant", "analytic", "--json",
                 "--out", str(tmp_path / "out")]) == 0
    rep = json.loads(capsys.readouterr().out)
    loops = rep["plants"]["analytic"]["loops"]
    assert set(loops) == {"pitch", "yaw", "roll"}
    for key in ("pm_deg", "gm_db", "dm_ms", "wc_rad_s", "L"):
        assert key in loops["pitch"]
    assert rep["controller"]["rate_hz"] == pytest.approx(50.0)
    assert (tmp_path / "out" / "design.json").is_file()
    assert (tmp_path / "out" / "bode_analytic.png").is_file()


def test_design_command_missing_file_is_a_user_error(tmp_path, capsys):
    assert main(["design", str(tmp_path / "none.yaml"), "--plant", "analytic"]) == 2
    assert "no such controller file" in capsys.readouterr().err


def test_a_state_space_file_reads_each_signal_once_and_bounds_its_entries(tmp_path):
    doc = {"type": "state_space", "rate": {"value": 100, "unit": "Hz"},
           "state_space": {"A": [[0.5]], "B": [[1.0, 0.0]], "C": [[1.0]], "D": [[-1.0, -0.1]],
                           "inputs": ["e_theta", "thetadot"], "outputs": ["U_theta"],
                           "integrators": [0]}}
    path = tmp_path / "ss.yaml"
    path.write_text(yaml.safe_dump(doc))
    ctl = load_controller(path)
    assert ctl.law.integrators == (0,)
    # a unit reference step through e_theta: D's first column, and nothing else
    assert ctl.law.D[0, 6] == -1.0 and ctl.law.D[0, 4] == -0.1
    for key, value, fragment in (("inputs", ["e_theta", "e_theta"], "again"),
                                 ("integrators", [0, 0], "again"),
                                 ("D", [[-1.0, -1e7]], "'state_space.D[0][1]' is -10000000.0"),
                                 ("A", [[float("nan")]], "'state_space.A[0][0]' is nan")):
        path.write_text(yaml.safe_dump({**doc, "state_space": {**doc["state_space"],
                                                               key: value}}))
        with pytest.raises(ControllerError, match=re.escape(fragment)):
            load_controller(path)
