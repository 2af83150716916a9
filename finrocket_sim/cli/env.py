"""The ``finrocket-sim env`` sub-command: run a policy on one of the rig's environments.

    finrocket-sim env TASK [--config rig] [--policy zero|random|lqr|pid] [--episodes N] [--seed S]
                      [--video FILE.mp4|FILE.gif] [--camera oblique] [--json]

Prints each episode's return (sum of the per-step rewards in [0, 1]) and length (control
steps), and their mean; ``--json`` prints one object ``{task, config, policy, seed,
episodes: [{return, length, clipped}], mean_return}``. ``--video`` renders the first
episode again (same seed, so the same episode) to a file.

Exit codes: 0 done; 2 a user mistake (unknown task, policy, camera or video suffix, a
bad option); 1 the physics diverged; 3 no OpenGL for ``--video`` (the returns are printed
first).
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

from finrocket_sim.cli.common import (
    CheckFailed,
    UserError,
    add_config_option,
    positive_int,
    with_examples,
)
from finrocket_sim.cli.progress import Progress
from finrocket_sim.core import jsonio
from finrocket_sim.core.errors import NoDisplay
from finrocket_sim.core.shipped import find_input

__all__ = ["register", "run"]


def register(subparsers) -> None:
    """Add the ``env`` sub-command to the CLI's sub-parsers."""
    sp = subparsers.add_parser(
        "env", help="run a policy on a dm_control environment of the rig",
        description="Run episodes of a rig task (pitch_track, attitude_hold, "
                    "roll_rate_track) with a policy; print returns and lengths.")
    sp.add_argument("task", help="pitch_track, attitude_hold or roll_rate_track")
    add_config_option(sp, "rig")
    sp.add_argument("--policy", default="zero",
                    help="zero, random, lqr or pid (default: zero); lqr and pid are the "
                         "controllers of controllers/lqr.yaml and pid.yaml, for --preset")
    sp.add_argument("--controller", default=None, metavar="FILE",
                    help="fly this controller file (controllers/*.yaml or your own) as the "
                         "policy, designed for --preset; instead of --policy")
    sp.add_argument("--episodes", type=positive_int, default=1,
                    help="episodes to run (default 1); the returns' mean and spread are printed")
    sp.add_argument("--seed", type=int, default=0, help="seed of the task and the policy")
    sp.add_argument("--preset", default="paper", help="preset name or .yaml path")
    sp.add_argument("--video", default=None, help="render the first episode (.mp4 or .gif)")
    sp.add_argument("--camera", default="oblique", help="scene camera (side, front, oblique)")
    sp.add_argument("--width", type=positive_int, default=320, help="video width [px]")
    sp.add_argument("--height", type=positive_int, default=240, help="video height [px]")
    sp.add_argument("--fps", type=float, default=25.0, help="video frame rate [1/s]")
    sp.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    return with_examples(
        sp,
        "finrocket-sim env pitch_track --policy lqr --episodes 20",
        "finrocket-sim env pitch_track --controller controllers/lqr.yaml",
        "finrocket-sim env roll_rate_track --policy pid --video roll.mp4")


def _policy(args, env):
    """The policy of --controller FILE or of --policy NAME for an environment."""
    from finrocket_sim import envs
    from finrocket_sim.control.interface import ControllerError
    from finrocket_sim.envs.controllers import controller_factory

    if args.controller is None:
        return envs.make_policy(args.policy, env, args.seed)
    try:
        return controller_factory(args.controller)(env, args.seed)
    except ControllerError as exc:
        raise UserError(f"--controller {args.controller}: {exc}") from None


def run(args) -> int:
    """Run the sub-command; returns the exit code (errors are mapped by the entry point)."""
    from dm_control.rl.control import PhysicsError  # the environment stack is heavy

    from finrocket_sim import envs
    from finrocket_sim.envs import video
    from finrocket_sim.report import render

    if args.task not in envs.TASKS:
        raise UserError(f"unknown task {args.task!r}; choose one of {', '.join(envs.TASKS)}")
    if args.controller is not None:
        args.controller = str(find_input(args.controller, "controllers"))
        if args.policy != "zero":
            raise UserError("--controller and --policy exclude each other: the controller "
                            "file is the policy")
        if not Path(args.controller).is_file():
            raise UserError(f"--controller {args.controller}: no such controller file; give "
                            "a controller file (see controllers/README.md)")
        args.policy = f"controller {args.controller}"
    elif args.policy not in envs.POLICIES:
        raise UserError(f"unknown policy {args.policy!r}; choose one of "
                        f"{', '.join(envs.POLICIES)}")
    if args.video:
        try:
            render.check_video_options(args.video, width=args.width, height=args.height,
                                       fps=args.fps)
        except ValueError as exc:
            raise UserError(str(exc)) from None
    env = envs.load(args.task, args.config, seed=args.seed, preset=args.preset)
    if args.video and args.camera not in video.camera_names(env):
        raise UserError(f"--camera {args.camera!r} is not in the scene; choose one of "
                        f"{', '.join(video.camera_names(env))}")
    policy = _policy(args, env)
    progress = Progress(f"env {args.task}", unit="episodes")
    results = []
    try:
        for k in range(args.episodes):
            results.append(envs.run_episode(env, policy))
            progress.count(k + 1, args.episodes)
    except PhysicsError as exc:
        raise CheckFailed(f"the physics diverged: {exc}") from exc
    finally:
        progress.close()
    episodes = [{"return": r.total_reward, "length": r.length, "clipped": r.clipped}
                for r in results]
    returns = [e["return"] for e in episodes]
    mean = sum(returns) / len(returns)
    # the spread of the returns over the episodes (population std: the docs' table form)
    std = math.sqrt(sum((r - mean) ** 2 for r in returns) / len(returns))
    report = {"task": args.task, "config": args.config, "policy": args.policy,
              "seed": args.seed, "episodes": episodes, "mean_return": mean,
              "std_return": std}
    if not args.json:
        for k, e in enumerate(episodes):
            print(f"episode {k}: return {e['return']:.3f} over {e['length']} steps"
                  + (f" ({e['clipped']} action components clipped)" if e["clipped"] else ""))
        print(f"mean_return {mean:.3f} std_return {std:.3f} over {len(returns)} episodes "
              f"({args.task}, {args.config}, policy {args.policy})")
    code = 0
    if args.video:
        # the same seed again: the video shows episode 0
        env = envs.load(args.task, args.config, seed=args.seed, preset=args.preset)
        policy = _policy(args, env)
        try:
            res = video.record_episode(env, policy, args.video, camera=args.camera,
                                       width=args.width, height=args.height, fps=args.fps)
        except NoDisplay as exc:
            print(f"finrocket-sim: error: {exc}", file=sys.stderr)
            report["video"] = {"path": str(args.video), "error": str(exc)}
            code = 3
        else:
            report["video"] = {"path": str(res.path), "frames": res.frames, "fps": res.fps,
                               "camera": args.camera}
            if not args.json:
                print(f"video: {res.frames} frames at {res.fps:g} fps -> {res.path}")
    if args.json:
        print(jsonio.dumps(report))
    return code
