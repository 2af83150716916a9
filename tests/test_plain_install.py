"""A plain (not editable) install runs every command from an empty folder: the package is
built and installed into a folder of its own, and run without the checkout on the path, so
the models, scenarios, sweeps, controllers and baselines it uses are the copies the build
shipped into it."""

from __future__ import annotations

import os
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> Path:
    target = tmp_path_factory.mktemp("site")
    # the dependencies are this environment's; only the package itself is built and installed
    r = subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps",
                        "--no-build-isolation", "--target", str(target), str(REPO)],
                       capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stderr[-3000:]
    assert (target / "finrocket_sim" / "shipped" / "models" / "rocket_gimbal.xml").is_file()
    return target


def _cli(installed: Path, cwd: Path, *args, timeout=600):
    # -S: no site hooks, so the checkout's editable install cannot stand in for the copy
    path = os.pathsep.join([str(installed), sysconfig.get_paths()["purelib"],
                            sysconfig.get_paths()["platlib"]])
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"} | {"PYTHONPATH": path}
    return subprocess.run([sys.executable, "-S", "-m", "finrocket_sim", *map(str, args)],
                          capture_output=True, text=True, cwd=cwd, env=env, timeout=timeout)


@pytest.mark.slow  # builds the package (the C plugins) and runs seven commands (~2 min)
def test_a_plain_install_runs_every_command_from_an_empty_folder(installed, tmp_path):
    shipped = installed / "finrocket_sim" / "shipped"
    commands = [
        ("run", "lqr_pitch_step", "--no-plots"),
        ("design", shipped / "controllers" / "lqr.yaml", "--plant", "analytic"),
        ("env", "pitch_track", "--policy", "lqr", "--episodes", "1"),
        ("sweep", "lqr_pitch_robustness", "--runs", "4", "--no-plots"),
        ("synth-log", "lqr_pitch_step", "--out", "log.csv"),
        ("identify", "log.csv", "--params", "fins.lift_slope", "--no-plots"),
        ("regress", "--only", "lqr_pitch_step", "--baselines", shipped / "baselines"),
    ]
    for args in commands:
        r = _cli(installed, tmp_path, *args)
        assert r.returncode == 0 and "Traceback" not in r.stderr, (args, r.stderr[-2000:])
    # it ran the installed copy, from the empty folder, and wrote only under it
    probe = subprocess.run([sys.executable, "-S", "-c",
                            "import finrocket_sim, sys; print(finrocket_sim.__file__)"],
                           capture_output=True, text=True, cwd=tmp_path,
                           env={"PYTHONPATH": os.pathsep.join(
                               [str(installed), sysconfig.get_paths()["purelib"]])})
    assert probe.stdout.strip().startswith(str(installed)), probe.stdout
    assert (tmp_path / "out" / "run" / "lqr_pitch_step" / "summary.json").is_file()
