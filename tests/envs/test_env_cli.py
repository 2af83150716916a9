"""The ``env`` sub-command."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from finrocket_sim.cli import main

REPO = Path(__file__).resolve().parents[2]


def _env(*argv) -> int:
    return main(["env", *argv])


def test_json_episodes(capsys):
    code = _env("attitude_hold", "--config", "ideal", "--policy", "random",
                "--episodes", "2", "--seed", "3", "--json")
    assert code == 0
    out = json.loads(capsys.readouterr().out)
    assert [e["length"] for e in out["episodes"]] == [500, 500]  # 5 s of 10 ms steps
    assert all(0 <= e["return"] <= e["length"] for e in out["episodes"])
    assert out["mean_return"] == pytest.approx(sum(e["return"] for e in out["episodes"]) / 2)


def test_text_output_and_bad_names(capsys):
    assert _env("pitch_track", "--config", "ideal") == 0
    assert "mean_return" in capsys.readouterr().out
    assert _env("pitch_hold") == 2
    assert "choose one of pitch_track" in capsys.readouterr().err
    assert _env("pitch_track", "--policy", "no_such_policy") == 2
    assert _env("pitch_track", "--video", "x.avi") == 2
    assert _env("pitch_track", "--video", "x.gif", "--camera", "top") == 2


def test_controller_policy_runs_from_the_command_line(capsys):
    assert _env("attitude_hold", "--config", "ideal", "--policy", "pid", "--json") == 0
    out = json.loads(capsys.readouterr().out)
    assert out["policy"] == "pid" and out["episodes"][0]["length"] == 500


@pytest.mark.slow
def test_video_of_one_episode(tmp_path, capsys):
    path = tmp_path / "ep.gif"
    code = _env("attitude_hold", "--config", "rig", "--video", str(path),
                "--width", "64", "--height", "48", "--fps", "10", "--json")
    out = json.loads(capsys.readouterr().out)
    if code == 3:  # pragma: no cover - depends on the machine's GL
        pytest.skip(f"no offscreen GL here: {out['video']['error']}")
    assert code == 0 and path.stat().st_size > 0
    # 5 s at 10 frames/s (every 10th control step), the initial frame included
    assert out["video"]["frames"] == 51 and out["video"]["fps"] == pytest.approx(10.0)


def test_a_controller_file_flies_as_its_named_policy(capsys):
    """--controller controllers/lqr.yaml is the lqr policy: the same returns, bit for bit."""
    args = ("pitch_track", "--config", "ideal", "--seed", "2", "--json")
    assert _env(*args, "--policy", "lqr") == 0
    named = json.loads(capsys.readouterr().out)
    assert _env(*args, "--controller", str(REPO / "controllers" / "lqr.yaml")) == 0
    from_file = json.loads(capsys.readouterr().out)
    assert [e["return"] for e in from_file["episodes"]] == [e["return"] for e in
                                                             named["episodes"]]
    assert _env("pitch_track", "--controller", "no_such.yaml") == 2
    assert "no such controller file" in capsys.readouterr().err
    assert _env("pitch_track", "--controller", str(REPO / "controllers" / "lqr.yaml"),
                "--policy", "pid") == 2
    assert "exclude each other" in capsys.readouterr().err
