"""Video speed: the renderer's own limit and `render_video` end to end, in one run.

    python benchmarks/bench_video.py [--seconds 5] [--fps 30] [--width 640 --height 480]
                                     [--previous REF] [--json OUT]

Figures, all at the same size and under the same load (printed, os.getloadavg):

- ``render_only``: frames/s that 1 and 2 processes draw and read back (no encoding),
  after a warm-up frame: Mesa llvmpipe's limit on this machine (for 2, the sum);
- ``render_video``: frames/s of the whole video (worker start-up, drawing, encoding,
  H.264) with 1 and 2 workers, from the paper pitch run's recorded frames;
- ``previous`` (--previous REF): `render_video` of that commit (git archive), the
  baseline the parallel workers are measured against.

Reported, never asserted.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import textwrap
from pathlib import Path

from bench_rig_loop import export_commit  # the benchmarks' folder: this script's own

REPO = Path(__file__).resolve().parent.parent

_RENDER_ONLY = textwrap.dedent("""
    import os, sys, time
    os.environ.setdefault("MUJOCO_GL", "egl")
    import mujoco
    from finrocket_sim.nonlinear.model import build_spec
    from finrocket_sim.runs.runner import NonlinearBackend
    from finrocket_sim.runs.scenario import load_scenario
    scen, seconds, fps, w, h = sys.argv[1], float(sys.argv[2]), float(sys.argv[3]), \
        int(sys.argv[4]), int(sys.argv[5])
    s = load_scenario(scen, overrides={"duration": {"value": seconds, "unit": "s"}})
    _, fr = NonlinearBackend().run_recording(s, fps=fps)  # the poses render_video draws
    m = build_spec(s.params, s.config, scene=True).compile()
    adr = [m.joint(j).qposadr[0] for j in fr.joints]
    m.vis.global_.offwidth = max(m.vis.global_.offwidth, w)
    m.vis.global_.offheight = max(m.vis.global_.offheight, h)
    r = mujoco.Renderer(m, height=h, width=w)
    d = mujoco.MjData(m)
    def frame(k):
        d.qpos[adr] = fr.qpos[k]
        mujoco.mj_forward(m, d)
        r.update_scene(d, camera="oblique")
        r.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False
        r.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = False
        r.render()
    frame(0)
    t0 = time.perf_counter()
    for k in range(len(fr)):
        frame(k)
    print(len(fr) / (time.perf_counter() - t0))
""")

_VIDEO = textwrap.dedent("""
    import json, sys
    from finrocket_sim.report import render
    from finrocket_sim.runs.runner import NonlinearBackend
    from finrocket_sim.runs.scenario import load_scenario
    scen, seconds, fps, w, h, out, workers = sys.argv[1:8]
    s = load_scenario(scen, overrides={"duration": {"value": float(seconds), "unit": "s"}})
    _, frames = NonlinearBackend().run_recording(s, fps=float(fps))
    kw = {} if workers == "-" else {"workers": int(workers)}
    r = render.render_video(frames, s.params, out, width=int(w), height=int(h), **kw)
    print(json.dumps({"frames": r.frames, "seconds": r.seconds, "fps": r.frames_per_second,
                      "gl": r.gl_backend}))
""")


def _env(tree: Path) -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(tree)
    return env


def render_only(procs: int, seconds: float, fps: float, width: int, height: int) -> float:
    """Sum of the frames/s of `procs` processes drawing the same frames at once."""
    scen = str(REPO / "scenarios" / "paper_pitch_step.yaml")
    ps = [subprocess.Popen([sys.executable, "-c", _RENDER_ONLY, scen, str(seconds), str(fps),
                            str(width), str(height)],
                           stdout=subprocess.PIPE, text=True, cwd=REPO, env=_env(REPO))
          for _ in range(procs)]
    return sum(float(p.communicate(timeout=600)[0].strip()) for p in ps)


def video(tree: Path, seconds: float, fps: float, width: int, height: int,
          workers: str) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        out = subprocess.run(
            [sys.executable, "-c", _VIDEO, str(REPO / "scenarios" / "paper_pitch_step.yaml"),
             str(seconds), str(fps), str(width), str(height), str(Path(tmp) / "v.mp4"), workers],
            capture_output=True, text=True, cwd=tree, env=_env(tree), timeout=1200)
    if out.returncode != 0:
        return {"error": (out.stderr.strip().splitlines() or ["?"])[-1]}
    return json.loads(out.stdout.strip().splitlines()[-1])


def run(seconds: float, fps: float, width: int, height: int, previous: str | None) -> dict:
    res: dict = {"width": width, "height": height, "fps": fps, "frames": int(seconds * fps) + 1,
                 "cpu_count": os.cpu_count(), "loadavg_before": os.getloadavg()[0]}
    res["render_only_fps"] = {str(k): render_only(k, seconds, fps, width, height)
                              for k in (1, 2)}
    res["render_video_fps"] = {str(k): video(REPO, seconds, fps, width, height, str(k))
                               for k in (1, 2)}
    if previous:
        prev = export_commit(previous)
        try:
            res["previous"] = video(prev, seconds, fps, width, height, "-")
        finally:
            shutil.rmtree(prev, ignore_errors=True)
    res["loadavg_after"] = os.getloadavg()[0]
    return res


def report(r: dict) -> list[str]:
    def fps(v: dict) -> str:
        return f"{v['fps']:.1f}" if "fps" in v else f"error {v['error']}"

    lines = [f"{r['width']}x{r['height']}, {r['frames']} frames; load avg "
             f"{r['loadavg_before']:.2f} -> {r['loadavg_after']:.2f} on {r['cpu_count']} CPUs",
             f"  renderer limit (draw + read back): 1 process {r['render_only_fps']['1']:.1f} "
             f"frames/s, 2 processes {r['render_only_fps']['2']:.1f} frames/s"]
    v = r["render_video_fps"]
    lines.append(f"  render_video: 1 worker {fps(v['1'])} frames/s, 2 workers {fps(v['2'])}")
    if "previous" in r:
        lines.append(f"  previous implementation: {fps(r['previous'])} frames/s")
    return lines


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=5.0, help="video length [s]")
    ap.add_argument("--fps", type=float, default=30.0)
    ap.add_argument("--width", type=int, default=640)
    ap.add_argument("--height", type=int, default=480)
    ap.add_argument("--previous", default=None, help="git ref to compare with")
    ap.add_argument("--json", default=None)
    a = ap.parse_args(argv)
    r = run(a.seconds, a.fps, a.width, a.height, a.previous)
    for line in report(r):
        print(line)
    if a.json:
        Path(a.json).write_text(json.dumps(r, indent=2) + "\n")
    return r


if __name__ == "__main__":
    main()
