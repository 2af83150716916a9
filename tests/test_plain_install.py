"""A plain (not editable) install runs every command from an empty folder: a fresh virtual
environment, `pip install .` of the checkout (its dependencies as the package declares them,
from the package index), and the installed command run from an empty folder, so the
models, scenarios, sweeps, controllers and baselines it uses are the copies the build
shipped into it, and a dependency the package forgot to declare fails here."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> Path:
    """The fresh environment's python, with finrocket-sim installed into it."""
    venv = tmp_path_factory.mktemp("fresh") / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True, timeout=300)
    python = venv / "bin" / "python"
    r = subprocess.run([str(python), "-m", "pip", "install", "-q", str(REPO)],
                       capture_output=True, text=True, timeout=1500)
    assert r.returncode == 0, r.stderr[-3000:]
    return python


def _site(python: Path) -> Path:
    out = subprocess.run([str(python), "-c", "import finrocket_sim, pathlib; "
                          "print(pathlib.Path(finrocket_sim.__file__).parent)"],
                         capture_output=True, text=True, cwd="/", check=True)
    return Path(out.stdout.strip())


def _cli(installed: Path, cwd: Path, *args, timeout=600):
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    # the console script the install made, as a user types it
    return subprocess.run([str(installed.parent / "finrocket-sim"), *map(str, args)],
                          capture_output=True, text=True, cwd=cwd, env=env, timeout=timeout)


@pytest.mark.slow  # installs the dependencies, builds the C plugins, runs seven commands
def test_a_plain_install_runs_every_command_from_an_empty_folder(installed, tmp_path):
    package = _site(installed)
    assert not package.is_relative_to(REPO), package  # the installed copy, not the checkout
    shipped = package / "shipped"
    assert (shipped / "models" / "rocket_gimbal.xml").is_file()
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
    # it wrote only under the empty folder it ran in
    run = tmp_path / "out" / "run" / "lqr_pitch_step"
    assert (run / "summary.json").is_file()
    assert "finrocketPage" in (run / "report.html").read_text()  # the page's script shipped
