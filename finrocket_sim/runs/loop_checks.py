"""A closed loop against the rig itself: the design's margins measured on the nonlinear rig,
and the rig's fastest open-loop spin-up (what a roll-rate loop is measured against).

Margins: break one loop on the nonlinear rig and push it unstable.

`finrocket_sim.control.design` gives loop-at-a-time margins at the plant input of a linear
plant: channel c broken, the other two loops closed. This module measures the same thing
on the MuJoCo rig (`finrocket_sim.runs.loop.RigPlant`, ``rig`` configuration: friction,
servo slew, stall, IMU noise): an actuator between the controller and the plant changes
channel c of the controller's command only (the fin command is unmixed into channels,
channel c changed, mixed back; the other channels pass untouched), once per physics step:

- delay margin: channel c delayed by D physics steps (a pure transport delay of the held
  command, D x 1 ms for the paper preset; 1 ms is 0.5 % of the margins measured, so no
  fractional delay is needed); the least D that destabilises the loop;
- gain margin: channel c scaled by k > 1; the least unstable k.

Operating point: pitch and yaw step to 2 deg (at rest the loops are linear enough); roll
spins up to 360 deg/s first: at rest the roll bearing's static friction holds the rocket
and no small-signal roll loop exists (the linear plant has no friction).

Unstable: the run diverges, or the channel's command keeps oscillating: its peak-to-peak
over the last 2 s exceeds 4 x that of the unperturbed loop (IMU noise keeps every loop
moving a little) and at least 0.8 x its peak-to-peak 4 s earlier (a sustained or growing
oscillation, not a decaying one). Near the margin the rig's friction either stops a
decaying oscillation or the saturations bound a growing one into a limit cycle, so the
verdict is sharp.

The search (`narrow_brackets`, shared with `finrocket_sim.runs.spin_checks`) is a
bisection run in batches: each round flies `GRID` values of each margin at once on one rig
batch (the delay and the gain search of an axis together), every run with its own delay or
gain and the same IMU seed (a run gives the same bits alone or in any batch, so batching
changes nothing but the wall time), and keeps the bracket between the largest stable and
the least unstable value; the first round also flies the unperturbed loop, for the
verdict's noise level. Delays are searched on an even grid of whole steps, gains on a
geometric one, both from `BRACKET` = [0.7, 1.4] x the linear margin: a round cuts the
bracket into GRID - 1 = 8, so two rounds leave 0.7 / 64 of the linear delay margin (1.1 %,
at most 1.6 % of any margin in the first bracket; rounded to whole steps, 1 to 3 ms for
the LQR's 150-220 ms) and a gain bracket of 2 ** (1 / 64) (1.1 %, 0.09 dB). Rounds go on
(up to `MAX_ROUNDS`) until the bracket is within rel_tol of its lower end, or 1 step.

While the rig spins, the pitch/yaw margins are measured in the roll-resolved frame, with
this module's verdict and search, by `finrocket_sim.runs.spin_checks` (docs/spin.md).

The design's delay margin includes the loop's own delays (ZOH, the controller's delay
line); the simulator's IMU adds one physics step (it reads the state before the step), so
the measured extra delay is expected about 1 ms below the linear margin.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from finrocket_sim.control import mixing
from finrocket_sim.control.interface import Controller
from finrocket_sim.params.schema import Params
from finrocket_sim.runs.loop import LoopRecord, RigPlant, RigRun, Timing, fly
from finrocket_sim.runs.scenario import ReferenceTerm, reference_values

__all__ = ["AXES", "BRACKET", "GRID", "Bracket", "ChannelPerturbation", "MarginCheck",
           "Search", "check_margins", "fastest_spin_up", "fly_perturbed",
           "fly_perturbed_loop", "loop_unstable", "measure_margins", "narrow_brackets",
           "spin_up_time", "window_ptp"]

AXES = ("pitch", "yaw", "roll")
_CHANNEL = {a: i for i, a in enumerate(mixing.CHANNEL_ORDER)}
DURATION_S = 12.0
WINDOW_S = 2.0
GROWTH_GAP_S = 4.0
NOISE_FACTOR = 4.0
SUSTAIN = 0.8
#: values of each search flown at once in each round (a batch: all the searches' values)
GRID = 9
#: the first round's bracket, in units of the linear margin (measured: 0.88 to 1.05)
BRACKET = (0.7, 1.4)
#: rounds at most: two reach a 2 % bracket (module docstring), more a finer rel_tol
MAX_ROUNDS = 6


class ChannelPerturbation:
    """Delay (whole physics steps) and gain on one channel of the fin command; delay_steps
    and gain are scalars or one per run (n,), for fin commands (n, 4)."""

    def __init__(self, axis: str, *, delay_steps=0, gain=1.0):
        self.ch = _CHANNEL[axis]
        self.delay_steps = np.asarray(delay_steps, dtype=np.int64)
        self.gain = np.asarray(gain, dtype=float)
        if np.any(self.delay_steps < 0):
            raise ValueError(f"a delay is whole steps >= 0, got {self.delay_steps}")
        # the channel's commands of the last (longest delay + 1) steps, zeros before the
        # first: a delayed channel holds zero until its first command comes through
        self._ring: np.ndarray | None = None
        self._step = 0

    def __call__(self, fins: np.ndarray) -> np.ndarray:
        """Fin commands (..., 4) [rad] of one physics step, perturbed."""
        u = mixing.unmix(fins)
        channel = u[..., self.ch]
        if self._ring is None:
            shape = np.broadcast_shapes(channel.shape, self.delay_steps.shape)
            self._ring = np.zeros((int(self.delay_steps.max(initial=0)) + 1, *shape))
        size, s = self._ring.shape[0], self._step
        self._step += 1
        self._ring[s % size] = channel
        back = np.broadcast_to((s - self.delay_steps) % size, self._ring.shape[1:])
        delayed = np.take_along_axis(self._ring, back[None], axis=0)[0]
        u[..., self.ch] = delayed * self.gain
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


def window_ptp(t: np.ndarray, u: np.ndarray, end: float, diverged: np.ndarray) -> np.ndarray:
    """(n, 2): per run, the peak-to-peak of its channel command u (n, samples) [deg] at
    times t [s] over the last window before `end`, and over the window 4 s earlier; inf
    for a run that diverged (or whose command did)."""
    last = t >= end - WINDOW_S
    mid = (t >= end - WINDOW_S - GROWTH_GAP_S) & (t < end - GROWTH_GAP_S)
    out = np.stack([np.ptp(u[:, last], axis=1), np.ptp(u[:, mid], axis=1)], axis=1)
    out[diverged | ~np.all(np.isfinite(u), axis=1)] = math.inf
    return out


def loop_unstable(ptp: np.ndarray, nominal_ptp: float) -> np.ndarray:
    """The verdict of the module docstring, per run of `window_ptp`'s (n, 2)."""
    last, mid = ptp[:, 0], ptp[:, 1]
    return np.isinf(last) | ((last > NOISE_FACTOR * nominal_ptp) & (last >= SUSTAIN * mid))


@dataclass(frozen=True)
class Search:
    """One margin for `narrow_brackets`: its first bracket [lo, hi], searched on an even
    grid (geometric: even in log; whole: rounded to integers, physics steps)."""

    lo: float
    hi: float
    geometric: bool = False
    whole: bool = False


@dataclass(frozen=True)
class Bracket:
    """What `narrow_brackets` found for one search: the margin lies in (stable, unstable];
    both None when the first round's grid did not bracket it (its values and verdicts are
    kept either way)."""

    stable: float | None
    unstable: float | None
    nominal_ptp_deg: float
    first_grid: tuple
    first_unstable: tuple
    runs: int
    rounds: int


class _Narrowing:
    """A search's bracket and the verdicts it has so far (value -> unstable)."""

    def __init__(self, search: Search):
        self.search, self.lo, self.hi = search, search.lo, search.hi
        self.verdicts: dict = {}
        self.first: tuple = ((), ())
        self.runs, self.rounds, self.open = 0, 0, True
        self.found: tuple = (None, None)

    def grid(self, points: int) -> list:
        lo, hi = self.lo, self.hi
        values = np.geomspace(lo, hi, points) if self.search.geometric else np.linspace(
            lo, hi, points)
        if self.search.whole:
            values = np.unique(values.round().astype(np.int64))
        return values.tolist()

    def narrow(self, values: list, rel_tol: float) -> None:
        bad = [self.verdicts[v] for v in values]
        self.rounds += 1
        if self.rounds == 1:
            self.first = (tuple(values), tuple(bad))
            if bad[0] or not any(bad):
                self.open = False
                return
        # the least unstable value of the grid (a larger one may be stable again: a delay
        # that turns a crossover a whole turn further)
        least = bad.index(True)
        self.lo, self.hi = lo, hi = values[least - 1], values[least]
        self.found = (lo, hi)
        narrow = hi <= (1 + rel_tol) * lo if self.search.geometric else hi - lo <= rel_tol * lo
        if narrow or (self.search.whole and hi - lo <= 1):
            self.open = False


def narrow_brackets(fly_batch: Callable[[np.ndarray, np.ndarray], np.ndarray],
                    searches: list[Search], *, grid: int = GRID, rounds: int = 2,
                    rel_tol: float = 0.0) -> list[Bracket]:
    """The least unstable perturbation of each search, by the batched bisection of the
    module docstring; the searches go in lockstep, one batch a round for all of them.

    fly_batch(which, values) -> (n, 2) peak-to-peaks (`window_ptp`) of n runs, run i
    perturbed by values[i] of search which[i]; which -1: the unperturbed run, flown first
    in the first round for the verdict's noise level. Each round flies `grid` values
    spread over each open bracket (its ends, flown before, are not flown again: a run
    gives the same bits in any batch); a search stops after `rounds`, or once its bracket
    is within rel_tol of its lower end (whole: 1 apart)."""
    state = [_Narrowing(s) for s in searches]
    nominal_ptp = math.nan
    for r in range(rounds):
        active = [(j, n) for j, n in enumerate(state) if n.open]
        if not active:
            break
        grids = [n.grid(grid) for _, n in active]
        news = [[v for v in g if v not in n.verdicts]
                for (_, n), g in zip(active, grids, strict=True)]
        which = [-1] if r == 0 else []
        values = [math.nan] if r == 0 else []
        for (j, _), new in zip(active, news, strict=True):
            which += [j] * len(new)
            values += new
        ptp = fly_batch(np.asarray(which), np.asarray(values, dtype=float))
        if r == 0:
            nominal_ptp, ptp = float(ptp[0, 0]), ptp[1:]
        bad = loop_unstable(ptp, nominal_ptp).tolist()
        at = 0
        for (_, n), g, new in zip(active, grids, news, strict=True):
            n.verdicts.update(zip(new, bad[at:at + len(new)], strict=True))
            n.runs += len(new)
            at += len(new)
            n.narrow(g, rel_tol)
    return [Bracket(*n.found, nominal_ptp, *n.first, n.runs, n.rounds) for n in state]


def fly_perturbed_loop(make: Callable[[], Controller], params: Params, axis: str, *,
                       delay_steps, gains, config: str = "rig",
                       duration_s: float = DURATION_S) -> tuple[np.ndarray, LoopRecord]:
    """One rig batch, all runs with IMU seed 0: run i with channel `axis` delayed by
    delay_steps[i] physics steps and scaled by gains[i], duration_s [s] of closed loop on
    the axis's reference (module docstring). Returns (sample times [s], the record).
    make: a fresh controller."""
    ctl = make()
    ts = params.simulation.timestep
    cs = ctl.steps_per_sample(ts)
    timing = Timing(timestep=ts, controller_steps=cs, sample_steps=cs,
                    samples=int(round(duration_s / ctl.dt)) + 1)
    refs = reference_values([_reference(axis, ctl)], ctl.reference_names,
                            timing.controller_times())
    delay_steps, gains = np.broadcast_arrays(np.asarray(delay_steps, dtype=np.int64),
                                             np.asarray(gains, dtype=float))
    runs = [RigRun(params=params, imu_seed=0) for _ in range(delay_steps.size)]
    plant = RigPlant(runs, config=config, air=None, nthread=1, strict=False)
    act = ChannelPerturbation(axis, delay_steps=delay_steps, gain=gains)
    return timing.sample_times(), fly(plant, ctl, timing, references=refs, actuator=act)


def fly_perturbed(make: Callable[[], Controller], params: Params, axis: str, *,
                  delay_steps, gains, config: str = "rig") -> np.ndarray:
    """`window_ptp` of channel `axis`'s command for each run of `fly_perturbed_loop`."""
    t, rec = fly_perturbed_loop(make, params, axis, delay_steps=delay_steps, gains=gains,
                                config=config)
    u = np.degrees(rec.log["U"][:, :, _CHANNEL[axis]])
    return window_ptp(t, u, DURATION_S, rec.diverged)


def measure_margins(make, params: Params, axis: str, *, config: str = "rig",
                    guess_s: float | None = 0.2, guess: float | None = 10.0,
                    rel_tol: float = 0.01) -> dict:
    """The least destabilising extra delay [s] and gain k > 1 on channel `axis`, searched
    from BRACKET x their linear margins guess_s [s] and guess (a factor; None: that margin
    not searched) by `narrow_brackets`, both in the same batches, to rel_tol of the
    margin. Returns {"delay": {...}, "gain": {...}}: the margin (None outside the first
    bracket, with its grid and verdicts), the bracket around it, the runs flown."""
    ts = params.simulation.timestep
    kinds, searches = [], []
    if guess_s is not None:
        kinds.append("delay")
        searches.append(Search(max(1, int(BRACKET[0] * guess_s / ts)),
                               int(math.ceil(BRACKET[1] * guess_s / ts)), whole=True))
    if guess is not None:
        kinds.append("gain")
        searches.append(Search(max(1.0, BRACKET[0] * guess), BRACKET[1] * guess,
                               geometric=True))
    is_delay = np.array([k == "delay" for k in kinds])

    def fly_batch(which: np.ndarray, values: np.ndarray) -> np.ndarray:
        # the unperturbed run (which -1): no delay, gain 1
        delayed = (which >= 0) & is_delay[which]
        scaled = (which >= 0) & ~is_delay[which]
        return fly_perturbed(make, params, axis, config=config,
                             delay_steps=np.where(delayed, values, 0).astype(np.int64),
                             gains=np.where(scaled, values, 1.0))

    found = narrow_brackets(fly_batch, searches, rounds=MAX_ROUNDS, rel_tol=rel_tol)
    out = {}
    for kind, f in zip(kinds, found, strict=True):
        scale, key = (ts, "delay_margin_s") if kind == "delay" else (1.0, "gain_margin")
        if f.unstable is None:
            out[kind] = {key: None, "grid": [v * scale for v in f.first_grid],
                         "unstable": list(f.first_unstable), "runs": f.runs,
                         "nominal_ptp_deg": f.nominal_ptp_deg,
                         "note": f"the margin is outside {list(BRACKET)} x the linear one"}
        elif kind == "delay":
            out[kind] = {key: f.unstable * ts, "stable_delay_s": f.stable * ts,
                         "resolution_s": (f.unstable - f.stable) * ts, "runs": f.runs,
                         "rounds": f.rounds, "nominal_ptp_deg": f.nominal_ptp_deg}
        else:
            out[kind] = {key: f.unstable, "gain_margin_db": 20 * math.log10(f.unstable),
                         "stable_gain": f.stable, "runs": f.runs, "rounds": f.rounds,
                         "nominal_ptp_deg": f.nominal_ptp_deg}
    return out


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
        found = measure_margins(make, params, axis, config=config, guess_s=dm_lin,
                                guess=10 ** (gm_lin / 20), rel_tol=rel_tol)
        dm, gm = found["delay"], found["gain"]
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
