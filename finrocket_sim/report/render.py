"""Offscreen video of a nonlinear run: MP4 (H.264 via imageio-ffmpeg) or GIF.

Time. Frame k shows the rig at t = k / fps, k = 0 ... floor(duration fps): the runner
records the pose after n_k = round(k / (fps dt)) physics steps (integer arithmetic, see
`finrocket_sim.runs.scenario.frame_steps`), so each frame is within half a time step of
k / fps and the physics is stepped exactly as without a video.

GL. Rendering runs headless in worker processes (this file run as a script on a job
folder; it imports mujoco and numpy only, not the package, to start fast), because
MuJoCo picks its OpenGL platform from ``MUJOCO_GL`` when it is imported. With ``workers``
of them, worker i draws frames i, i + workers, ... in its own GL context and pipes the
raw pixels back; this process hands them to the encoder in frame order, so the video is
the same whatever the number of workers. The backends tried, in order: the user's
``MUJOCO_GL`` if set, then ``egl`` (GPU or Mesa's software EGL), then ``osmesa``. When
none can open a context, `RenderUnavailable` lists why each failed (the CLI exits with
code 3: the environment cannot render; install Mesa's EGL or OSMesa libraries, e.g.
``libegl1`` / ``libosmesa6``).

Speed. Shadows are off by default: with software GL they cost about 10x (measured
~2-3 frames/s with them, ~25-30 without, at 160x120 on Mesa llvmpipe); ``shadows=True``
turns them on. Workers: see docs/performance.md for the measured rates (Mesa's llvmpipe
already spreads one context over the cores, so a second worker gains less than 2x).

Files. The video is written under a temporary name beside the target and renamed over it
only when complete: an interrupted or failed render leaves an earlier video in place.

The pose is drawn from the scene model (models/scene.xml with the rig of the same
configuration); the physics model and the scene model share their joints.
"""

from __future__ import annotations

import errno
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

from finrocket_sim.core import jsonio
from finrocket_sim.core.outputs import remove_dead_leftovers, staging_file

if TYPE_CHECKING:  # the render child runs this file as a script, without the package
    from finrocket_sim.core.trajectory import FrameRecord

__all__ = ["FORMATS", "GL_BACKENDS", "RenderError", "RenderUnavailable", "VideoResult",
           "camera_names", "check_video_options", "default_workers", "gl_candidates",
           "render_video"]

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


_JOB_PREFIX = "finrocket_render_"  # + PID: a render's job folder in the temp folder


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


def default_workers() -> int:
    """Render workers by default: two where there are two CPUs (on 2 CPUs with Mesa's
    llvmpipe two gave 45-48 frames/s at 640x480 against 36-38 for one, the encoder on
    x264's fast preset: docs/performance.md), one on a single CPU."""
    return min(2, os.cpu_count() or 1)


def render_video(frames: FrameRecord, params, path: str | Path, *, camera: str = "oblique",
                 width: int = 640, height: int = 480, shadows: bool = False,
                 progress=None, workers: int | None = None,
                 captions: list[str] | None = None) -> VideoResult:
    """Render the recorded poses to `path` (.mp4 or .gif) from a scene camera.

    frames: from `NonlinearBackend.run_recording`; params: the preset of that run.
    progress(fraction) is called as frames are written. workers: render processes
    (default `default_workers`). captions: one text per frame, drawn in its top-left
    corner (`frame_captions`).
    """
    import mujoco

    from finrocket_sim.nonlinear.plugins import plugin_library_path

    path = Path(path)
    check_video_options(path, width=width, height=height, fps=frames.fps)
    model = _scene_spec(params, frames.config).compile()
    _mark_fin_one(model)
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
    workers = max(1, min(int(workers or default_workers()), len(frames)))
    partial = staging_file(path)
    errors = []
    # job folders and partial videos of killed renders go at the next render
    remove_dead_leftovers(tempfile.gettempdir(), _JOB_PREFIX)
    with tempfile.TemporaryDirectory(prefix=f"{_JOB_PREFIX}{os.getpid()}_") as tmp:
        job = Path(tmp)
        scene = job / "scene.mjb"
        mujoco.mj_saveModel(model, str(scene), None)
        if not scene.is_file() or scene.stat().st_size == 0:  # MuJoCo only warns
            raise OSError(errno.ENOSPC, "cannot write the scene for rendering (is the disk "
                          "full?)", str(scene))
        np.save(job / "qpos.npy", qpos)
        (job / "job.json").write_text(jsonio.dumps({
            "camera": camera, "width": width, "height": height, "shadows": shadows,
            "plugins": plugin_library_path()}))
        for gl in gl_candidates():
            t0 = time.perf_counter()
            try:
                status, message, started = _render(job, gl, workers, partial, width, height,
                                                   frames.fps, len(frames), progress,
                                                   captions)
                if status == 0:
                    _check_video_file(partial, len(frames))
                    os.replace(partial, path)  # only a complete video replaces the old one
                    return VideoResult(path=path, frames=len(frames), gl_backend=gl,
                                       seconds=time.perf_counter() - t0, width=width,
                                       height=height, fps=frames.fps)
            finally:
                partial.unlink(missing_ok=True)
            if started and status != _GL_FAILED:
                raise RenderError(f"rendering with MUJOCO_GL={gl} failed: {message}")
            # no frame was drawn (no context, or the GL library crashed a worker): next
            errors.append(f"{gl}: {message}")
    raise RenderUnavailable(
        "no OpenGL backend could render offscreen (" + "; ".join(errors) + "). Install "
        "Mesa's EGL (libegl1, libgl1-mesa-dri) or OSMesa (libosmesa6), or set MUJOCO_GL to "
        "a backend that works here")


#: the colour of fin 1 in a video: the four fins look alike, so a spin of more than 45 deg
#: per frame (1350 deg/s at 30 frames/s) would seem slow or backwards; with one fin marked
#: the spin reads correctly up to 180 deg per frame (5400 deg/s at 30 frames/s)
MARKED_FIN_RGBA = (0.98, 0.82, 0.1, 1.0)


def _mark_fin_one(model) -> None:
    """Paint fin 1's geoms in `MARKED_FIN_RGBA` (the scene's other fins stay red)."""
    import mujoco

    for g in range(model.ngeom):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or ""
        if name == "fin1" or name.startswith("fin1_"):
            model.geom_rgba[g] = MARKED_FIN_RGBA


def frame_captions(columns: dict, times: np.ndarray) -> list[str]:
    """What each frame says: time, wind, attitude and body rates at the frame's time (the
    last sample at or before it), from a run's columns (deg, deg/s, m/s)."""
    t = np.asarray(columns["t_s"])
    idx = np.clip(np.searchsorted(t, np.asarray(times) + 1e-9, side="right") - 1, 0,
                  t.size - 1)

    def at(name):
        return np.asarray(columns[name])[idx] if name in columns else np.full(idx.size, np.nan)

    phi, theta, psi = at("phi_deg"), at("theta_deg"), at("psi_deg")
    phi = (phi + 180.0) % 360.0 - 180.0  # the run's roll angle counts whole turns
    p, q, r, wind = at("p_deg_s"), at("q_deg_s"), at("r_deg_s"), at("air_speed_m_s")
    return [f"t {tk:6.2f} s   wind {wk:5.1f} m/s\n"
            f"phi {a:7.1f}  theta {b:6.1f}  psi {c:6.1f} deg\n"
            f"p {pk:7.0f}  q {qk:6.1f}  r {rk:6.1f} deg/s"
            for tk, wk, a, b, c, pk, qk, rk in zip(np.asarray(times), wind, phi, theta, psi,
                                                     p, q, r, strict=True)]


def _captioned(frame: bytes, width: int, height: int, text: str) -> bytes:
    """The frame with `text` in a dark box in its top-left corner."""
    from PIL import Image, ImageDraw  # imageio's own image library

    image = Image.frombytes("RGB", (width, height), frame)
    draw = ImageDraw.Draw(image, "RGBA")
    font = _caption_font(max(9, height // 36))
    box = draw.multiline_textbbox((6, 4), text, font=font, spacing=2)
    draw.rectangle((box[0] - 4, box[1] - 3, box[2] + 4, box[3] + 3), fill=(0, 0, 0, 150))
    draw.multiline_text((6, 4), text, font=font, fill=(255, 255, 255, 255), spacing=2)
    return image.tobytes()


_FONTS: dict = {}


def _caption_font(size: int):
    from PIL import ImageFont

    if size not in _FONTS:
        _FONTS[size] = ImageFont.load_default(size=size)
    return _FONTS[size]


def _check_video_file(path: Path, frames: int) -> None:
    """OSError unless the encoded file decodes to all its frames (an encoder that met a
    full disk may exit cleanly with a cut file)."""
    import imageio_ffmpeg

    try:
        decoded, _ = imageio_ffmpeg.count_frames_and_secs(str(path))
    except (RuntimeError, OSError, ValueError) as exc:  # ffmpeg could not read it at all
        decoded, why = 0, f" ({' '.join(str(exc).split())[:120]})"
    else:
        why = ""
    if decoded != frames:
        raise OSError(errno.EIO, f"the encoded video decodes to {decoded} of its {frames} "
                      f"frames{why}; is the disk full? the earlier video, if any, is kept",
                      str(path))


def _worker_env(gl: str) -> dict:
    env = dict(os.environ)
    env["MUJOCO_GL"] = gl
    if gl in ("egl", "osmesa"):
        env["PYOPENGL_PLATFORM"] = gl
    else:
        env.pop("PYOPENGL_PLATFORM", None)
    return env


def _read_frame(stream, nbytes: int) -> bytes | None:
    """One frame's bytes from a worker, or None if it ended first."""
    buf = bytearray()
    while len(buf) < nbytes:
        chunk = stream.read(nbytes - len(buf))
        if not chunk:
            return None
        buf += chunk
    return bytes(buf)


def _render(job: Path, gl: str, workers: int, out: Path, width: int, height: int,
            fps: float, n: int, progress, captions=None) -> tuple[int, str, bool]:
    """Render n frames with MUJOCO_GL=gl on `workers` processes into `out`:
    (exit status, message, drew a frame)."""
    boot = ("import runpy, sys; sys.argv = sys.argv[1:]; "
            "runpy.run_path(sys.argv[0], run_name='__main__')")
    procs = []
    for i in range(workers):
        with (job / f"stderr_{gl}_{i}.txt").open("w") as err:
            procs.append(subprocess.Popen(
                [sys.executable, "-c", boot, str(Path(__file__).resolve()), str(job), str(i),
                 str(workers)], stdout=subprocess.PIPE, stderr=err, env=_worker_env(gl),
                cwd=job))  # an engine log file, if any, lands in the job folder
    for p in procs:
        _grow_pipe(p.stdout)
    sink = None
    nbytes = width * height * 3
    every = max(1, n // 100)
    try:
        for k in range(n):
            i = k % workers
            frame = _read_frame(procs[i].stdout, nbytes)
            if frame is None:
                status = procs[i].wait()
                return status or 1, _worker_message(job, gl, i, status), k >= workers
            if sink is None:
                sink = _encoder(out, width, height, fps)
            sink.send(frame if captions is None else _captioned(frame, width, height,
                                                                captions[k]))
            if progress is not None and k % every == 0:
                progress(k / max(n - 1, 1))
        sink.close()
        sink = None
        for i, p in enumerate(procs):
            status = p.wait()
            if status:
                return status, _worker_message(job, gl, i, status), True
        if progress is not None:
            progress(1.0)
        return 0, "", True
    finally:
        if sink is not None:
            sink.close()
        for p in procs:
            if p.poll() is None:
                p.kill()
            p.wait()
            p.stdout.close()


def _grow_pipe(stream) -> None:
    """Let a worker draw a frame ahead (Linux: a pipe holds 64 KiB, a frame ~1 MB)."""
    try:
        import fcntl  # POSIX only

        fcntl.fcntl(stream.fileno(), getattr(fcntl, "F_SETPIPE_SZ", 1031), 4 << 20)
    except (ImportError, OSError):
        pass


def _worker_message(job: Path, gl: str, i: int, status: int) -> str:
    msg_file = job / f"error_{i}.txt"
    if msg_file.is_file():
        message = msg_file.read_text().strip()
        msg_file.unlink()
        if message:
            return message
    tail = (job / f"stderr_{gl}_{i}.txt").read_text().strip().splitlines()
    return tail[-1] if tail else f"exit status {status}"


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
        # x264's "veryfast" preset: the encoder shares the cores with the render workers,
        # and its default ("medium") took a third of them (docs/performance.md)
        gen = imageio_ffmpeg.write_frames(
            str(out), (width, height), fps=fps, codec="libx264", pix_fmt_out="yuv420p",
            quality=7, macro_block_size=1, ffmpeg_log_level="error",
            output_params=["-preset", "veryfast"])
    gen.send(None)
    return gen


# ---------------------------------------------------------------------------------------
# the worker: runs with MUJOCO_GL set before mujoco is imported
# ---------------------------------------------------------------------------------------
def _worker(job: Path, index: int, count: int) -> int:
    """Draw frames index, index + count, ... and write their RGB bytes to stdout."""
    spec = json.loads((job / "job.json").read_text())
    try:
        import mujoco

        mujoco.mj_loadPluginLibrary(spec["plugins"])
        model = mujoco.MjModel.from_binary_path(str(job / "scene.mjb"))
        model.vis.global_.offwidth = max(model.vis.global_.offwidth, spec["width"])
        model.vis.global_.offheight = max(model.vis.global_.offheight, spec["height"])
        renderer = mujoco.Renderer(model, height=spec["height"], width=spec["width"])
    except Exception as exc:  # no GL context here: let the parent try the next backend
        (job / f"error_{index}.txt").write_text(f"{type(exc).__name__}: {exc}")
        return _GL_FAILED
    try:
        data = mujoco.MjData(model)
        qpos = np.load(job / "qpos.npy")
        out = sys.stdout.buffer
        for k in range(index, qpos.shape[0], count):
            data.qpos[:] = qpos[k]
            mujoco.mj_forward(model, data)
            renderer.update_scene(data, camera=spec["camera"])
            renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = bool(spec["shadows"])
            renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = bool(spec["shadows"])
            out.write(np.ascontiguousarray(renderer.render()).data)
        out.flush()
    except BrokenPipeError:  # the parent stopped reading (another worker failed)
        return 1
    except Exception as exc:
        (job / f"error_{index}.txt").write_text(f"{type(exc).__name__}: {exc}")
        return 1
    finally:
        renderer.close()
    return 0


if __name__ == "__main__":
    sys.exit(_worker(Path(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3])))
