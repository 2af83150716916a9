"""Offscreen video: frame count and frame times follow sim time; GIF; no GL -> exit 3."""

from __future__ import annotations

import json
import math
from pathlib import Path

import imageio.v2 as iio
import numpy as np
import pytest

from finrocket_sim.cli import main
from finrocket_sim.params import load_preset
from finrocket_sim.report import render
from finrocket_sim.runs.runner import NonlinearBackend
from finrocket_sim.runs.scenario import load_scenario

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"


def _count_frames(path: Path) -> int:
    with iio.get_reader(str(path)) as reader:
        return reader.count_frames()


@pytest.mark.slow
def test_video_of_paper_roll_step(tmp_path, capsys):
    """The shipped 30 s roll scenario at 10 fps: floor(30 * 10) + 1 = 301 frames."""
    video = tmp_path / "roll.mp4"
    code = main(["run", str(SCENARIOS / "paper_roll_step.yaml"), "--backend", "nonlinear",
                 "--out", str(tmp_path), "--no-plots", "--video", str(video),
                 "--width", "160", "--height", "120", "--fps", "10"])
    err = capsys.readouterr().err
    if code == 3 and "no OpenGL backend" in err:
        pytest.skip(f"no offscreen GL here: {err.strip()}")
    assert code == 0, err
    s = load_scenario(SCENARIOS / "paper_roll_step.yaml")
    expected = math.floor(s.duration * 10) + 1
    assert expected == 301
    assert _count_frames(video) == expected
    with iio.get_reader(str(video)) as reader:
        frame = reader.get_data(0)
        assert frame.shape == (120, 160, 3)
        assert reader.get_meta_data()["fps"] == pytest.approx(10.0)
    assert frame.std() > 5  # a picture, not a blank buffer
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["video"]["frames"] == expected
    assert summary["video"]["gl_backend"] in render.gl_candidates()


def test_frame_times_are_k_over_fps_and_do_not_change_the_run():
    s = load_scenario(SCENARIOS / "table_roll.yaml")  # 6 s, ideal
    fps = 30.0  # 1/30 s is not a whole number of 1 ms steps
    traj, frames = NonlinearBackend().run_recording(s, fps=fps)
    dt = s.timestep
    k = np.arange(math.floor(s.duration * fps) + 1)
    assert len(frames) == k.size == 181
    np.testing.assert_array_equal(frames.frame_index, k)
    assert np.all(np.abs(frames.times - k / fps) <= dt / 2 + 1e-12)
    # recording poses between steps leaves the physics untouched
    plain = NonlinearBackend().run(s)
    for name in plain.names:
        np.testing.assert_array_equal(traj[name], plain[name])
    # frame 3 is at t = 0.1 s, a sample instant: same roll angle as the trajectory
    roll = frames.joints.index("roll")
    i = int(np.argmin(np.abs(traj.t - 0.1)))
    # the trajectory holds the same number as the frame; rel 1e-8 allows the deg->rad round
    # trip (a few ulp), far below any other sample's roll (0.1 s apart)
    assert frames.qpos[3, roll] == pytest.approx(np.radians(traj["phi_deg"][i]), rel=1e-8)
    assert np.any(frames.qpos[:, roll] != 0.0)


def test_gif_by_suffix(tmp_path):
    s = load_scenario(SCENARIOS / "table_roll.yaml", overrides={"duration.value": 2})
    _, frames = NonlinearBackend().run_recording(s, fps=5)
    try:
        res = render.render_video(frames, s.params, tmp_path / "roll.gif", camera="side",
                                  width=64, height=48)
    except render.RenderUnavailable as exc:
        pytest.skip(f"no offscreen GL here: {exc}")
    assert res.frames == 11
    import imageio.v3 as iio3

    assert iio3.imread(tmp_path / "roll.gif", index=None).shape == (11, 48, 64, 3)


def test_no_gl_backend_exits_3_after_writing_the_data(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(render, "gl_candidates", lambda: ["no-such-gl"])
    code = main(["run", str(SCENARIOS / "table_roll.yaml"), "--out", str(tmp_path),
                 "--no-plots", "--video", str(tmp_path / "v.mp4"), "--width", "32",
                 "--height", "32", "--fps", "5"])
    assert code == 3
    err = capsys.readouterr().err
    assert "no OpenGL backend could render offscreen (no-such-gl:" in err
    assert "Traceback" not in err
    assert (tmp_path / "linear.csv").is_file() and (tmp_path / "nonlinear.csv").is_file()
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert "error" in summary["video"]
    assert not (tmp_path / "v.mp4").exists()


def test_gl_candidates_order(monkeypatch):
    monkeypatch.delenv("MUJOCO_GL", raising=False)
    assert render.gl_candidates() == ["egl", "osmesa"]
    monkeypatch.setenv("MUJOCO_GL", "osmesa")
    assert render.gl_candidates() == ["osmesa", "egl"]


def test_workers_give_the_same_video_and_a_failed_render_keeps_the_old_file(tmp_path,
                                                                         monkeypatch):
    """Frames drawn by two workers come back in order: the same file as one worker. A
    render that fails midway leaves the earlier video untouched and no partial file."""
    s = load_scenario(SCENARIOS / "table_roll.yaml", overrides={"duration.value": 1})
    _, frames = NonlinearBackend().run_recording(s, fps=10)
    one, two = tmp_path / "one.mp4", tmp_path / "two.mp4"
    try:
        render.render_video(frames, s.params, one, width=64, height=48, workers=1)
    except render.RenderUnavailable as exc:
        pytest.skip(f"no offscreen GL here: {exc}")
    render.render_video(frames, s.params, two, width=64, height=48, workers=2)
    assert one.read_bytes() == two.read_bytes()
    good = one.read_bytes()

    real = render._encoder

    class Failing:
        def __init__(self, sink):
            self.sink, self.n = sink, 0

        def send(self, frame):
            self.n += 1
            if self.n == 5:
                raise OSError("disk full")
            self.sink.send(frame)

        def close(self):
            self.sink.close()

    monkeypatch.setattr(render, "_encoder", lambda *a: Failing(real(*a)))
    with pytest.raises(OSError, match="disk full"):
        render.render_video(frames, s.params, one, width=64, height=48, workers=2)
    assert one.read_bytes() == good
    assert sorted(p.name for p in tmp_path.iterdir()) == ["one.mp4", "two.mp4"]


def test_frame_captions_read_the_sample_at_each_frames_time():
    from finrocket_sim.report.render import frame_captions

    t = np.arange(0.0, 1.0, 0.01)  # 100 Hz samples
    cols = {"t_s": t, "phi_deg": 400.0 * t + 170.0, "theta_deg": 2.0 * t,
            "psi_deg": -t, "p_deg_s": np.full_like(t, 1482.0), "q_deg_s": 0 * t,
            "r_deg_s": 0 * t, "air_speed_m_s": np.full_like(t, 13.2)}
    times = np.array([0.0, 1 / 30, 0.5])  # frames at 30 frames/s fall between samples
    caps = frame_captions(cols, times)
    # frame 1 at 33.3 ms shows the sample of 30 ms (the last at or before it)
    assert caps[1].startswith("t   0.03 s   wind  13.2 m/s")
    # roll 170 + 400 * 0.5 = 370 deg is shown wrapped to 10 deg
    assert "phi    10.0" in caps[2] and "p    1482" in caps[2]


def test_a_caption_is_drawn_in_the_corner_only():
    from finrocket_sim.report.render import _captioned

    w, h = 160, 120
    frame = bytes(np.full((h, w, 3), 90, np.uint8))
    out = np.frombuffer(_captioned(frame, w, h, "t 1.00 s"), np.uint8).reshape(h, w, 3)
    changed = np.argwhere(np.any(out != 90, axis=2))
    assert changed.size and changed[:, 0].max() < h // 3 and changed[:, 1].max() < w // 2


def test_fin_one_is_marked_so_a_spin_cannot_alias():
    from finrocket_sim.report.render import MARKED_FIN_RGBA, _mark_fin_one, _scene_spec

    model = _scene_spec(load_preset("paper"), "rig").compile()
    _mark_fin_one(model)
    rgba = {model.geom(g).name: tuple(model.geom_rgba[g]) for g in range(model.ngeom)}
    assert rgba["fin1"] == pytest.approx(MARKED_FIN_RGBA)
    assert all(rgba[f"fin{i}"] != pytest.approx(MARKED_FIN_RGBA) for i in (2, 3, 4))
