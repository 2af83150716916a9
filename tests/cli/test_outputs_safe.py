"""Outputs stay safe when the disk fills, when two commands write the same folder, when a
path names a device, and after a hard kill; MuJoCo's settings and log never get in the
user's way. Each case goes through the command line: one stderr line, its exit code, no
traceback, and nothing the user had is lost.
"""

from __future__ import annotations

import errno
import os
import resource
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from finrocket_sim.cli import main
from finrocket_sim.core.errors import describe_os_error
from finrocket_sim.core.outputs import OutputFolder, staging_file, writer_lock
from tests.cli.messages import one_message

# each case within the time and memory every bad input or fault may take
pytestmark = pytest.mark.usefixtures("within_trust_bounds")

REPO = Path(__file__).resolve().parents[2]
LQR_STEP = REPO / "scenarios" / "lqr_pitch_step.yaml"
SWEEP = REPO / "sweeps" / "lqr_pitch_robustness.yaml"


def run_cli(*args, cwd, env=None, preexec_fn=None, timeout=120):
    env = {**os.environ, "PYTHONPATH": str(REPO), **(env or {})}
    return subprocess.run([sys.executable, "-m", "finrocket_sim", *map(str, args)],
                          capture_output=True, text=True, timeout=timeout, cwd=cwd, env=env,
                          preexec_fn=preexec_fn)


def one_line(r, code: int) -> str:
    return one_message(r.stderr, r.returncode, code)


def dead_pid() -> int:
    """The PID of a process that has ended (reaped, so no process has it for now)."""
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


def short_scenario(tmp_path: Path, seconds: float) -> Path:
    text = LQR_STEP.read_text().replace("{value: 5, unit: s}", f"{{value: {seconds}, unit: s}}")
    text = text.replace("../controllers/", f"{REPO}/controllers/")
    path = tmp_path / "short.yaml"
    path.write_text(text)
    return path


# -- MUJOCO_GL ---------------------------------------------------------------------------

def test_an_unusable_mujoco_gl_stops_only_a_command_that_renders(tmp_path):
    bad = {"MUJOCO_GL": "bogus"}  # import mujoco itself raises on this value
    ok = run_cli("model", "--out", tmp_path / "rig.xml", cwd=tmp_path, env=bad)
    assert ok.returncode == 0 and "Traceback" not in ok.stderr, ok.stderr
    assert (tmp_path / "rig.xml").is_file()
    r = run_cli("run", LQR_STEP, "--backend", "nonlinear", "--video", tmp_path / "v.mp4",
                "--out", tmp_path / "o", cwd=tmp_path, env=bad)
    assert "MUJOCO_GL='bogus'" in one_line(r, 3)
    assert not (tmp_path / "o").exists()  # refused before any work


# -- one writer per output folder --------------------------------------------------------

def test_a_second_writer_of_one_output_folder_is_refused(tmp_path, capsys):
    out = tmp_path / "o"
    with writer_lock(out, "run"):  # another command is writing there now
        code = main(["run", str(LQR_STEP), "--backend", "linear", "--no-plots",
                     "--out", str(out)])
        err = capsys.readouterr().err
        assert code == 2 and "is being written by another finrocket-sim command" in err
        code = main(["sweep", str(SWEEP), "--runs", "2", "--no-plots", "--out", str(out)])
        assert code == 2 and "is being written by another" in capsys.readouterr().err
    assert not out.exists()
    with writer_lock(out, "run"):  # once the first writer is done, the folder is free
        pass


def test_the_lock_is_released_when_a_command_fails(tmp_path):
    out = OutputFolder(tmp_path / "o", "run")
    with pytest.raises(RuntimeError), out:
        raise RuntimeError("the command failed")
    with writer_lock(tmp_path / "o", "run"):  # free: taken at once
        pass
    assert sorted(p.name for p in tmp_path.iterdir()) == []  # no lock file left behind


def test_a_sweep_keeps_to_its_own_folders(tmp_path, capsys):
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("the user's own file")
    code = main(["sweep", str(SWEEP), "--runs", "2", "--no-plots", "--out", str(mine)])
    assert code == 2 and "no finrocket-sim sweep wrote" in capsys.readouterr().err
    assert sorted(p.name for p in mine.iterdir()) == ["notes.txt"]
    run_out = tmp_path / "run_out"
    assert main(["run", str(LQR_STEP), "--backend", "linear", "--no-plots",
                 "--out", str(run_out)]) == 0
    before = {p.name: p.read_bytes() for p in run_out.iterdir()}
    capsys.readouterr()
    code = main(["sweep", str(SWEEP), "--runs", "2", "--no-plots", "--out", str(run_out)])
    assert code == 2 and "holds the output of `finrocket-sim run`" in capsys.readouterr().err
    assert {p.name: p.read_bytes() for p in run_out.iterdir()} == before


# -- only regular files are replaced -------------------------------------------------------

@pytest.mark.parametrize("command", [
    ("model", "--out", "{fifo}"),
    ("synth-log", str(LQR_STEP), "--out", "{fifo}", "--overwrite"),
    ("rig", "emulate", "--record", "{fifo}"),
    ("run", str(LQR_STEP), "--backend", "nonlinear", "--video", "{fifo}"),
])
def test_a_device_or_fifo_is_never_replaced_by_a_file(tmp_path, capsys, command):
    fifo = tmp_path / "pipe.mp4"
    os.mkfifo(fifo)  # stands for /dev/null and other non-regular files (no root needed)
    code = main([a.format(fifo=fifo) for a in command] + ["--out", str(tmp_path / "o")]
                if command[0] == "run" else [a.format(fifo=fifo) for a in command])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "not a regular file" in err[0], err
    assert fifo.is_fifo()


# -- a killed command's leftovers -----------------------------------------------------------

def test_temporary_files_of_a_killed_command_go_at_the_next_start(tmp_path):
    final = tmp_path / "v.mp4"
    gone = tmp_path / f".v.partial-{dead_pid()}.mp4"
    alive = tmp_path / f".v.partial-{os.getppid()}.mp4"  # a running process: still writing
    gone.write_bytes(b"half a video")
    alive.write_bytes(b"being written")
    tmp = staging_file(final)
    assert not gone.exists() and alive.exists()
    assert tmp.parent == tmp_path and str(os.getpid()) in tmp.name


# -- the engine's log file ---------------------------------------------------------------

def test_the_engines_log_file_stays_out_of_the_working_folder(tmp_path):
    code = ("import mujoco, finrocket_sim.nonlinear.model as m\n"
            "from finrocket_sim.nonlinear.engine_log import engine_log_path\n"
            "mujoco.mj_saveModel(mujoco.MjModel.from_xml_string('<mujoco/>'),"
            " '/nonexistent-folder/x.mjb', None)\n"  # MuJoCo warns: it cannot save there
            "print(engine_log_path())\n")
    r = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True,
                       text=True, timeout=120, env={**os.environ, "PYTHONPATH": str(REPO)})
    assert r.returncode == 0, r.stderr
    assert "Could not save model" in r.stdout + r.stderr  # the console keeps the warning
    assert list(tmp_path.iterdir()) == []
    assert "Could not save model" in Path(r.stdout.strip().splitlines()[-1]).read_text()


# -- errors named for what failed ---------------------------------------------------------

def test_os_errors_name_what_failed():
    full = describe_os_error(OSError(errno.ENOSPC, "No space left on device", "/o/a.csv"))
    assert full.startswith("/o/a.csv: No space left on device") and "free space" in full
    net = describe_os_error(ConnectionRefusedError(errno.ECONNREFUSED, "Connection refused"))
    assert "write" not in net and "Connection refused" in net


@pytest.mark.slow  # a Dask client waits its 10 s connect timeout
def test_an_unreachable_scheduler_is_not_called_a_write_error(tmp_path):
    r = run_cli("sweep", SWEEP, "--runs", "2", "--no-plots", "--scheduler",
                "tcp://127.0.0.1:9", "--out", tmp_path / "o", cwd=tmp_path)
    line = one_line(r, 2)
    assert "cannot write" not in line and "127.0.0.1:9" in line


# -- a full disk while writing a video ---------------------------------------------------

def _file_size_limit(nbytes: int):
    """For a child process: writes past nbytes fail with EFBIG, as on a full disk (the
    signal that would kill the writer is ignored, as a full disk sends none)."""
    def limit():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (nbytes, nbytes))
    return limit


@pytest.mark.slow  # renders and encodes a GIF in software GL (~10 s)
def test_a_full_disk_while_encoding_keeps_the_earlier_video(tmp_path):
    scenario = short_scenario(tmp_path, 3.0)
    video = tmp_path / "v.gif"
    video.write_bytes(b"GIF89a the earlier video")
    # 400 kB: the CSV (~130 kB) and the scene file the renderer saves (~290 kB) fit, a
    # 1024x768 GIF of 3 s does not (~0.7 MB: 278 kB measured at 640x480)
    r = run_cli("run", scenario, "--backend", "nonlinear", "--no-plots", "--video", video,
                "--width", "1024", "--height", "768", "--out", tmp_path / "o", cwd=tmp_path,
                preexec_fn=_file_size_limit(400_000), timeout=300)
    line = one_line(r, 2)
    assert "File too large" in line or "decodes to" in line, line
    assert video.read_bytes() == b"GIF89a the earlier video"
    assert not (tmp_path / "o").exists()  # the run's folder is not swapped in either
    assert sorted(p.name for p in tmp_path.iterdir()) == ["short.yaml", "v.gif"]


# -- a full disk while writing a log or a design -----------------------------------------

def test_a_full_disk_while_writing_a_synthetic_log_keeps_the_earlier_log(tmp_path):
    log = tmp_path / "log.csv"
    log.write_text("the earlier log\n")
    # 20 kB: some rows of the 5 s pitch step's log fit, the whole log (hundreds of kB)
    # does not
    r = run_cli("synth-log", REPO / "scenarios" / "lqr_pitch_step.yaml", "--out", log,
                "--overwrite", cwd=tmp_path, preexec_fn=_file_size_limit(20_000))
    line = one_line(r, 2)
    assert "File too large" in line and "log.csv" in line, line
    assert log.read_text() == "the earlier log\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["log.csv"]  # no part left


def test_a_full_disk_while_writing_a_design_keeps_the_earlier_design(tmp_path):
    ctl = REPO / "controllers" / "lqr.yaml"
    out = tmp_path / "design"
    args = ("design", ctl, "--plant", "analytic", "--out", out)
    assert run_cli(*args, cwd=tmp_path, timeout=300).returncode == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    # 8 kB: design.json fits (~4 kB), its Bode figure does not (~60 kB)
    r = run_cli(*args, cwd=tmp_path, preexec_fn=_file_size_limit(8_000), timeout=300)
    line = one_line(r, 2)
    assert "File too large" in line and str(out) in line, line
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["design"]  # no staging left
