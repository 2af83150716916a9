"""Any bytes in, a clear exit out: every sub-command given bad or odd input exits with its
code and one line on stderr, never a traceback, and touches nothing before it checked.

The table of docs/reliability.md names the test of each input class; a case here is one
bad input a new user could type.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from finrocket_sim.cli import entry

REPO = Path(__file__).resolve().parents[2]
SCENARIO = REPO / "scenarios" / "paper_pitch_step.yaml"


def run_cli(*args, cwd=None, timeout=180):
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    return subprocess.run([sys.executable, "-m", "finrocket_sim", *map(str, args)],
                          capture_output=True, text=True, timeout=timeout, cwd=cwd, env=env)


def one_error_line(r, code=2) -> str:
    """The single stderr line of a refused command (asserting code, no traceback)."""
    assert r.returncode == code, (r.returncode, r.stderr)
    assert "Traceback" not in r.stderr, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    return lines[0]


def _sub_commands() -> list[list[str]]:
    parser = entry.build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    rig = sub.choices["rig"]
    verbs = next(a for a in rig._actions if a.dest == "rig_command")
    return [[n] for n in sub.choices if n != "rig"] + [["rig", v] for v in verbs.choices]


@pytest.mark.parametrize("words", _sub_commands(), ids=" ".join)
def test_every_sub_command_refuses_an_unknown_option_in_one_line(words):
    line = one_error_line(run_cli(*words, "--no-such-option", "x"))
    # a missing required argument is reported first where there is one
    assert "--no-such-option" in line or "arguments are required" in line, line
    assert f"see finrocket-sim {' '.join(words)} --help" in line  # where to look next


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("inputs")
    f = {"dir": d / "adir", "empty": d / "empty.yaml", "binary": d / "bin.yaml",
         "ragged": d / "ragged.csv", "text": d / "notes.csv", "header_log": d / "h.csv"}
    f["dir"].mkdir()
    f["empty"].write_text("")
    f["binary"].write_bytes(bytes(range(256)) * 4)
    f["ragged"].write_text("t_s,theta_deg\n0,1\n0.1,2,3\n")
    f["text"].write_text("t_s,theta_deg\n0,abc\n")
    f["header_log"].write_text("# format: finrocket-rig-log 1\n# rig_id: x\n"
                               "# air_speed_m_s: 13\n# sample_rate_hz: 200\n"
                               "# software_version: t\n# synthetic: false\n"
                               "# units: t_s=s, delta1_cmd_deg=deg, delta2_cmd_deg=deg, "
                               "delta3_cmd_deg=deg, delta4_cmd_deg=deg, phi_deg=deg, "
                               "theta_deg=deg, psi_deg=deg, p_deg_s=deg/s, q_deg_s=deg/s, "
                               "r_deg_s=deg/s\n"
                               "t_s,delta1_cmd_deg,delta2_cmd_deg,delta3_cmd_deg,"
                               "delta4_cmd_deg,phi_deg,theta_deg,psi_deg,p_deg_s,q_deg_s,"
                               "r_deg_s\n")
    f["file"] = d / "plain.txt"
    f["file"].write_text("keep me\n")
    return f


# (arguments, a fragment the one line must hold); {name} is a path from `files`
CASES = [
    (("bench", "--nstep", "0"), "from 1 to"),
    (("bench", "--nsim", "-3"), "from 1 to"),
    (("bench", "--nthread", "many"), "--nthread"),
    (("linearize", "--eps", "0"), "--eps: must be a number from 1e-10 to 0.01"),
    (("linearize", "--eps", "nan"), "--eps"),
    (("linearize", "--dt", "-1"), "--dt: must be a number > 0"),
    (("compare", "--bode", "--air-speed", "-1", "{file}", "--reference", "{file}"),
     "--air-speed: must be a number > 0 and <= 100 m/s"),
    (("compare", "{dir}", "--reference", "{dir}"), "is a directory"),
    (("compare", "{ragged}", "--reference", "{ragged}"), "line 3: 3 values"),
    (("compare", "{text}", "--reference", "{text}"), "'abc' is not a number"),
    (("run", SCENARIO, "--fps", "0"), "--fps"),
    (("run", SCENARIO, "--width", "99999"), "from 16 to 4096"),
    (("run", "{dir}"), "is a directory"),
    (("run", "{empty}"), "empty"),
    (("run", "{binary}"), "{binary}"),
    (("run", SCENARIO, "--out", "{file}"), "existing file"),
    (("run", SCENARIO, "--video", "{dir}"), "is a directory"),
    (("run", SCENARIO, "--video", "/proc/finrocket/v.mp4"), "--video"),
    (("analyze", "--out", "{file}"), "existing file"),
    (("synth-log", SCENARIO, "--out", "{dir}"), "is a directory"),
    (("synth-log", SCENARIO, "--out", "{file}"), "exists; pass --overwrite"),
    (("synth-log", SCENARIO, "--out", "x.csv", "--seed", "-1"), "--seed"),
    (("envelope", "--jobs", "0"), "--jobs"),
    (("params", "--preset", "{dir}"), "{dir}"),
    (("rig", "emulate", "--link", "udp", "--port", "99999"), "from 0 to 65535"),
    (("rig", "emulate", "--drop", "2"), "--drop 2: must be a number from 0 to 1"),
    (("rig", "emulate", "--rate", "0"), "--rate"),
    (("rig", "drive", "paper:pitch", "--device", "/dev/null"), "not a serial port"),
    (("rig", "drive", "paper:pitch", "--device", "{dir}"), "is a directory"),
    (("rig", "drive", "paper:pitch", "--device", "{file}"), "regular file"),
    (("rig", "drive", "paper:pitch", "--device", "udp://127.0.0.1:0"), "1 to 65535"),
    (("rig", "drive", "paper:pitch", "--device", "udp://127.0.0.1:9", "--rate", "1"),
     "from 16 to 2000 Hz"),
    (("rig", "drive", "paper:pitch", "--device", "udp://127.0.0.1:9", "--log",
      "/proc/finrocket/x.csv"), "--log"),
    (("rig", "drive", "paper:pitch", "--device", "udp://127.0.0.1:9", "--log", "{dir}"),
     "is a directory"),
    (("rig", "replay", "{dir}"), "is a directory"),
    (("rig", "replay", "{header_log}"), "0 data row(s)"),
    (("rig", "replay", "{empty}"), "first line"),
]


@pytest.mark.parametrize("args, fragment", CASES, ids=lambda v: " ".join(map(str, v))
                         if isinstance(v, tuple) else "")
def test_bad_input_is_one_line_exit_2(args, fragment, files, tmp_path):
    args = [str(a).format(**files) for a in args]
    line = one_error_line(run_cli(*args, cwd=tmp_path))
    assert fragment.format(**files) in line, line
    assert "np.float64" not in line and "usecols" not in line
    assert files["file"].read_text() == "keep me\n"  # nothing already there is touched
    assert not (tmp_path / "out").exists()  # and nothing written


def test_a_suggested_value_is_accepted(tmp_path):
    # the range a message states is the range the check takes: its ends pass
    line = one_error_line(run_cli("rig", "emulate", "--link", "udp", "--port", "70000"))
    assert "from 0 to 65535" in line
    from finrocket_sim.cli.common import in_range

    port = in_range(0, 65535, integer=True)
    assert port("0") == 0 and port("65535") == 65535
    eps = in_range(1e-10, 1e-2)
    assert eps("1e-10") == 1e-10 and eps("0.01") == 0.01


# runs the command line as `python -m finrocket_sim` does, then prints the loaded modules
WRAPPER = """
import json, runpy, sys
sys.argv = ["finrocket-sim", *sys.argv[1:]]
try:
    runpy.run_module("finrocket_sim", run_name="__main__", alter_sys=True)
except SystemExit as exc:
    code = exc.code
print("MODULES " + json.dumps(sorted(sys.modules)), file=sys.stderr)
sys.exit(code)
"""


def _refused_before_work(*args, cwd):
    r = subprocess.run([sys.executable, "-c", WRAPPER, *map(str, args)], capture_output=True,
                       text=True, timeout=120, cwd=cwd, env={**os.environ,
                                                              "PYTHONPATH": str(REPO)})
    *err, modules = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(err) == 1 and "Traceback" not in r.stderr, r.stderr
    loaded = {m.split(".")[0] for m in json.loads(modules.removeprefix("MODULES "))}
    return err[0], loaded


@pytest.mark.parametrize("args", [
    ("run", SCENARIO, "--video", "/proc/finrocket/v.mp4"),
    ("rig", "drive", SCENARIO, "--device", "/dev/null"),
    ("rig", "drive", SCENARIO, "--device", "udp://127.0.0.1:9", "--log", "/proc/f/x.csv"),
], ids=["video", "device", "log"])
def test_output_places_and_devices_are_checked_before_any_work(args, tmp_path):
    # refused before the scenario, the models or the engine load: no simulation ran and no
    # byte went to a rig (the link modules are not even imported)
    _, loaded = _refused_before_work(*args, cwd=tmp_path)
    assert not loaded & {"mujoco", "scipy", "serial"}, sorted(loaded & {"mujoco", "scipy"})


def test_the_check_can_fail(tmp_path):
    # the module check above sees the engine when a command does load it
    r = subprocess.run([sys.executable, "-c", WRAPPER, "linearize", "--json"],
                       capture_output=True, text=True, timeout=300, cwd=tmp_path,
                       env={**os.environ, "PYTHONPATH": str(REPO)})
    assert r.returncode == 0 and '"mujoco"' in r.stderr
