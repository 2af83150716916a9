"""The pitch/yaw delay margins of `finrocket_sim.control.spin` measured on the nonlinear rig
while it spins (docs/spin.md).

`finrocket_sim.runs.loop_checks` breaks a loop of the rig at rest; here the rig first spins
up (the roll loop holding a roll-rate reference) and then the pitch or yaw loop is pushed
unstable by a delay, as the linear analysis breaks it: in the roll-resolved frame, at the
channel command before the resolver. Every physics step the actuator turns the fin command
back into gimbal axes by the very angle the controller resolved it by (`Controller.last`'s
``roll`` of the sample whose command is applied), delays channel c there by D physics steps
and resolves it again by the same angle; the other channels pass unchanged. The delay acts
from `SpinTrial.on_s` on (the spin reached, the pitch step taken): before it the loop is the
unperturbed one, so a delay that only the spinning loop cannot take is not confused with
one that upsets the spin-up.

The verdict is `loop_checks`' (divergence, or a sustained oscillation of the channel's
command over the last 2 s, 4 x the unperturbed run's peak-to-peak), and so is the search
(`loop_checks.narrow_brackets`, a bisection run in batches): each round flies `GRID`
delays at once on one rig batch (one IMU seed for all) and keeps the bracket between the
largest stable and the least unstable; two rounds from [0.5, 1.6] x the linear margin
resolve it to 1.1 / 36 of the linear margin (3.1 %, whole steps), the resolution the
agreement is stated with. `bracket_spin_delay_margin` is the
quick form of the same question: stable at (1 - tol) x the linear margin and unstable at
(1 + tol) x it places the rig's margin within tol of the linear one, in three runs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from finrocket_sim.control import mixing
from finrocket_sim.params.schema import Params
from finrocket_sim.runs import loop_checks
from finrocket_sim.runs.loop import RigPlant, RigRun, Timing, fly
from finrocket_sim.runs.scenario import ReferenceTerm, reference_values

__all__ = ["GRID", "SpinTrial", "bracket_spin_delay_margin", "measure_spin_delay_margin"]

#: delays flown at once in each round of the search
GRID = 7


@dataclass(frozen=True)
class SpinTrial:
    """One trial: spin up to roll_rate [rad/s] from 0.2 s, a 2 deg step on the broken
    axis at on_s [s] (when the delay starts to act), 8 s more for `loop_checks`' verdict
    (the last 2 s against the 2 s that end 4 s before them)."""

    roll_rate: float
    on_s: float

    @property
    def duration_s(self) -> float:
        return self.on_s + 8.0


def spin_up_s(roll_rate: float) -> float:
    """When to take the step [s]: the LQR with its fins at their 25 deg limit reaches
    720 deg/s 3.7 s after its step and 1200 deg/s after 5.9 s (measured); 1.5 s more lets
    the roll integrator settle."""
    return 0.2 + 1.5 + 5.0 * math.degrees(roll_rate) / 1200.0


#: the channels each broken axis delays, and the one whose command the verdict reads
CHANNELS = {"pitch": ([0], 0), "yaw": ([1], 1), "pitch_yaw": ([0, 1], 0)}


class _ResolvedDelay:
    """Per run, channels `ch` of the command delayed by delays[i] physics steps in the
    roll-resolved frame (module docstring), from physics step `on` on."""

    def __init__(self, controller, ch: list[int], delays, on: int, cs: int):
        self.ctl, self.ch, self.on, self.cs = controller, list(ch), int(on), int(cs)
        self.delays = np.asarray(delays, dtype=np.int64)
        self.ring = np.zeros((self.delays.size, len(self.ch), int(self.delays.max()) + 1))
        self.angles: list[np.ndarray] = []
        self.s = 0

    def __call__(self, fins: np.ndarray) -> np.ndarray:
        s, n = self.s, self.delays.size
        self.s += 1
        if s % self.cs == 0:  # the controller has just taken sample s // cs
            self.angles.append(np.asarray(self.ctl.last["roll"], dtype=float).copy())
        k = s // self.cs - self.ctl.delay  # the sample whose command acts now
        angle = self.angles[k] if k >= 0 else np.zeros(n)
        u = mixing.resolve(mixing.unmix(fins), -angle)
        size = self.ring.shape[2]
        self.ring[:, :, s % size] = u[:, self.ch]
        if s >= self.on:
            old = self.ring[np.arange(n), :, (s - self.delays) % size]  # (n, channels)
            u[:, self.ch] = np.where((s - self.delays >= 0)[:, None], old, u[:, self.ch])
        return mixing.mix(mixing.resolve(u, angle))


def _fly_delays(make, params: Params, axis: str, trial: SpinTrial, delays) -> np.ndarray:
    """Per delay [physics steps]: (peak-to-peak of the channel's command over the last
    window, over the window 4 s before) [deg], inf for a run that diverged."""
    ctl = make()
    ts = params.simulation.timestep
    cs = ctl.steps_per_sample(ts)
    timing = Timing(timestep=ts, controller_steps=cs, sample_steps=cs,
                    samples=int(round(trial.duration_s / ctl.dt)) + 1)
    channels, seen = CHANNELS[axis]
    target = {"pitch": "theta", "yaw": "psi", "pitch_yaw": "theta"}[axis]
    terms = (ReferenceTerm(target="phidot", signal="step", amplitude=trial.roll_rate,
                           start=0.2),
             ReferenceTerm(target=target, signal="step", amplitude=math.radians(2.0),
                           start=trial.on_s))
    refs = reference_values(terms, ctl.reference_names, timing.controller_times())
    runs = [RigRun(params=params, imu_seed=0) for _ in delays]
    plant = RigPlant(runs, config="rig", air=None, nthread=1, strict=False)
    act = _ResolvedDelay(ctl, channels, delays, int(round(trial.on_s / ts)), cs)
    rec = fly(plant, ctl, timing, references=refs, actuator=act)
    u = np.degrees(rec.log["U"][:, :, seen])
    t = timing.sample_times()
    # the runs are alike until the delay acts: each must have reached the spin by then
    # (within the roll loop's 5 % band), or the trial measures a spin-up, not a spin
    reached = rec.log["euler_rates"][:, np.searchsorted(t, trial.on_s), 0]
    if np.any(np.abs(reached - trial.roll_rate) > 0.05 * trial.roll_rate):
        raise ValueError(f"the rig spins at {np.degrees(reached.min()):.0f} deg/s at "
                         f"{trial.on_s:g} s, not {np.degrees(trial.roll_rate):.0f} deg/s: "
                         "beyond what its fins reach in that time")
    return loop_checks.window_ptp(t, u, trial.duration_s, rec.diverged)


def measure_spin_delay_margin(make, params: Params, axis: str, roll_rate: float, *,
                              guess_s: float, rounds: int = 2) -> dict:
    """The least destabilising delay [s] on channel `axis` (pitch, yaw, or pitch_yaw: both
    delayed together, `finrocket_sim.control.spin.common_delay_margin`) of the rig
    spinning at roll_rate [rad/s], by the batched bisection of the module docstring around
    the linear margin guess_s. make: a fresh controller (its file's resolver, with or
    without the lead)."""
    ts = params.simulation.timestep
    trial = SpinTrial(roll_rate=roll_rate, on_s=spin_up_s(roll_rate))
    search = loop_checks.Search(max(1, int(0.5 * guess_s / ts)),
                                int(math.ceil(1.6 * guess_s / ts)), whole=True)

    def fly_batch(which: np.ndarray, delays: np.ndarray) -> np.ndarray:
        # the unperturbed run (which -1): no delay
        steps = np.where(which >= 0, delays, 0).astype(np.int64)
        return _fly_delays(make, params, axis, trial, steps)

    found, = loop_checks.narrow_brackets(fly_batch, [search], grid=GRID, rounds=rounds)
    if found.unstable is None:
        return {"delay_margin_s": None, "grid_s": [d * ts for d in found.first_grid],
                "unstable": list(found.first_unstable), "nominal_ptp_deg": found.nominal_ptp_deg,
                "note": "the margin is outside [0.5, 1.6] x the linear one"}
    return {"delay_margin_s": found.unstable * ts, "stable_delay_s": found.stable * ts,
            "resolution_s": (found.unstable - found.stable) * ts,
            "nominal_ptp_deg": found.nominal_ptp_deg,
            "spin_up_s": trial.on_s, "duration_s": trial.duration_s}


def bracket_spin_delay_margin(make, params: Params, axis: str, roll_rate: float, *,
                              linear_dm_s: float, tol: float = 0.25) -> dict:
    """Whether the rig spinning at roll_rate [rad/s] is stable with a delay of (1 - tol) x
    linear_dm_s [s] on channel `axis` and unstable with (1 + tol) x it: one batch of three
    runs (the unperturbed one first, for the verdict's noise level)."""
    ts = params.simulation.timestep
    trial = SpinTrial(roll_rate=roll_rate, on_s=spin_up_s(roll_rate))
    delays = np.array([0, int(round((1 - tol) * linear_dm_s / ts)),
                       int(round((1 + tol) * linear_dm_s / ts))])
    ptp = _fly_delays(make, params, axis, trial, delays)
    nominal = float(ptp[0, 0])
    below, above = loop_checks.loop_unstable(ptp[1:], nominal).tolist()
    return {"stable_below": not below, "unstable_above": above,
            "delays_s": (delays[1:] * ts).tolist(), "ptp_deg": ptp[1:].tolist(),
            "nominal_ptp_deg": nominal}
