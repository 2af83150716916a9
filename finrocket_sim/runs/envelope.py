"""The linear-validity envelope: where the paper's linear model stops describing the rig.

A grid of step inputs, amplitude A [deg] on one channel (pitch: U_theta = [1 0 -1 0] A;
roll: U_phi = [1 1 1 1] A) times the tunnel air speed V [m/s], each run on the linear
backend (the analytic model rebuilt at V: `LinearBackend` linearises at the scenario's
mean air speed) and on the nonlinear backend in the ``ideal`` and ``rig``
configurations. The score is the NRMSE fit of linear against nonlinear (the nonlinear run
is the reference): the pitch angle theta for pitch, the roll rate phidot for roll (as the
paper's Table 1). Below `THRESHOLD_PCT` the linear model no longer describes the run.

In ``rig`` the roll bearing's static friction holds roll still below breakaway (about
15 deg average deflection at the paper's 13.2 m/s; the aerodynamic moment grows as V^2,
so breakaway moves with the speed): where the nonlinear roll rate never exceeds
`STUCK_RATE_DEG_S` the fit is undefined (a still reference) and the point is marked
``stuck``.

Engine. The nonlinear runs of one configuration (every channel, speed and amplitude) are
the simulations of one `finrocket_sim.nonlinear.batch.RigBatch`, one engine call per
sample on all cores; the batch steps the same physics as a run alone, so every figure
is the one the runs one at a time give (`envelope_point`, the serial reference). The
default grid (9 amplitudes x 5 speeds x 2 channels x 2 configurations = 180 runs of 8 s)
takes about 30 s on two cores; ``--quick`` (2 x 2 x 2 x 2 runs of 4 s) about 2 s.
"""

from __future__ import annotations

import math
import os
import time
from pathlib import Path

import numpy as np

from finrocket_sim.compare import metrics
from finrocket_sim.core import jsonio
from finrocket_sim.core.columns import EULER_ANGLES, EULER_RATES
from finrocket_sim.core.names import CONFIGS
from finrocket_sim.nonlinear.readouts import SimulationDiverged
from finrocket_sim.runs.runner import run_scenario
from finrocket_sim.runs.scenario import scenario_from_dict

__all__ = [
    "DEFAULT_AMPLITUDES_DEG", "DEFAULT_SPEEDS_M_S", "QUICK_AMPLITUDES_DEG", "QUICK_SPEEDS_M_S",
    "STUCK_RATE_DEG_S", "THRESHOLD_PCT", "envelope_point", "findings", "run_envelope",
    "step_scenario", "write_envelope",
]

DEFAULT_AMPLITUDES_DEG = (1.0, 2.0, 4.0, 8.0, 12.0, 16.0, 20.0, 25.0, 30.0)
DEFAULT_SPEEDS_M_S = (8.0, 11.0, 13.2, 16.0, 20.0)
DEFAULT_DURATION_S = 8.0
QUICK_AMPLITUDES_DEG = (2.0, 20.0)
QUICK_SPEEDS_M_S = (11.0, 16.0)
QUICK_DURATION_S = 4.0
CHANNELS = ("pitch", "roll")
THRESHOLD_PCT = 90.0
#: a nonlinear roll rate that never exceeds this [deg/s] means friction held roll still
STUCK_RATE_DEG_S = 1.0
SIGNAL = {"pitch": "theta_deg", "roll": "phidot_deg_s"}


def step_scenario(channel: str, amplitude_deg: float, speed_m_s: float, config: str, *,
                  duration_s: float = DEFAULT_DURATION_S, preset: str = "paper"):
    """A step of amplitude_deg on one channel at air speed speed_m_s, from t = 0."""
    raw = {"name": f"envelope_{channel}_{amplitude_deg:g}deg_{speed_m_s:g}ms_{config}",
           "preset": preset, "config": config,
           "duration": {"value": duration_s, "unit": "s"},
           "sample_rate": {"value": 100, "unit": "Hz"}, "seed": 0,
           "inputs": [{"channel": channel, "signal": "step",
                       "amplitude": {"value": float(amplitude_deg), "unit": "deg"}}],
           "wind": {"speed": {"value": float(speed_m_s), "unit": "m/s"}}}
    return scenario_from_dict(raw, source="<envelope>")


def envelope_point(job: tuple) -> dict:
    """Run one grid point on its own (the serial reference of the batched grid): job =
    (channel, amplitude, speed, config, duration, preset).

    Returns fit_pct (None when undefined), stuck, diverged and the peaks of both backends.
    """
    channel, amp, speed, config, duration, preset = job
    sc = step_scenario(channel, amp, speed, config, duration_s=duration, preset=preset)
    try:
        y = run_scenario(sc, "nonlinear")[SIGNAL[channel]]
    except SimulationDiverged as exc:
        y = str(exc)
    return _score(job, sc, y)


def _score(job: tuple, sc, y) -> dict:
    """A point's figures from its nonlinear signal y (deg or deg/s; a str: it diverged)."""
    channel, amp, speed, config, _, _ = job
    name = SIGNAL[channel]
    lin = run_scenario(sc, "linear")
    out = {"channel": channel, "amplitude_deg": amp, "speed_m_s": speed, "config": config,
           "fit_pct": None, "stuck": False, "diverged": False,
           "linear_peak": metrics.peak_value(lin[name]), "nonlinear_peak": None}
    if isinstance(y, str):
        out.update(diverged=True, error=y)
        return out
    out["nonlinear_peak"] = metrics.peak_value(y)
    if channel == "roll" and float(np.max(np.abs(y))) < STUCK_RATE_DEG_S:
        out["stuck"] = True
        return out
    if np.ptp(y) > 0:
        fit = metrics.nrmse_fit(y, lin[name])
        out["fit_pct"] = float(fit) if math.isfinite(fit) else None
    return out


def run_envelope(*, amplitudes=DEFAULT_AMPLITUDES_DEG, speeds=DEFAULT_SPEEDS_M_S,
                 configs=CONFIGS, channels=CHANNELS, duration_s: float = DEFAULT_DURATION_S,
                 preset: str = "paper", jobs: int | None = None, progress=None) -> dict:
    """Sweep the grid; JSON-ready result (see module docstring).

    ``results[config][channel]``: ``fit_pct`` and ``stuck`` as [speed][amplitude] lists, and
    the peaks; ``boundary[config][channel]``: per speed the smallest amplitude whose fit is
    below THRESHOLD_PCT (None: none); ``findings``: the same in words. jobs: engine
    threads (default: the CPU count); progress(fraction) as the grid is simulated.
    """
    amplitudes = [float(a) for a in amplitudes]
    speeds = [float(v) for v in speeds]
    grid = [(ch, a, v, cfg, float(duration_s), preset)
            for cfg in configs for ch in channels for v in speeds for a in amplitudes]
    jobs = max(1, jobs or os.cpu_count() or 1)
    t0 = time.perf_counter()
    points = []
    steps = 0
    if progress:
        progress(0.0)
    for cfg in configs:
        part = [job for job in grid if job[3] == cfg]
        scenarios = [step_scenario(ch, a, v, c, duration_s=d, preset=pr)
                     for ch, a, v, c, d, pr in part]
        done, k = len(points), len(part)  # the share of the work: of the grid simulated
        share = (None if progress is None else
                 lambda f, done=done, k=k: progress((done + f * k) / len(grid)))
        signals, n = _nonlinear_batch(scenarios, [SIGNAL[job[0]] for job in part], jobs,
                                      share)
        steps += n
        for job, sc, y in zip(part, scenarios, signals, strict=True):
            points.append(_score(job, sc, y))
    if progress:
        progress(1.0)
    elapsed = time.perf_counter() - t0
    results: dict = {}
    idx = {(p["config"], p["channel"], p["speed_m_s"], p["amplitude_deg"]): p for p in points}
    for cfg in configs:
        results[cfg] = {}
        for ch in channels:
            def grid_of(key, cfg=cfg, ch=ch):
                return [[idx[(cfg, ch, v, a)][key] for a in amplitudes] for v in speeds]

            results[cfg][ch] = {"signal": SIGNAL[ch], "fit_pct": grid_of("fit_pct"),
                                "stuck": grid_of("stuck"), "diverged": grid_of("diverged"),
                                "linear_peak": grid_of("linear_peak"),
                                "nonlinear_peak": grid_of("nonlinear_peak")}
    env = {"preset": preset, "amplitudes_deg": amplitudes, "speeds_m_s": speeds,
           "configs": list(configs), "channels": list(channels), "duration_s": duration_s,
           "threshold_pct": THRESHOLD_PCT, "stuck_rate_deg_s": STUCK_RATE_DEG_S,
           "score": "NRMSE fit [%] of linear (Yhat) against nonlinear (Y): pitch on theta, "
                    "roll on the roll rate phidot; the linear model rebuilt at each air speed",
           "results": results, "runs": len(grid), "jobs": jobs, "elapsed_s": elapsed,
           "steps": steps}
    env["boundary"] = _boundary(env)
    env["findings"] = findings(env)
    return env


def _nonlinear_batch(scenarios: list, signals: list[str], nthread: int, progress=None):
    """The nonlinear runs of one configuration's scenarios as one batch.

    Does what `NonlinearBackend.run` does for each scenario (its wind and fin command
    written at every sample, then the sample's physics steps), for all of them together
    (`finrocket_sim.runs.loop.RigPlant.play`). Returns (per scenario its signal in deg or
    deg/s, or the divergence message; the physics steps taken).
    """
    from finrocket_sim.runs.loop import RigPlant, RigRun

    first = scenarios[0]
    plant = RigPlant([RigRun.of(sc) for sc in scenarios], config=first.config,
                     air=np.stack([sc.air_velocity() for sc in scenarios]), nthread=nthread,
                     strict=False)
    n, per = first.n_samples, first.steps_per_sample
    log = plant.play(np.stack([sc.fin_commands() for sc in scenarios]), per,
                     gimbal_only=True, progress=progress)
    rec = np.concatenate([log["euler"], log["euler_rates"]], axis=2)
    cols = (*EULER_ANGLES, *EULER_RATES)
    out = []
    for k, (sc, name) in enumerate(zip(scenarios, signals, strict=True)):
        if plant.diverged[k]:
            out.append(f"scenario '{sc.name}', nonlinear backend ({sc.config}): the "
                       "simulation diverged (non-finite state or a MuJoCo warning)")
        else:
            out.append(np.degrees(rec[k, :, cols.index(name)]))
    return out, len(scenarios) * (n - 1) * per


def _boundary(env: dict) -> dict:
    out: dict = {}
    thr = env["threshold_pct"]
    for cfg, chans in env["results"].items():
        out[cfg] = {}
        for ch, r in chans.items():
            per_speed = {}
            for v, fits, stuck in zip(env["speeds_m_s"], r["fit_pct"], r["stuck"],
                                      strict=True):
                below = [a for a, f, s in zip(env["amplitudes_deg"], fits, stuck, strict=True)
                         if not s and f is not None and f < thr]
                moving = [a for a, s in zip(env["amplitudes_deg"], stuck, strict=True)
                          if not s]
                stuck_amps = [a for a, s in zip(env["amplitudes_deg"], stuck, strict=True)
                              if s]
                per_speed[f"{v:g}"] = {
                    "first_amplitude_below_deg": below[0] if below else None,
                    "amplitudes_below_deg": below,
                    "stuck_amplitudes_deg": stuck_amps,
                    "moving_amplitudes_deg": moving,
                    "min_fit_pct": min((f for f in fits if f is not None), default=None)}
            out[cfg][ch] = per_speed
    return out


def findings(env: dict) -> list[str]:
    """Where the fit is below the threshold, in words, one line per config and channel."""
    lines = []
    thr = env["threshold_pct"]
    for cfg, chans in env["boundary"].items():
        for ch, per in chans.items():
            sig = "pitch angle" if ch == "pitch" else "roll rate"
            parts = []
            for v, b in per.items():
                if b["amplitudes_below_deg"]:
                    parts.append(f"{v} m/s: below {thr:g} % at "
                                 f"{_amps(b['amplitudes_below_deg'])} deg "
                                 f"(min {b['min_fit_pct']:.1f} %)")
            stuck = [f"{v} m/s: <= {max(b['stuck_amplitudes_deg']):g} deg"
                     for v, b in per.items() if b["stuck_amplitudes_deg"]]
            head = f"{cfg}, {ch} ({sig}): "
            if parts:
                text = head + "; ".join(parts)
            else:
                mins = [b["min_fit_pct"] for b in per.values() if b["min_fit_pct"] is not None]
                text = head + (f"fit >= {thr:g} % everywhere (min {min(mins):.1f} %)" if mins
                               else "no defined fit")
            if stuck:
                text += ("; friction holds roll still (zero nonlinear roll rate, fit "
                         "undefined) at " + ", ".join(stuck))
            lines.append(text)
    return lines


def _amps(a: list) -> str:
    return ", ".join(f"{x:g}" for x in a)


def write_envelope(env: dict, out: str | Path) -> list[Path]:
    """Write envelope.json into out (the figure: `report.compare_plots.envelope_figure`)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    return [jsonio.write_json(out / "envelope.json", env)]
