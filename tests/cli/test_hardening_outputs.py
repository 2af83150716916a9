"""Outputs that are never stale, mixed or half-written (finrocket_sim.core.outputs and the
commands that use it), and names from files that never become paths."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from finrocket_sim.core.errors import UserError
from finrocket_sim.core.outputs import (
    MANIFEST,
    OutputFolder,
    check_input,
    default_out,
    read_manifest,
    safe_name,
)

REPO = Path(__file__).resolve().parents[2]
SCENARIO = REPO / "scenarios" / "paper_pitch_step.yaml"


def run_cli(*args, cwd, timeout=300):
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    return subprocess.run([sys.executable, "-m", "finrocket_sim", *map(str, args)],
                          capture_output=True, text=True, timeout=timeout, cwd=cwd, env=env)


def snapshot(folder: Path) -> dict[str, bytes]:
    return {p.relative_to(folder).as_posix(): p.read_bytes()
            for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.mark.parametrize("text", ["../../etc/passwd", "/abs/path", "a/../b", "..", ".",
                                  "", "C:\\temp\\x", "name with spaces", "tab\tnew\nline",
                                  "~/home", "$(rm -rf)", "é" * 300, ".hidden"])
def test_a_safe_name_is_one_plain_path_component(text):
    name = safe_name(text)
    assert name and len(name) <= 80
    assert "/" not in name and "\\" not in name and not name.startswith(".")
    assert Path(name).name == name and name not in (".", "..")
    assert (Path("out") / name).resolve().parent == Path("out").resolve()


def test_a_plain_name_is_kept():
    assert safe_name("paper_pitch_step") == "paper_pitch_step"
    assert default_out("run", "paper_pitch_step") == Path("out/run/paper_pitch_step")


def test_a_scenario_name_cannot_place_output_outside_out(tmp_path):
    text = SCENARIO.read_text().replace("name: paper_pitch_step", "name: ../../escaped")
    scen = tmp_path / "s.yaml"
    scen.write_text(text)
    work = tmp_path / "work"
    work.mkdir()
    r = run_cli("run", scen, "--backend", "linear", "--no-plots", cwd=work)
    assert r.returncode == 0, r.stderr
    outside = [p for p in tmp_path.rglob("*.csv") if not p.is_relative_to(work / "out")]
    assert outside == []
    (folder,) = (work / "out" / "run").iterdir()
    assert folder.name == "_escaped" and (folder / "linear.csv").is_file()


# -- the output folder -------------------------------------------------------------------


class _Any:
    def __eq__(self, other):
        return True


ANY = _Any()  # a file whose bytes do not matter here (the manifest's time stamp)


def _write(folder: OutputFolder, files: dict[str, str]) -> None:
    for name, text in files.items():
        folder.file(name).write_text(text)


def test_a_commit_replaces_the_previous_output_as_a_whole(tmp_path):
    final = tmp_path / "o"
    with OutputFolder(final, "run") as f:
        _write(f, {"a.csv": "1", "old.png": "x"})
    with OutputFolder(final, "run", inputs=[SCENARIO]) as f:
        _write(f, {"a.csv": "2"})
        assert snapshot(final) == {"a.csv": b"1", "old.png": b"x", MANIFEST: ANY}
    assert set(snapshot(final)) == {"a.csv", MANIFEST}  # no stale file from the first run
    man = read_manifest(final)
    assert man["complete"] is True and man["command"] == "run"
    assert [e["name"] for e in man["files"]] == ["a.csv"]
    assert man["inputs"][0]["path"] == str(SCENARIO) and len(man["inputs"][0]["sha256"]) == 64
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o"]  # no staging left


@pytest.mark.parametrize("exc", [KeyboardInterrupt, RuntimeError])
def test_an_interrupted_command_keeps_the_previous_output(tmp_path, exc):
    final = tmp_path / "o"
    with OutputFolder(final, "run") as f:
        _write(f, {"a.csv": "good"})
    before = snapshot(final)
    with pytest.raises(exc):
        with OutputFolder(final, "run") as f:
            _write(f, {"a.csv": "half"})
            raise exc
    assert snapshot(final) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o"]


def test_a_folder_of_other_files_or_another_command_is_refused(tmp_path):
    mine = tmp_path / "data"
    mine.mkdir()
    (mine / "notes.txt").write_text("keep")
    with pytest.raises(UserError, match="no finrocket-sim command wrote"):
        OutputFolder(mine, "run")
    with OutputFolder(tmp_path / "r", "run") as f:
        _write(f, {"a.csv": "1"})
    with pytest.raises(UserError, match="holds the output of `finrocket-sim run`"):
        OutputFolder(tmp_path / "r", "compare")
    assert (mine / "notes.txt").read_text() == "keep"


def test_a_swap_cut_short_by_a_hard_kill_is_put_back(tmp_path):
    # a kill between the two renames of a commit leaves the old output aside: the next
    # command puts it back before it starts
    final = tmp_path / "o"
    with OutputFolder(final, "run") as f:
        _write(f, {"a.csv": "good"})
    before = snapshot(final)
    dead = 2**22 + 12345  # above the usual pid_max: no such process
    final.rename(tmp_path / f".o.old-{dead}")
    (tmp_path / f".o.partial-{dead}").mkdir()
    f = OutputFolder(final, "run")
    f.open()
    assert snapshot(final) == before
    f.discard()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o"]


def test_compare_refuses_an_input_its_manifest_calls_incomplete(tmp_path):
    f = OutputFolder(tmp_path / "o", "run")
    f.open()
    f.file("linear.csv").write_text("t_s,theta_deg\n0,0\n0.1,1\n")
    with pytest.raises(UserError, match="incomplete"):
        check_input(f.file("linear.csv"))  # what a hard kill leaves: a staging folder
    r = run_cli("compare", f.file("linear.csv"), "--reference", f.file("linear.csv"),
                cwd=tmp_path)
    assert r.returncode == 2 and "incomplete" in r.stderr and "Traceback" not in r.stderr
    f.discard()


def test_a_changed_input_is_warned_about(tmp_path):
    with OutputFolder(tmp_path / "o", "run") as f:
        _write(f, {"linear.csv": "t_s\n0\n"})
    assert check_input(tmp_path / "o" / "linear.csv") == []
    (tmp_path / "o" / "linear.csv").write_text("t_s\n1\n")
    (warning,) = check_input(tmp_path / "o" / "linear.csv")
    assert "changed since" in warning


# -- the commands ------------------------------------------------------------------------


def test_sigterm_during_a_run_keeps_the_previous_output_and_leaves_no_partial(tmp_path):
    out = tmp_path / "o"
    r = run_cli("run", SCENARIO, "--backend", "linear", "--no-plots", "--out", out,
                cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    before = snapshot(out)
    proc = subprocess.Popen([sys.executable, "-m", "finrocket_sim", "run", str(SCENARIO),
                             "--out", str(out)], cwd=tmp_path, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True,
                            env={**os.environ, "PYTHONPATH": str(REPO)})
    try:
        end = time.monotonic() + 120
        while time.monotonic() < end and proc.poll() is None:
            if any(p.name.startswith(".o.partial-") for p in tmp_path.iterdir()):
                break
            time.sleep(0.02)
        assert proc.poll() is None, proc.communicate()
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=30)
    assert proc.returncode == 143, err
    assert "Traceback" not in err and err.strip().splitlines()[-1].endswith("terminated")
    assert snapshot(out) == before  # the good earlier output, byte for byte
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o"]  # no staging folder left


def test_every_default_output_goes_to_out_command_name(tmp_path):
    r = run_cli("run", SCENARIO, "--backend", "linear", "--no-plots", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    r = run_cli("run", SCENARIO, "--backend", "linear", "--no-plots", "--config", "ideal",
                "--out", "out/run/ideal", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    r = run_cli("compare", "ideal=out/run/ideal/linear.csv",
                "out/run/paper_pitch_step/linear.csv", "--reference", "linear",
                "--no-plots", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    folders = sorted(p.relative_to(tmp_path / "out").as_posix()
                     for p in (tmp_path / "out").glob("*/*"))
    assert folders == ["compare/linear", "run/ideal", "run/paper_pitch_step"]
    for folder in folders:
        man = json.loads((tmp_path / "out" / folder / MANIFEST).read_text())
        assert man["complete"] and man["command"] == folder.split("/")[0]
