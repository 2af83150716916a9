"""Long commands say they are alive and how long is left, also when piped; and what a
command prints is what its files hold, under the same names (design and compare:
test_cli_figures.py)."""

from __future__ import annotations

import io
import json
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest

from finrocket_sim.cli import main
from finrocket_sim.cli.progress import Progress, duration_text
from tests.cli.messages import PROGRESS_LINE

REPO = Path(__file__).resolve().parents[2]


class _Clock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


def test_piped_progress_is_plain_lines_at_most_every_few_seconds(monkeypatch):
    clock = _Clock()
    monkeypatch.setattr(time, "monotonic", clock)
    out = io.StringIO()  # not a terminal
    p = Progress("sweep", unit="runs", stream=out, every_s=5.0, first_s=1.0)
    for k in range(1, 101):  # 100 runs, one every 0.2 s: 20 s in all
        clock.t = 0.2 * k
        p.count(k, 100)
    lines = out.getvalue().splitlines()
    # the first line once 1 s has passed, then one per 5 s, and the last: 1, 6, 11, 16, 20 s
    assert len(lines) == 5 and all(PROGRESS_LINE.match(x) for x in lines), lines
    assert "\r" not in out.getvalue()
    assert lines[0].startswith("sweep:   5 %  5/100 runs, about 19 s left")
    assert lines[-1].startswith("sweep: 100 %  100/100 runs, done")


def test_quick_work_prints_no_progress(monkeypatch):
    clock = _Clock()
    monkeypatch.setattr(time, "monotonic", clock)
    out = io.StringIO()
    p = Progress("run linear", stream=out)
    for f in (0.25, 0.5, 1.0):
        clock.t += 0.1
        p(f)
    assert out.getvalue() == ""


def test_durations_read_as_a_person_reads_them():
    assert [duration_text(s) for s in (12.4, 200, 7200)] == ["12 s", "3.3 min", "2.0 h"]


def _first_progress_line(args, deadline_s: float = 10.0,
                         pattern: re.Pattern = PROGRESS_LINE) -> tuple[str | None, float]:
    """Start a command with stderr piped; its first progress line (or first line matching
    ``pattern``) and when it came."""
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    t0 = time.monotonic()
    proc = subprocess.Popen([sys.executable, "-m", "finrocket_sim", *map(str, args)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            cwd=REPO, env=env)
    try:
        for line in proc.stderr:
            if pattern.match(line):
                return line.strip(), time.monotonic() - t0
            if time.monotonic() - t0 > deadline_s:
                break
        return None, time.monotonic() - t0
    finally:
        proc.kill()
        proc.wait()


@pytest.mark.slow  # each command runs until its first progress line (up to 10 s each)
@pytest.mark.parametrize("args", [
    ("run", "scenarios/paper_roll_step.yaml", "--no-plots"),
    ("sweep", "sweeps/lqr_pitch_robustness.yaml", "--runs", "256", "--no-plots"),
    ("envelope",),
    ("regress",),
    ("env", "pitch_track", "--policy", "lqr", "--episodes", "40"),
], ids=lambda a: a[0])
def test_a_long_command_piped_shows_progress_within_10_s(tmp_path, args):
    out = ("--out", tmp_path / "o") if args[0] in ("run", "sweep", "envelope") else ()
    line, seconds = _first_progress_line((*args, *out))
    assert line is not None and seconds < 10.0, (line, seconds)


@pytest.mark.parametrize(("args", "first"), [
    (("design", "lqr", "--plant", "analytic"), "design:   0 %  0/3 loops, starting"),
    (("compare", "--paper", "--no-plots"), "compare --paper:   0 %  0/12 runs, starting"),
    (("analyze",), "analyze:   0 %  0/6 analyses and figures, starting"),
], ids=["design", "compare-paper", "analyze"])
def test_design_compare_paper_and_analyze_piped_count_their_work_from_the_start(tmp_path,
                                                                                args, first):
    # seconds to tens of seconds of work: the count of none done comes at once, before it
    line, seconds = _first_progress_line((*args, "--out", tmp_path / "o"))
    assert line is not None and line.startswith(first) and seconds < 10.0, (line, seconds)


def test_analyze_counts_its_analyses_and_figures_to_the_end(tmp_path, capsys):
    assert main(["analyze", "--out", str(tmp_path / "o")]) == 0
    lines = [ln for ln in capsys.readouterr().err.splitlines() if PROGRESS_LINE.match(ln)]
    assert lines[-1].startswith("analyze: 100 %  6/6 analyses and figures, done"), lines


@pytest.mark.slow  # runs until its first line (its first fit's evaluation takes ~30 s)
def test_identify_paper_piped_names_its_stages(tmp_path):
    from finrocket_sim.ident.consistency import STAGES

    stage = re.compile(rf"^identify --paper: stage 1 of {len(STAGES)}: {STAGES[0]} ")
    line, seconds = _first_progress_line(("identify", "--paper", "--out", tmp_path / "o"),
                                         pattern=stage)
    assert line is not None and seconds < 10.0, (line, seconds)


def test_the_paper_study_names_every_stage_in_order(monkeypatch):
    # the study's steps replaced by instant ones: what is under test is that each stage is
    # announced once, in order, before its work, and the fits report their evaluations
    from finrocket_sim.ident import consistency as c

    calls = []
    monkeypatch.setattr(c, "joint_fit", lambda base, targets, evaluated=None: (
        evaluated(1, c.FIT_EVALUATIONS), calls.append("fit"),
        {"rig": base, "values": {}, "cost": 0.0})[-1])
    monkeypatch.setattr(c, "observe", lambda rigs, base: (
        calls.append("observe"), {o.name: [0.0] * len(rigs) for o in c.OBSERVATIONS})[-1])
    for name in ("asymmetry", "sensitivity", "holdouts", "half_turn_study"):
        monkeypatch.setattr(c, name, lambda rig, _n=name: calls.append(_n) or [])
    c.paper_consistency(None, stage=lambda i, name: calls.append(("stage", i, name)),
                        evaluated=lambda done, most: calls.append(("evaluated", done, most)))
    stages = [x for x in calls if isinstance(x, tuple) and x[0] == "stage"]
    assert [x[1:] for x in stages] == list(enumerate(c.STAGES))
    works = ["fit", "fit", "observe", "asymmetry", "sensitivity", "holdouts",
             "half_turn_study"]
    # every stage's announcement comes right before its own work (a fit after its count)
    order = [x if isinstance(x, str) else x[0] for x in calls]
    assert [order[i + 1 + (order[i + 1] == "evaluated")] for i, x in enumerate(order)
            if x == "stage"] == works
    assert ("evaluated", 1, c.FIT_EVALUATIONS) in calls


def test_run_prints_the_tracking_figures_of_its_summary(tmp_path, capsys):
    out = tmp_path / "o"
    assert main(["run", str(REPO / "scenarios" / "lqr_pitch_step.yaml"), "--backend",
                 "linear", "--no-plots", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    figures = json.loads((out / "summary.json").read_text())["backends"]["linear"]
    pitch = figures["tracking"]["pitch"]
    m = re.search(r"linear pitch .*tracking: .*steady (\S+) overshoot (\S+) % settling "
                  r"(\S+) s after the change at (\S+) s", text)
    assert m is not None, text
    # printed with 4 significant digits: the same number as the file's
    for printed, key in zip(m.groups(), ("steady_state", "overshoot_pct", "settling_time_s",
                                         "change_time_s"), strict=True):
        assert float(printed) == pytest.approx(pitch[key], rel=5e-4), key


def test_env_prints_the_figures_of_its_json(capsys):
    args = ["env", "attitude_hold", "--config", "ideal", "--policy", "random",
            "--episodes", "2", "--seed", "3"]
    assert main(args) == 0
    text = capsys.readouterr().out
    assert main([*args, "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    m = re.search(r"mean_return (\S+) std_return (\S+) over 2 episodes", text)
    assert m is not None, text
    assert float(m.group(1)) == pytest.approx(doc["mean_return"], abs=5e-4)
    assert float(m.group(2)) == pytest.approx(doc["std_return"], abs=5e-4)


def test_a_closed_loop_sweep_prints_how_many_runs_meet_the_targets(tmp_path, capsys):
    out = tmp_path / "o"
    assert main(["sweep", str(REPO / "sweeps" / "lqr_pitch_robustness.yaml"), "--runs", "4",
                 "--no-plots", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    t = json.loads((out / "summary.json").read_text())["targets"]
    assert f"targets: {t['met']} of {t['runs']} runs meet every target" in text
    for col, c in t["targets"].items():
        assert re.search(rf"{col}\s+.*met by {c['met']} of {t['runs']}", text), col
