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

A plain-text progress bar goes to stderr while a run lasts longer than half a second,
only when stderr is a terminal.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

from finrocket_sim.cli.common import choice_list, ensure_out_dir, positive_float, positive_int
from finrocket_sim.core import jsonio
from finrocket_sim.core.errors import CheckFailed, NoDisplay, UserError
from finrocket_sim.core.names import CONFIGS

__all__ = ["ProgressBar", "register", "run"]


class ProgressBar:
    """``label [#####.....]  45%`` on a terminal's stderr; silent otherwise."""

    def __init__(self, label: str, *, stream=None, width: int = 30, delay_s: float = 0.5):
        self.stream = sys.stderr if stream is None else stream
        self.enabled = bool(getattr(self.stream, "isatty", lambda: False)())
        self.label, self.width, self.delay = label, width, delay_s
        self.t0 = time.monotonic()
        self.last = -1.0
        self.drawn = False

    def __call__(self, fraction: float) -> None:
        if not self.enabled:
            return
        now = time.monotonic()
        if now - self.t0 < self.delay or (now - self.last < 0.1 and fraction < 1.0):
            return
        self.last = now
        f = min(max(fraction, 0.0), 1.0)
        n = int(round(f * self.width))
        self.stream.write(f"\r{self.label} [{'#' * n}{'.' * (self.width - n)}] {100 * f:3.0f}%")
        self.stream.flush()
        self.drawn = True

    def close(self) -> None:
        if self.drawn:
            self.stream.write("\n")
            self.stream.flush()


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
    sp.add_argument("--width", type=positive_int, default=640, help="video width [px]")
    sp.add_argument("--height", type=positive_int, default=480, help="video height [px]")
    sp.add_argument("--fps", type=positive_float, default=30.0, help="video frame rate [1/s]")
    sp.add_argument("--shadows", action="store_true",
                    help="render shadows and reflections (about 10x slower in software GL)")
    sp.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    return sp


def run(args) -> int:
    # mujoco (nonlinear backend, renderer), scipy (linear backend): only a run needs them
    from finrocket_sim.nonlinear.simulator import SimulationDiverged
    from finrocket_sim.report import render
    from finrocket_sim.runs import runner
    from finrocket_sim.runs.scenario import load_scenario

    overrides = {"config": args.config} if args.config else None
    scenario = load_scenario(args.scenario, overrides=overrides)
    out = Path(args.out) if args.out else Path("out") / "run" / scenario.name
    ensure_out_dir(out)  # before the (possibly long) runs, not after them
    backends = args.backend
    if args.video:
        if "nonlinear" not in backends:
            raise UserError("--video renders the nonlinear run: add 'nonlinear' to --backend")
        try:
            render.check_video_options(args.video, width=args.width, height=args.height,
                                       fps=args.fps)
        except ValueError as exc:
            raise UserError(str(exc)) from None
        if args.fps * scenario.timestep > 1.0:
            raise UserError(f"--fps {args.fps:g} exceeds the physics rate "
                            f"{1 / scenario.timestep:g} Hz")
        cams = render.camera_names(scenario.params, scenario.config)
        if args.camera not in cams:
            raise UserError(f"--camera {args.camera!r} is not in the scene; choose one of "
                            f"{', '.join(cams)}")

    trajectories, frames = {}, None
    for name in backends:
        bar = ProgressBar(f"{name:>9}")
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
        path = traj.write_csv(out / f"{name}.csv")
        print(f"{name}: {len(traj)} samples in {time.perf_counter() - t0:.2f} s -> {path}")
        for note in traj.notes:
            print(f"  note: {note}")

    summary = runner.summarize(scenario, trajectories)
    if not args.no_plots:
        # matplotlib: not with --no-plots
        from finrocket_sim.report import scenario_plots

        for path in scenario_plots.scenario_figures(trajectories, out, title=scenario.name):
            print(f"wrote {path}")
    _print_summary(summary)

    render_failure = None
    if args.video:
        bar = ProgressBar("    video")
        try:
            res = render.render_video(frames, scenario.params, args.video, camera=args.camera,
                                      width=args.width, height=args.height,
                                      shadows=args.shadows, progress=bar)
        except (render.RenderUnavailable, render.RenderError) as exc:
            bar.close()
            render_failure = str(exc)
            summary["video"] = {"path": str(args.video), "error": str(exc)}
        else:
            bar.close()
            summary["video"] = {"path": str(res.path), "frames": res.frames, "fps": res.fps,
                                "camera": args.camera, "width": res.width,
                                "height": res.height, "gl_backend": res.gl_backend,
                                "frame_times": "k / fps within half a physics step"}
            print(f"video: {res.frames} frames {res.width}x{res.height} at {res.fps:g} fps "
                  f"({res.gl_backend}, {res.frames_per_second:.0f} frames/s) -> {res.path}")
    spath = out / "summary.json"
    jsonio.write_json(spath, summary)
    print(f"wrote {spath}")
    if render_failure is not None:  # the data are written: report the video last
        raise NoDisplay(render_failure)
    return 0


def _fmt(x, unit="") -> str:
    return "-" if x is None else f"{x:.4g}{unit}"


def _print_summary(summary: dict) -> None:
    for name, b in summary["backends"].items():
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
