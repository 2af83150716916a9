"""A closed loop against the rig itself: the design's margins measured on the nonlinear rig,
and the rig's fastest open-loop spin-up (what a roll-rate loop is measured against).

Margins: break one loop on the nonlinear rig and push it unstable.

`finrocket_sim.control.design` gives loop-at-a-time margins at the plant input of a linear
plant: channel c broken, the other two loops closed. This module measures the same thing
on the MuJoCo rig (`finrocket_sim.runs.closed_loop`, ``rig`` configuration: friction,
servo slew, stall, IMU noise): an actuator between the controller and the plant changes
channel c of the controller's command only (the fin command is unmixed into channels,
channel c changed, mixed back; the other channels pass untouched), once per physics step:

- delay margin: channel c delayed by D physics steps (a pure transport delay of the held
  command, D x 1 ms for the paper preset; 1 ms is 0.5 % of the margins measured, so no
  fractional delay is needed); the least D that destabilises the loop, by bisection;
- gain margin: channel c scaled by k > 1; the least unstable k, by bisection on log k.

Operating point: pitch and yaw step to 2 deg (at rest the loops are linear enough); roll
spins up to 360 deg/s first: at rest the roll bearing's static friction holds the rocket
and no small-signal roll loop exists (the linear plant has no friction).

Unstable: the run diverges, or the channel's command keeps oscillating: its peak-to-peak
over the last 2 s exceeds 4 x that of the unperturbed loop (IMU noise keeps every loop
moving a little) and at least 0.8 x its peak-to-peak 4 s earlier (a sustained or growing
oscillation, not a decaying one). Near the margin the rig's friction either stops a
decaying oscillation or the saturations bound a growing one into a limit cycle, so the
verdict is sharp.

While the rig spins, the pitch/yaw margins are measured in the roll-resolved frame, with
this module's verdict, by `finrocket_sim.runs.spin_checks` (docs/spin.md).

The design's delay margin includes the loop's own delays (ZOH, the controller's delay
line); the simulator's IMU adds one physics step (it reads the state before the step), so
the measured extra delay is expected about 1 ms below the linear margin.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from finrocket_sim.control import mixing
from finrocket_sim.control.interface import Controller
from finrocket_sim.params.schema import Params
from finrocket_sim.runs.closed_loop import run_closed_loop
from finrocket_sim.runs.scenario import ReferenceTerm

__all__ = ["AXES", "ChannelPerturbation", "MarginCheck", "check_margins", "fastest_spin_up",
           "loop_unstable", "measure_delay_margin", "measure_gain_margin", "spin_up_time"]

AXES = ("pitch", "yaw", "roll")
_CHANNEL = {a: i for i, a in enumerate(mixing.CHANNEL_ORDER)}
_U_COLUMN = {a: f"{n}_deg" for a, n in zip(mixing.CHANNEL_ORDER, mixing.COMMAND_NAMES,
                                           strict=True)}
DURATION_S = 12.0
WINDOW_S = 2.0
GROWTH_GAP_S = 4.0
NOISE_FACTOR = 4.0
SUSTAIN = 0.8


class ChannelPerturbation:
    """Delay (whole physics steps) and gain on one channel of the fin command."""

    def __init__(self, axis: str, *, delay_steps: int = 0, gain: float = 1.0):
        self.ch = _CHANNEL[axis]
        self.gain = float(gain)
        self.delay_steps = int(delay_steps)
        self._line = deque([0.0] * self.delay_steps)

    def __call__(self, fins: np.ndarray) -> np.ndarray:
        """Fin commands (..., 4) [rad] of one physics step, perturbed."""
        u = mixing.unmix(fins)
        if self.delay_steps:
            self._line.append(u[..., self.ch].copy())
            u[..., self.ch] = self._line.popleft()
        u[..., self.ch] *= self.gain
        return mixing.mix(u)


def _reference(axis: str, controller: Controller) -> ReferenceTerm:
    if axis == "roll":
        if controller.law.roll_mode != "rate":
            raise ValueError("the roll loop is checked while spinning: a controller that "
                             "tracks the roll rate (roll: rate)")
        return ReferenceTerm(target="phidot", signal="step", amplitude=math.radians(360.0),
                             start=0.5)
    return ReferenceTerm(target={"pitch": "theta", "yaw": "psi"}[axis], signal="step",
                         amplitude=math.radians(2.0), start=0.5)


def _oscillation(make: Callable[[], Controller], params: Params, config: str, axis: str,
                 pert: ChannelPerturbation | None) -> tuple[float, float]:
    """(peak-to-peak of channel `axis`'s command over the last window, 4 s earlier) [deg];
    (inf, inf) if the run diverged."""
    # MuJoCo's SimulationDiverged: the rig plant loads the simulator anyway
    from finrocket_sim.nonlinear.readouts import SimulationDiverged

    ctl = make()
    try:
        run = run_closed_loop(ctl, params, config, [_reference(axis, ctl)], DURATION_S,
                              actuator=pert)
    except SimulationDiverged:
        return math.inf, math.inf
    t, u = run.t, run[_U_COLUMN[axis]]
    last = t >= DURATION_S - WINDOW_S
    mid = (t >= DURATION_S - WINDOW_S - GROWTH_GAP_S) & (t < DURATION_S - GROWTH_GAP_S)
    return float(np.ptp(u[last])), float(np.ptp(u[mid]))


def loop_unstable(make, params: Params, config: str, axis: str, pert: ChannelPerturbation,
                  nominal_ptp: float) -> bool:
    """The verdict of the module docstring for one perturbed run."""
    last, mid = _oscillation(make, params, config, axis, pert)
    return math.isinf(last) or (last > NOISE_FACTOR * nominal_ptp and last >= SUSTAIN * mid)


def measure_delay_margin(make, params: Params, axis: str, *, config: str = "rig",
                         guess_s: float = 0.2, rel_tol: float = 0.01,
                         nominal_ptp: float | None = None) -> dict:
    """Least destabilising extra delay on channel `axis` [s], bracketed around guess_s."""
    ts = params.simulation.timestep
    nominal = (_oscillation(make, params, config, axis, None)[0] if nominal_ptp is None
               else nominal_ptp)

    def unstable(d: int) -> bool:
        return loop_unstable(make, params, config, axis,
                             ChannelPerturbation(axis, delay_steps=d), nominal)

    lo, hi = max(0, int(0.6 * guess_s / ts)), max(2, int(math.ceil(1.5 * guess_s / ts)))
    runs = 0
    while lo > 0 and unstable(lo):
        hi, lo = lo, lo // 2
        runs += 1
    while not unstable(hi):
        lo, hi = hi, 2 * hi
        runs += 1
        if hi * ts > 10 * guess_s + 1.0:
            return {"delay_margin_s": None, "runs": runs, "note": "no instability found"}
    while hi - lo > max(1, int(rel_tol * lo)):
        mid = (lo + hi) // 2
        runs += 1
        if unstable(mid):
            hi = mid
        else:
            lo = mid
    return {"delay_margin_s": hi * ts, "stable_delay_s": lo * ts, "runs": runs,
            "nominal_ptp_deg": nominal}


def measure_gain_margin(make, params: Params, axis: str, *, config: str = "rig",
                        guess: float = 10.0, rel_tol: float = 0.01,
                        nominal_ptp: float | None = None) -> dict:
    """Least destabilising gain k > 1 on channel `axis`, bracketed around guess."""
    nominal = (_oscillation(make, params, config, axis, None)[0] if nominal_ptp is None
               else nominal_ptp)

    def unstable(k: float) -> bool:
        return loop_unstable(make, params, config, axis, ChannelPerturbation(axis, gain=k),
                             nominal)

    lo, hi = max(1.0, 0.6 * guess), 1.5 * guess
    runs = 0
    while lo > 1.0 and unstable(lo):
        hi, lo = lo, max(1.0, math.sqrt(lo))
        runs += 1
    while not unstable(hi):
        lo, hi = hi, hi * 2
        runs += 1
        if hi > 100 * guess:
            return {"gain_margin": None, "runs": runs, "note": "no instability found"}
    while hi / lo > 1 + rel_tol:
        mid = math.sqrt(lo * hi)
        runs += 1
        if unstable(mid):
            hi = mid
        else:
            lo = mid
    return {"gain_margin": hi, "gain_margin_db": 20 * math.log10(hi), "stable_gain": lo,
            "runs": runs, "nominal_ptp_deg": nominal}


@dataclass(frozen=True)
class MarginCheck:
    """Linear (`design.analyse` on the ``rig`` plant) against measured, per axis."""

    axis: str
    linear_dm_s: float
    nonlinear_dm_s: float | None
    linear_gm_db: float
    nonlinear_gm_db: float | None

    @property
    def dm_ratio(self) -> float | None:
        return None if self.nonlinear_dm_s is None else self.nonlinear_dm_s / self.linear_dm_s

    @property
    def gm_ratio(self) -> float | None:
        """Ratio of the gain factors (not of the dB)."""
        if self.nonlinear_gm_db is None:
            return None
        return 10 ** ((self.nonlinear_gm_db - self.linear_gm_db) / 20)


def check_margins(make: Callable[[], Controller], params: Params, *, axes=AXES,
                  config: str = "rig", rel_tol: float = 0.01) -> list[MarginCheck]:
    """Per axis: the linear DM and GM of the controller on the linearised ``rig`` plant, and
    the ones measured on the nonlinear rig (module docstring). make: a fresh controller."""
    # python-control's margins of the finite-difference rig model
    from finrocket_sim.control.design import analyse

    report = analyse(make(), params, "rig")
    out = []
    for axis in axes:
        loop = report["loops"][axis]
        dm_lin, gm_lin = loop["dm_ms"] * 1e-3, loop["gm_db"]
        nominal = _oscillation(make, params, config, axis, None)[0]
        dm = measure_delay_margin(make, params, axis, config=config, guess_s=dm_lin,
                                  rel_tol=rel_tol, nominal_ptp=nominal)
        gm = measure_gain_margin(make, params, axis, config=config, guess=10 ** (gm_lin / 20),
                                 rel_tol=rel_tol, nominal_ptp=nominal)
        out.append(MarginCheck(axis=axis, linear_dm_s=dm_lin,
                               nonlinear_dm_s=dm["delay_margin_s"], linear_gm_db=gm_lin,
                               nonlinear_gm_db=gm.get("gain_margin_db")))
    return out


# ---------------------------------------------------------------------------------------
def spin_up_time(params: Params, deflection: float, rate: float, *, band: float = 0.05,
                 config: str = "rig", t_max: float = 5.0) -> float | None:
    """Open loop from rest: all four fins held at -deflection [rad] (a positive roll rate on
    the paper's patterns); the first time [s] the roll rate reaches (1 - band) rate [rad/s]
    (physics-step resolution), None if not within t_max."""
    # MuJoCo: only this measurement needs the rig
    from finrocket_sim.nonlinear.batch import RigBatch

    rig = RigBatch(params, config)
    nstep = int(round(t_max / params.simulation.timestep))
    qpos, qvel = rig.advance(nstep, commands=np.full((1, nstep, 4), -deflection), record=True)
    roll_rate = rig.gimbal_of(qpos, qvel)[1][0, :, 0]  # after each step
    reached = np.flatnonzero(roll_rate >= (1 - band) * rate)
    return None if reached.size == 0 else (int(reached[0]) + 1) * params.simulation.timestep


def fastest_spin_up(params: Params, rate: float, deflections, *, band: float = 0.05,
                    config: str = "rig") -> tuple[float, float]:
    """(deflection [rad], time [s]) of the constant deflection that spins the rig up to
    within `band` of `rate` soonest: the rig at its best (stall and friction included)."""
    best = (math.nan, math.inf)
    for d in deflections:
        t = spin_up_time(params, d, rate, band=band, config=config)
        if t is not None and t < best[1]:
            best = (float(d), t)
    return best
