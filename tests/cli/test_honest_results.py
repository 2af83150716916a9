"""Results that cannot mislead: a linear run that diverges says so (exit 1, the time and
the axis), the ideal rig and the linear model note or refuse fin commands the rig would
clip, and `design` of an unstable loop says so first and shows no margins."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
import yaml

from finrocket_sim.cli import main
from finrocket_sim.runs.runner import TILT_BOUND_DEG
from tests.cli.messages import one_message

# each case within the time and memory every bad input or fault may take
pytestmark = pytest.mark.usefixtures("within_trust_bounds")

#: positive feedback in pitch (the shipped PID's gains have the other sign) and no fin
#: limit: the linear model, which has no stops, grows without end
UNSTABLE_PID = {"type": "pid", "rate": {"value": 100, "unit": "Hz"}, "delay_samples": 1,
                "pid": {"pitch": {"kp": {"value": 3.0, "unit": "-"},
                                  "ki": {"value": 0.0, "unit": "1/s"},
                                  "kd": {"value": 0.0, "unit": "s"},
                                  "derivative_filter": {"value": 20, "unit": "ms"}}}}


def write(path: Path, doc: dict) -> Path:
    path.write_text(yaml.safe_dump(doc))
    return path


def open_loop(tmp_path: Path, fin_deg: float, config: str = "ideal") -> Path:
    return write(tmp_path / "s.yaml", {
        "name": "s", "preset": "paper", "config": config,
        "duration": {"value": 1, "unit": "s"}, "sample_rate": {"value": 100, "unit": "Hz"},
        "inputs": [{"channel": "pitch", "signal": "step",
                    "amplitude": {"value": fin_deg, "unit": "deg"}}]})


def one_line(capsys, code: int, expected: int) -> str:
    return one_message(capsys.readouterr().err, code, expected)


def test_a_linear_run_that_diverges_says_when_and_where(tmp_path, capsys):
    ctl = write(tmp_path / "pid_unstable.yaml", UNSTABLE_PID)
    scen = write(tmp_path / "s.yaml", {
        "name": "unstable", "preset": "paper", "config": "ideal",
        "duration": {"value": 5, "unit": "s"}, "sample_rate": {"value": 100, "unit": "Hz"},
        "controller": str(ctl),
        "references": [{"track": "pitch", "signal": "step",
                        "amplitude": {"value": 10, "unit": "deg"},
                        "start": {"value": 0.5, "unit": "s"}}]})
    out = tmp_path / "o"
    code = main(["run", str(scen), "--backend", "linear", "--no-plots", "--out", str(out)])
    line = one_line(capsys, code, 1)
    m = re.search(r"theta_deg reached (\S+) at t = (\S+) s", line)
    assert m is not None, line
    value, t = float(m.group(1)), float(m.group(2))
    assert abs(value) > TILT_BOUND_DEG and 0.5 < t < 5.0  # after the step, before the end
    assert not out.exists()  # a diverged run writes no output as if it were one


def test_a_fin_command_past_90_deg_is_refused_on_every_configuration(tmp_path, capsys):
    for config in ("ideal", "rig"):
        code = main(["run", str(open_loop(tmp_path, 10_000, config)), "--no-plots",
                     "--out", str(tmp_path / "o")])
        line = one_line(capsys, code, 2)
        assert "'inputs'" in line and "10000 deg" in line and "+-90 deg" in line


def test_commands_beyond_the_servo_range_are_noted_where_they_are_flown(tmp_path, capsys):
    out = tmp_path / "o"
    assert main(["run", str(open_loop(tmp_path, 40)), "--no-plots", "--out", str(out)]) == 0
    notes = json.loads((out / "summary.json").read_text())
    text = json.dumps(notes)
    # the servo's range in the paper preset is 35 deg: both models flew 40 deg as given
    assert "the linear model flew them as given" in text
    assert "the ideal rig flew them as given" in text


def test_an_initial_pitch_at_the_euler_singularity_is_refused(tmp_path, capsys):
    doc = yaml.safe_load(open_loop(tmp_path, 5).read_text())
    doc["initial_state"] = {"euler": {"value": [0, 90, 0], "unit": "deg"}}
    code = main(["run", str(write(tmp_path / "s.yaml", doc)), "--no-plots",
                 "--out", str(tmp_path / "o")])
    assert "initial_state.euler" in one_line(capsys, code, 2)


def test_design_of_an_unstable_loop_says_so_first_and_shows_no_margins(tmp_path, capsys):
    ctl = write(tmp_path / "pid_unstable.yaml", UNSTABLE_PID)
    assert main(["design", str(ctl), "--plant", "analytic"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[1].strip().startswith("UNSTABLE on the analytic plant")
    # the largest pole it names is outside the unit circle
    assert float(re.search(r"magnitude (\S+) > 1", lines[1]).group(1)) > 1
    table = "\n".join(lines[2:])
    assert "- (closed loop unstable)" in table
    assert not re.search(r"analytic\s+pitch\s+-?\d", table)  # no per-loop figures
    numbers = re.findall(r"[-+]?\d[\d.eE+-]*", table)
    assert numbers and all(len(n) < 20 for n in numbers)  # no 200-digit numbers

