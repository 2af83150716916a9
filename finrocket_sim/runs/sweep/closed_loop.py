"""Closed-loop sweeps: the sweep file's closed-loop sections, the figures and the targets.

A sweep whose base scenario has a ``controller`` and one step reference (``references``)
is closed-loop: that controller (designed once, on the scenario's nominal preset: the rigs
are the uncertain ones) flies every run of a chunk at once through the one sampled-data
loop (`finrocket_sim.runs.loop`), on the measurement a run gives it (IMU attitude, IMU
gyro, measured fin angles) and the scenario's reference step.

Timing: the one loop's rule (`finrocket_sim.runs.loop`); the controller period is a
whole number m >= 1 of the scenario's sample periods. A run's computation delay is the
controller's own (``delay_samples`` of its file, which its design assumes) unless the
sweep varies ``controller.delay`` [time]: the rig's delay from the measurement instant to
the servo; what exceeds the controller's own (never less) is the run's transport delay,
rounded to whole physics steps. Open-loop inputs of the scenario, and ``fin.bias``, add
to the controller's fin commands at the servo (disturbances). Run i is the scenario
`finrocket_sim.runs.sweep.chunk.dispersed_scenario` gives, flown alone.

Figures of the reference axis (the true gimbal angle or rate, against the reference r):
``final_error`` r - y averaged over the last 10 % of the record; ``rms_error`` over the
run; ``peak``; ``overshoot_pct``, ``rise_time_s`` and ``settling_time_s`` (2 % band)
of `finrocket_sim.core.step_figures.step_figures` about the reference amplitude, from the
step's start; and ``saturation_time_s``: how long at least one fin command stands at its
limit (the controller's ``fin_limit``, or the servo's range where that is smaller).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from finrocket_sim.core.errors import UserError
from finrocket_sim.core.step_figures import step_figures, tail_mean
from finrocket_sim.core.units import parse_quantity
from finrocket_sim.runs.tracking import AXIS_OF

DELAY_KEY = "controller.delay"
#: figures of the reference axis, in results-table order
CL_FIGURES = ("final_error", "rms_error", "peak", "overshoot_pct", "rise_time_s",
              "settling_time_s")
SATURATION = "saturation_time_s"
#: targets: key -> (dimension, figure it bounds); steady_state_error bounds |final_error|
TARGETS = {"settling_time": ("time", "settling_time_s"),
           "overshoot": ("ratio", "overshoot_pct"),
           "steady_state_error": (None, "final_error")}


class _Err(UserError, ValueError):
    """A mistake in a sweep file's closed-loop sections: exit code 2."""


@dataclass(frozen=True)
class ClosedLoop:
    """The validated closed-loop part of a sweep (SI units): the base scenario's controller
    and its one step reference, and the sweep's targets."""

    controller_source: str  # the scenario's controller: a file's path, or "inline"
    axis: str  # pitch, yaw or roll
    signal: str  # the reference's name for the controller: theta, psi, phi or phidot
    amplitude: float  # [rad] or [rad/s]
    start: float  # [s]
    period: float  # controller period [s]
    samples_per_update: int  # scenario samples per controller sample
    design_delay: float  # the controller's own delay, delay_samples periods [s]
    fin_limit: float  # the controller's fin command limit [rad] (inf: none)
    targets: tuple  # ((results column, limit in its unit, absolute?), ...)

    @property
    def unit(self) -> str:
        return "deg_s" if self.signal == "phidot" else "deg"

    def columns(self) -> list[str]:
        """Results-table columns of the closed-loop figures."""
        out = []
        for fig in CL_FIGURES:
            suffix = "" if fig.endswith(("_s", "_pct")) else f"_{self.unit}"
            out.append(f"{self.axis}_{fig}{suffix}")
        return [*out, SATURATION]

    def reference(self):
        from finrocket_sim.runs.scenario import ReferenceTerm  # the one reference signal

        return ReferenceTerm(target=self.signal, signal="step", amplitude=self.amplitude,
                             start=self.start)


def reject_moved_keys(raw: dict, *, source: str, error: type[UserError] = _Err) -> None:
    """A sweep's own ``controller``/``reference`` keys: they belong to its base scenario."""
    from finrocket_sim.core.key_reader import KeyReader

    rd = KeyReader(source, error)
    for key, moved in (("controller", "controller: ../controllers/lqr.yaml"),
                       ("reference", "references: [{track: pitch, signal: step, ...}]")):
        if key in raw:
            raise rd.err(key, f"belongs in the base scenario ('{moved}' under 'scenario:', or "
                              "in the scenario file): a closed-loop sweep flies the "
                              "scenario's own controller and reference")


def parse_closed_loop(raw: dict, *, source: str, scenario,
                      error: type[UserError] = _Err) -> ClosedLoop | None:
    """The closed loop of a sweep whose base scenario has a ``controller`` (None: open
    loop): that controller, the scenario's one step reference, and the sweep's
    ``targets``."""
    from finrocket_sim.core.key_reader import KeyReader

    ctl = scenario.controller
    if ctl is None:
        if "targets" in raw:
            raise error(f"{source}: 'targets' needs a closed-loop base scenario: give the "
                        "scenario a 'controller' and one step reference in 'references'")
        return None
    refs = scenario.references
    if len(refs) != 1 or refs[0].signal != "step":
        raise error(f"{source}: a closed-loop sweep's figures are those of one step: give "
                    f"its scenario exactly one 'references' term with signal: step (it has "
                    f"{len(refs)}{'' if len(refs) != 1 else ', a ' + refs[0].signal})")
    ref = refs[0]
    if ref.amplitude == 0:
        raise error(f"{source}: the scenario's reference step has amplitude 0; a step "
                    "needs an amplitude")
    if ref.start >= scenario.duration:
        raise error(f"{source}: the scenario's reference step starts at {ref.start:g} s, not "
                    f"before its end ({scenario.duration:g} s): its step figures would be "
                    "empty; start the step earlier or run the scenario longer")
    if ref.stop is not None:
        raise error(f"{source}: the scenario's reference step has a 'stop'; a sweep's step "
                    "figures need the step held to the end: remove it")
    if ctl.dt > scenario.duration:
        raise error(f"{source}: the scenario's controller has a period of {ctl.dt:g} s, longer "
                    f"than the scenario ({scenario.duration:g} s): it would not update once; "
                    "give the controller a faster rate or run the scenario longer")
    m = KeyReader(source, error).whole_steps(
        ctl.dt, scenario.sample_period, key="scenario.controller", rate=True, unit="ms",
        step_name="scenario's sample period",
        fix="give the scenario a sample_rate whose period divides the controller's")
    node = scenario.raw.get("controller")
    loop = ClosedLoop(controller_source=node if isinstance(node, str) else "inline",
                      axis=AXIS_OF[ref.target], signal=ref.target,
                      amplitude=ref.amplitude, start=ref.start, period=ctl.dt,
                      samples_per_update=m, design_delay=ctl.delay * ctl.dt,
                      fin_limit=ctl.fin_limit, targets=())
    return _with_targets(loop, raw.get("targets"), source, error)


def _with_targets(loop: ClosedLoop, node: Any, source: str, error) -> ClosedLoop:
    from finrocket_sim.core.key_reader import KeyReader

    if node is None:
        return loop
    rd = KeyReader(source, error)
    if not rd.mapping(node, "targets", TARGETS):
        raise rd.err("targets", f"is empty; map one or more of {', '.join(TARGETS)} to "
                                "{value, unit}")
    cols = dict(zip(CL_FIGURES, loop.columns(), strict=False))
    out = []
    for key, (dim, fig) in TARGETS.items():
        if key not in node:
            continue
        dim = dim or ("rate" if loop.signal == "phidot" else "angle")
        si = parse_quantity(node[key], dim, source=source, key=f"targets.{key}",
                            check="nonneg", error=error)
        # the limit in the results column's unit (deg, deg/s, %, s)
        limit = si * 100.0 if dim == "ratio" else (math.degrees(si) if dim != "time" else si)
        out.append((cols[fig], limit, key == "steady_state_error"))
    return ClosedLoop(**{**loop.__dict__, "targets": tuple(out)})


def extra_delay_steps(loop: ClosedLoop, delays, timestep: float, runs, source: str,
                      error: type[UserError] = _Err) -> np.ndarray:
    """Each run's transport delay beyond the controller's own, in whole physics steps
    (`finrocket_sim.runs.loop.transport_steps`); one line naming the first run whose
    delay falls below the controller's own."""
    from finrocket_sim.runs.loop import transport_steps  # the loop: where runs run

    delays = np.asarray(delays, dtype=float)
    extra = transport_steps(loop.design_delay, delays, timestep)
    low = np.flatnonzero(extra < 0)
    if low.size:
        r = int(np.asarray(runs)[low[0]])
        raise error(f"{source}: run {r} draws a computation delay of {delays[low[0]] * 1e3:.4g} "
                    f"ms, below the controller's own {loop.design_delay * 1e3:g} ms "
                    "(delay_samples periods); raise the low end of 'vary.controller.delay' or "
                    "lower the controller file's delay_samples")
    return extra


def figures(loop: ClosedLoop, t: np.ndarray, y_deg: np.ndarray) -> list[float]:
    """The reference axis's figures of one run (CL_FIGURES order; NaN where undefined)."""
    if not np.all(np.isfinite(y_deg)):
        return [math.nan] * len(CL_FIGURES)
    amp = math.degrees(loop.amplitude)
    r = np.where(t >= loop.start, amp, 0.0)
    on = t >= loop.start
    final = amp - tail_mean(t, y_deg)
    rms = float(np.sqrt(np.mean((r - y_deg) ** 2)))
    if np.count_nonzero(on) < 2 or amp == 0.0:  # no step to measure
        return [final, rms, *[math.nan] * 4]
    # times from the step: the time axis is shifted before the crossings are interpolated
    f = step_figures(t[on] - loop.start, y_deg[on], final=amp)
    return [final, rms, f.peak, f.overshoot_pct, f.rise_time_s, f.settling_time_s]


def targets_summary(loop: ClosedLoop, header: list[str], met: np.ndarray,
                    diverged: np.ndarray) -> dict:
    """Which runs meet every target: counts, the fraction, and each target's own."""
    ok = ~diverged.astype(bool)
    per = {}
    for col, limit, absolute in loop.targets:
        x = met[:, header.index(col)]
        meets = np.isfinite(x) & ((np.abs(x) if absolute else x) <= limit) & ~diverged.astype(
            bool)
        ok &= meets
        per[col] = {"limit": limit, "absolute": absolute, "met": int(meets.sum()),
                    "fraction_met": float(meets.mean()) if meets.size else None}
    return {"targets": per, "met": int(ok.sum()), "runs": int(ok.size),
            "fraction_met": float(ok.mean()) if ok.size else None,
            "settling_band_pct": 2.0}
