"""Offscreen video of a nonlinear run: MP4 (H.264 via imageio-ffmpeg) or GIF.

Time. Frame k shows the rig at t = k / fps, k = 0 ... floor(duration fps): the runner
records the pose after n_k = round(k / (fps dt)) physics steps (integer arithmetic, see
`finrocket_sim.runs.scenario.frame_steps`), so each frame is within half a time step of
k / fps and the physics is stepped exactly as without a video.

GL. Rendering runs headless in a child process (this file run as a script on a job
folder; it imports mujoco, numpy and imageio only, not the package, to start fast),
because MuJoCo picks its OpenGL platform from ``MUJOCO_GL`` when it is imported. The
backends tried, in order: the user's ``MUJOCO_GL`` if set, then ``egl`` (GPU or Mesa's
software EGL), then ``osmesa`` (software). When none can open a context,
`RenderUnavailable` lists why each failed (the CLI exits with code 3: the environment
cannot render; install Mesa's EGL or OSMesa libraries, e.g. ``libegl1`` / ``libosmesa6``).

Speed. Shadows are off by default: with software GL they cost about 10x (measured
~2-3 frames/s with them, ~25-30 without, at 160x120 on Mesa llvmpipe); ``shadows=True``
turns them on. The pose is drawn from the scene model (models/scene.xml with the rig of
the same configuration); the physics model and the scene model share their joints.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # the render child runs this file as a script, without the package
    from finrocket_sim.core.trajectory import FrameRecord

__all__ = ["FORMATS", "GL_BACKENDS", "RenderError", "RenderUnavailable", "VideoResult",
           "camera_names", "check_video_options", "gl_candidates", "render_video"]

GL_BACKENDS = ("egl", "osmesa")
FORMATS = (".mp4", ".gif")
_GL_FAILED = 3  # child exit status: no GL context


class RenderUnavailable(RuntimeError):
    """No OpenGL backend could open an offscreen context."""


class RenderError(RuntimeError):
    """Rendering started but failed (the message holds the child's error)."""


@dataclass(frozen=True)
class VideoResult:
    """A written video: path, frame count, the GL backend used, render time [s]."""

    path: Path
    frames: int
    gl_backend: str
    seconds: float
    width: int
    height: int
    fps: float

    @property
    def frames_per_second(self) -> float:
        """Rendering throughput (frames rendered and encoded per wall-clock second)."""
        return self.frames / self.seconds if self.seconds > 0 else math.inf


def gl_candidates() -> list[str]:
    """GL backends to try: the user's MUJOCO_GL first (if set), then egl, osmesa."""
    out = []
    user = os.environ.get("MUJOCO_GL", "").strip().lower()
    if user:
        out.append(user)
    out += [g for g in GL_BACKENDS if g not in out]
    return out


def _scene_spec(params, config: str):
    from finrocket_sim.nonlinear.model import build_spec

    return build_spec(params, config, scene=True)


def camera_names(params, config: str) -> tuple[str, ...]:
    """Cameras the scene defines (``side``, ``front``, ``oblique``)."""
    model = _scene_spec(params, config).compile()
    return tuple(model.camera(i).name for i in range(model.ncam))


def check_video_options(path: str | Path, *, width: int, height: int, fps: float) -> None:
    """Raise ValueError for a video request that cannot work (before running anything)."""
    suffix = Path(path).suffix.lower()
    if suffix not in FORMATS:
        raise ValueError(f"video file {path}: the suffix must be one of {', '.join(FORMATS)} "
                         "(.mp4: H.264, .gif: animated GIF)")
    if width < 16 or height < 16 or width > 4096 or height > 4096:
        raise ValueError(f"video size {width}x{height}: width and height must be 16..4096")
    if suffix == ".mp4" and (width % 2 or height % 2):
        raise ValueError(f"video size {width}x{height}: H.264 (yuv420p) needs an even width "
                         "and height")
    if not (fps > 0 and math.isfinite(fps)):
        raise ValueError(f"fps must be > 0, got {fps}")


def render_video(frames: FrameRecord, params, path: str | Path, *, camera: str = "oblique",
                 width: int = 640, height: int = 480, shadows: bool = False,
                 progress=None) -> VideoResult:
    """Render the recorded poses to `path` (.mp4 or .gif) from a scene camera.

    frames: from `NonlinearBackend.run_recording`; params: the preset of that run.
    progress(fraction) is called as frames are written.
    """
    import mujoco

    from finrocket_sim.nonlinear.plugins import plugin_library_path

    path = Path(path)
    check_video_options(path, width=width, height=height, fps=frames.fps)
    model = _scene_spec(params, frames.config).compile()
    cams = tuple(model.camera(i).name for i in range(model.ncam))
    if camera not in cams:
        raise ValueError(f"camera {camera!r} is not in the scene; choose one of "
                         f"{', '.join(cams)}")
    # physics qpos -> scene qpos, by joint name (hinges: one qpos each)
    qpos = np.zeros((len(frames), model.nq))
    qpos[:] = model.qpos0
    for k, name in enumerate(frames.joints):
        j = model.joint(name)
        if j.type[0] != mujoco.mjtJoint.mjJNT_HINGE:
            raise RenderError(f"joint {name} is not a hinge")
        qpos[:, j.qposadr[0]] = frames.qpos[:, k]
    path.parent.mkdir(parents=True, exist_ok=True)
    errors = []
    with tempfile.TemporaryDirectory(prefix="finrocket_render_") as tmp:
        job = Path(tmp)
        mujoco.mj_saveModel(model, str(job / "scene.mjb"), None)
        np.save(job / "qpos.npy", qpos)
        (job / "job.json").write_text(json.dumps({
            "out": str(path.resolve()), "camera": camera, "width": width, "height": height,
            "fps": frames.fps, "shadows": shadows, "plugins": plugin_library_path()}))
        for gl in gl_candidates():
            status, message, started = _run_child(job, gl, progress)
            if status == 0:
                res = json.loads((job / "result.json").read_text())
                return VideoResult(path=path, frames=res["frames"], gl_backend=gl,
                                   seconds=res["seconds"], width=width, height=height,
                                   fps=frames.fps)
            if started and status != _GL_FAILED:
                raise RenderError(f"rendering with MUJOCO_GL={gl} failed: {message}")
            # no frame was drawn (no context, or the GL library crashed the child): next
            errors.append(f"{gl}: {message}")
    raise RenderUnavailable(
        "no OpenGL backend could render offscreen (" + "; ".join(errors) + "). Install "
        "Mesa's EGL (libegl1, libgl1-mesa-dri) or OSMesa (libosmesa6), or set MUJOCO_GL to "
        "a backend that works here")


def _run_child(job: Path, gl: str, progress) -> tuple[int, str, bool]:
    """Run the render child with MUJOCO_GL=gl: (exit status, message, drew a frame)."""
    env = dict(os.environ)
    env["MUJOCO_GL"] = gl
    if gl in ("egl", "osmesa"):
        env["PYOPENGL_PLATFORM"] = gl
    else:
        env.pop("PYOPENGL_PLATFORM", None)
    errfile = job / f"stderr_{gl}.txt"
    with errfile.open("w") as err:
        boot = ("import runpy, sys; sys.argv = sys.argv[1:]; "
                "runpy.run_path(sys.argv[0], run_name='__main__')")
        proc = subprocess.Popen([sys.executable, "-c", boot, str(Path(__file__).resolve()),
                                 str(job)], stdout=subprocess.PIPE, stderr=err, text=True,
                                env=env)
        started = False
        for line in proc.stdout:
            if line.startswith("PROGRESS "):
                started = True
                if progress is not None:
                    progress(float(line.split()[1]))
        status = proc.wait()
    message = ""
    msg_file = job / "error.txt"
    if msg_file.is_file():
        message = msg_file.read_text().strip()
        msg_file.unlink()
    if not message:
        tail = errfile.read_text().strip().splitlines()
        message = tail[-1] if tail else f"exit status {status}"
    return status, message, started


# ---------------------------------------------------------------------------------------
# the child: runs with MUJOCO_GL set before mujoco is imported
# ---------------------------------------------------------------------------------------
def _child(job: Path) -> int:
    spec = json.loads((job / "job.json").read_text())
    try:
        import mujoco

        mujoco.mj_loadPluginLibrary(spec["plugins"])
        model = mujoco.MjModel.from_binary_path(str(job / "scene.mjb"))
        model.vis.global_.offwidth = max(model.vis.global_.offwidth, spec["width"])
        model.vis.global_.offheight = max(model.vis.global_.offheight, spec["height"])
        renderer = mujoco.Renderer(model, height=spec["height"], width=spec["width"])
    except Exception as exc:  # no GL context here: let the parent try the next backend
        (job / "error.txt").write_text(f"{type(exc).__name__}: {exc}")
        return _GL_FAILED
    try:
        _write_frames(model, renderer, spec, np.load(job / "qpos.npy"), job)
    except Exception as exc:
        (job / "error.txt").write_text(f"{type(exc).__name__}: {exc}")
        return 1
    finally:
        renderer.close()
    return 0


def _encoder(out: Path, width: int, height: int, fps: float):
    """A started imageio-ffmpeg frame sink: H.264 MP4, or a GIF with its own palette."""
    import imageio_ffmpeg

    if out.suffix.lower() == ".gif":
        # one palette for the whole clip; every frame kept (an encoder that merges
        # identical frames would break frame k <-> t = k / fps); delays in centiseconds
        gen = imageio_ffmpeg.write_frames(
            str(out), (width, height), fps=fps, codec="gif", pix_fmt_out="pal8",
            macro_block_size=1, ffmpeg_log_level="error",
            output_params=["-loop", "0", "-vf", "split[a][b];[a]palettegen=stats_mode=full"
                           "[p];[b][p]paletteuse=dither=bayer"])
    else:
        gen = imageio_ffmpeg.write_frames(
            str(out), (width, height), fps=fps, codec="libx264", pix_fmt_out="yuv420p",
            quality=7, macro_block_size=1, ffmpeg_log_level="error")
    gen.send(None)
    return gen


def _write_frames(model, renderer, spec: dict, qpos: np.ndarray, job: Path) -> None:
    import mujoco

    data = mujoco.MjData(model)
    out = Path(spec["out"])
    t0 = time.perf_counter()
    sink = _encoder(out, spec["width"], spec["height"], float(spec["fps"]))
    n = qpos.shape[0]
    every = max(1, n // 100)
    try:
        for k in range(n):
            data.qpos[:] = qpos[k]
            mujoco.mj_forward(model, data)
            renderer.update_scene(data, camera=spec["camera"])
            renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = bool(spec["shadows"])
            renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = bool(spec["shadows"])
            sink.send(np.ascontiguousarray(renderer.render()))
            if k % every == 0:
                print(f"PROGRESS {k / max(n - 1, 1):.4f}", flush=True)
    finally:
        sink.close()
    print("PROGRESS 1", flush=True)
    (job / "result.json").write_text(json.dumps({"frames": n,
                                                 "seconds": time.perf_counter() - t0}))


if __name__ == "__main__":
    sys.exit(_child(Path(sys.argv[1])))
