"""The ``finrocket-sim run`` sub-command: play a scenario on one or more backends.

    finrocket-sim run SCENARIO [--backend linear,nonlinear] [--out DIR] [--config ideal|rig]
                      [--video FILE.mp4|FILE.gif] [--camera oblique] [--width 640]
                      [--height 480] [--fps 30] [--shadows] [--no-plots]

Writes ``DIR/<backend>.csv`` per backend, ``DIR/summary.json`` (step figures per backend
and axis, backend comparisons, notes) and ``DIR/{pitch,yaw,roll,inputs}.png``; with
``--video`` an offscreen video of the nonlinear run (`finrocket_sim.report.render`).

Exit codes: 0 done; 1 a failed check (the nonlinear run diverged); 2 a user mistake (bad
scenario file or option); 3 the environment cannot render the requested video (no OpenGL
backend works, or the encoder failed): that is neither a mistake in the input nor a failed
check, and the CSVs, summary and plots are already written when it happens.

Progress goes to stderr once a run has lasted a second (`finrocket_sim.cli.progress`): a
bar on a terminal, plain lines every few seconds otherwise.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

from finrocket_sim.cli.common import choice_list, in_range, with_examples, writable_file
from finrocket_sim.cli.progress import Progress
from finrocket_sim.core import jsonio
from finrocket_sim.core.errors import CheckFailed, NoDisplay, UserError
from finrocket_sim.core.names import CONFIGS
from finrocket_sim.core.outputs import OutputFolder, default_out, replace_file, staging_file

__all__ = ["register", "run"]


def _backend_list(text: str) -> list[str]:
    # the runner loads the linear model (scipy): only when --backend is given
    from finrocket_sim.runs.runner import BACKENDS

    return choice_list(text, BACKENDS, "backend(s)")


def register(subparsers):
    """Add the ``run`` sub-command to the CLI's sub-parsers."""
    sp = subparsers.add_parser(
        "run", help="play a scenario on the linear and/or nonlinear backend",
        description="Play a scenario file (see scenarios/README.md); write CSVs, "
                    "summary.json, plots and optionally a video.")
    sp.add_argument("scenario", help="scenario YAML file")
    sp.add_argument("--backend", type=_backend_list, default=["linear", "nonlinear"],
                    help="comma-separated backends (default: linear,nonlinear)")
    sp.add_argument("--out", default=None,
                    help="output folder (default: out/run/<scenario name>)")
    sp.add_argument("--config", choices=CONFIGS, default=None,
                    help="override the scenario's rig configuration")
    sp.add_argument("--video", default=None,
                    help="write a video of the nonlinear run (.mp4: H.264, .gif)")
    sp.add_argument("--camera", default="oblique", help="scene camera (side, front, oblique)")
    # the renderer's limits (report/render.py: 16..4096 px); the physics rate bounds --fps
    sp.add_argument("--width", type=in_range(16, 4096, integer=True), default=640,
                    help="video width [px] (16 to 4096, even for .mp4)")
    sp.add_argument("--height", type=in_range(16, 4096, integer=True), default=480,
                    help="video height [px] (16 to 4096, even for .mp4)")
    sp.add_argument("--fps", type=in_range(0, 1000, lo_open=True, unit="1/s"), default=30.0,
                    help="video frame rate [1/s] (> 0, at most the physics rate)")
    sp.add_argument("--shadows", action="store_true",
                    help="render shadows and reflections (about 10x slower in software GL)")
    sp.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    return with_examples(
        sp,
        "finrocket-sim run scenarios/lqr_pitch_step.yaml",
        "finrocket-sim run scenarios/paper_roll_step.yaml --backend nonlinear --video "
        "roll.mp4")


def run(args) -> int:
    # every output place is checked before the scenario, the models and the engine load:
    # a bad --out or --video fails in a fraction of a second, before any work
    if args.video:
        writable_file(args.video, "--video")
    if args.out:
        OutputFolder(args.out, "run")
    # the scenario reader (numpy, YAML): not needed to build the parser
    from finrocket_sim.runs.scenario import load_scenario

    overrides = {"config": args.config} if args.config else None
    scenario = load_scenario(args.scenario, overrides=overrides)
    out = OutputFolder(args.out or default_out("run", scenario.name), "run",
                       inputs=[args.scenario],
                       settings={"backends": args.backend, "config": scenario.config})
    backends = args.backend
    if args.video:
        _check_video(args, scenario, backends)

    # the engine and the backends: only once every input and output place is known good
    from finrocket_sim.nonlinear.readouts import SimulationDiverged
    from finrocket_sim.runs import runner

    with out:  # a failure or Ctrl-C from here on keeps the previous output as it was
        trajectories, frames = {}, None
        for name in backends:
            bar = Progress(f"run {name}")
            t0 = time.perf_counter()
            try:
                b = runner.backend(name)
                if name == "nonlinear" and args.video:
                    traj, frames = b.run_recording(scenario, fps=args.fps, progress=bar)
                else:
                    traj = b.run(scenario, progress=bar)
            except SimulationDiverged as exc:
                bar.close()
                raise CheckFailed(f"the run diverged: {exc}") from None
            bar.close()
            trajectories[name] = traj
            path = traj.write_csv(out.file(f"{name}.csv"))
            print(f"{name}: {len(traj)} samples in {time.perf_counter() - t0:.2f} s -> "
                  f"{out.shown(path)}")
            for note in traj.notes:
                print(f"  note: {note}")

        summary = runner.summarize(scenario, trajectories)
        if not args.no_plots:
            # matplotlib: not with --no-plots
            from finrocket_sim.report import scenario_plots

            for path in scenario_plots.scenario_figures(trajectories, out.path,
                                                        title=scenario.name):
                print(f"wrote {out.shown(path)}")
        _print_summary(summary)
        render_failure = (_video(args, scenario, frames, trajectories["nonlinear"].columns,
                                 out, summary) if args.video else None)
        spath = jsonio.write_json(out.file("summary.json"), summary)
        print(f"wrote {out.shown(spath)}")
    if render_failure is not None:  # the data are written: report the video last
        raise NoDisplay(render_failure)
    return 0


def _check_video(args, scenario, backends) -> None:
    """UserError for a video request that cannot work, before any run."""
    from finrocket_sim.report import render  # mujoco: the scene's cameras

    if "nonlinear" not in backends:
        raise UserError("--video renders the nonlinear run: add 'nonlinear' to --backend")
    try:
        render.check_video_options(args.video, width=args.width, height=args.height,
                                   fps=args.fps)
    except ValueError as exc:
        raise UserError(str(exc)) from None
    if args.fps * scenario.timestep > 1.0:
        raise UserError(f"--fps {args.fps:g} exceeds the physics rate "
                        f"{1 / scenario.timestep:g} Hz; choose --fps "
                        f"{math.floor(1 / scenario.timestep):d} or less")
    cams = render.camera_names(scenario.params, scenario.config)
    if args.camera not in cams:
        raise UserError(f"--camera {args.camera!r} is not in the scene; choose one of "
                        f"{', '.join(cams)}")


def _video(args, scenario, frames, traj_columns: dict, out: OutputFolder,
           summary: dict) -> str | None:
    """Render the video under a temporary name and rename it into place; the render
    failure's message (None when it worked). A video inside --out goes with the folder."""
    from finrocket_sim.report import render  # mujoco: the renderer

    final = Path(args.video)
    inside = _inside(final, out.final)
    tmp = out.file(inside.as_posix()) if inside is not None else staging_file(final)
    tmp.parent.mkdir(parents=True, exist_ok=True)
    bar = Progress("run video")
    try:
        res = render.render_video(frames, scenario.params, tmp, camera=args.camera,
                                  width=args.width, height=args.height,
                                  shadows=args.shadows, progress=bar,
                                  captions=render.frame_captions(traj_columns, frames.times))
    except (render.RenderUnavailable, render.RenderError) as exc:
        bar.close()
        if inside is None:
            tmp.unlink(missing_ok=True)
        summary["video"] = {"path": str(final), "error": str(exc)}
        return str(exc)
    except BaseException:
        if inside is None:  # Ctrl-C while encoding: no half-written video under any name
            tmp.unlink(missing_ok=True)
        raise
    bar.close()
    if inside is None:
        replace_file(tmp, final)
    summary["video"] = {"path": str(final), "frames": res.frames, "fps": res.fps,
                        "camera": args.camera, "width": res.width,
                        "height": res.height, "gl_backend": res.gl_backend,
                        "frame_times": "k / fps within half a physics step"}
    print(f"video: {res.frames} frames {res.width}x{res.height} at {res.fps:g} fps "
          f"({res.gl_backend}, {res.frames_per_second:.0f} frames/s) -> {final}")
    return None


def _inside(path: Path, folder: Path) -> Path | None:
    """path relative to folder when it lies inside it, else None."""
    try:
        return path.resolve().relative_to(folder.resolve())
    except ValueError:
        return None


def _fmt(x, unit="") -> str:
    return "-" if x is None else f"{x:.4g}{unit}"


def _print_summary(summary: dict) -> None:
    """The figures of summary.json, under its names: a closed loop's tracking figures
    (settling counted from the reference's change), else each axis's step figures."""
    for name, b in summary["backends"].items():
        if b.get("tracking"):
            for axis, a in b["tracking"].items():
                if a.get("change_time_s") is None:
                    continue  # a held reference: its error is in summary.json
                print(f"  {name:>9} {axis:<5} {a['signal']:<15} tracking: reference "
                      f"{_fmt(a['reference_final'])} steady {_fmt(a['steady_state'])} "
                      f"overshoot {_fmt(a['overshoot_pct'], ' %')} settling "
                      f"{_fmt(a['settling_time_s'], ' s')} after the change at "
                      f"{_fmt(a['change_time_s'], ' s')}")
            continue
        for axis, a in b["axes"].items():
            if not a["excited"]:
                continue
            print(f"  {name:>9} {axis:<5} {a['signal']:<15} peak {_fmt(a['peak'])} "
                  f"steady {_fmt(a['steady_state'])} rise {_fmt(a['rise_time_s'], ' s')} "
                  f"settling {_fmt(a['settling_time_s'], ' s')}")
    comp = summary.get("comparison")
    if comp:
        for model, axes in comp["models"].items():
            for sig in axes.values():
                for col, c in sig.items():
                    if c["excited"]:
                        print(f"  {model} vs {comp['reference']}: {col:<15} NRMSE fit "
                              f"{_fmt(c['nrmse_fit_pct'], ' %')}, peak error "
                              f"{_fmt(c['peak_error'])} {c['unit']}")
