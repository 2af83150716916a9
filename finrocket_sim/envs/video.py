"""A video of one episode, rendered in this process through ``physics.render``.

Frames come from a camera of the tunnel scene (``side``, ``front``, ``oblique``) every
k-th control step, k = round(1 / (fps * control timestep)) >= 1, so the video's frame
rate is 1 / (k * control timestep) (given back in `EpisodeVideo`). The GL platform is the
one dm_control chose at import (``MUJOCO_GL``, ``egl`` when headless, see
`finrocket_sim.envs`); a context that cannot open raises `NoDisplay`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import dm_env
import numpy as np

from finrocket_sim.core.errors import NoDisplay, UserError
from finrocket_sim.envs.policies import EpisodeResult, Policy, run_episode

__all__ = ["EpisodeVideo", "camera_names", "record_episode", "render_frame"]


@dataclass(frozen=True)
class EpisodeVideo:
    """A written video and the episode it shows."""

    path: Path
    frames: int
    fps: float
    episode: EpisodeResult


def camera_names(env: dm_env.Environment) -> tuple[str, ...]:
    """The cameras of the environment's scene."""
    m = env.physics.model
    return tuple(m.id2name(i, "camera") for i in range(m.ncam))


def render_frame(env: dm_env.Environment, *, camera: str = "oblique", width: int = 320,
                 height: int = 240) -> np.ndarray:
    """(height, width, 3) uint8 image of the rig now; NoDisplay when GL cannot open."""
    cams = camera_names(env)
    if camera not in cams:
        raise UserError(f"camera {camera!r} is not in the scene; choose one of "
                        f"{', '.join(cams) or '(none: load the environment with scene=True)'}")
    try:
        return env.physics.render(height=height, width=width, camera_id=camera)
    except Exception as exc:  # dm_control reports a missing GL platform in several ways
        raise NoDisplay(f"offscreen rendering failed ({type(exc).__name__}: {exc}); install "
                        "Mesa's EGL or OSMesa (libegl1, libosmesa6) and set MUJOCO_GL=egl "
                        "or osmesa before starting") from exc


def record_episode(env: dm_env.Environment, policy: Policy, path: str | Path, *,
                   camera: str = "oblique", width: int = 320, height: int = 240,
                   fps: float = 25.0) -> EpisodeVideo:
    """Run one episode and write every k-th frame to `path` (.mp4 or .gif)."""
    import imageio.v2 as imageio  # only a video needs the encoder

    dt = env.control_timestep()
    every = max(1, round(1.0 / (fps * dt)))
    frames: list[np.ndarray] = []
    count = [0]

    def grab(e):
        if count[0] % every == 0:
            frames.append(render_frame(e, camera=camera, width=width, height=height))
        count[0] += 1

    result = run_episode(env, policy, on_step=grab)
    rate = 1.0 / (every * dt)
    path = Path(path)
    if path.suffix.lower() == ".gif":
        imageio.mimsave(path, frames, duration=1000.0 / rate, loop=0)
    else:
        imageio.mimsave(path, frames, fps=rate, macro_block_size=1)
    return EpisodeVideo(path, len(frames), rate, result)
