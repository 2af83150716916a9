"""Small imperfections of the ``rig`` servos and IMU: frame hold, deadband, bias, delay.

One place for the rules the rig (`RigBatch`) applies to every stretch of physics steps it
hands the engine, whatever the stretch's length, so that a run gives the same bits stepped
in any stretches (every rule is a selection or a copy, never arithmetic that could round
differently):

- `ServoInput`: what the servo takes as its target from the command. A servo driven by
  PWM sees a new command only at its frame boundaries t = n T (``servo.frame_period`` T, a
  zero-order hold); a physics step starting at k dt takes the command if a boundary fell in
  ((k-1) dt, k dt] (step 0 always). A command that differs from the current target by no
  more than ``servo.deadband`` in a fin leaves that fin's target where it is. The servo's
  slew limiter then moves its reference towards the target.
- `ImuDelay`: the IMU's read-outs at time t are the sensor values of instant t - D
  (``imu.filter_delay`` D, a whole number of physics steps): a pure delay, the group delay
  of the IMU's own low-pass filter; before t = 0 the rig rested in its reset state.
  ``imu.gyro_bias`` adds to the gyro before its noise and saturation.

docs/fidelity.md gives the assumed values and what each does to the rig's margins.
"""

from __future__ import annotations

from collections import deque

import numpy as np

from finrocket_sim.core.key_reader import KeyReader
from finrocket_sim.params.schema import ParamError, Params

__all__ = ["ImuDelay", "ServoInput", "delay_steps", "frame_starts", "gyro_bias"]

#: a frame boundary n T and a step start k dt within this fraction of a step are the same
#: instant (k dt and n T are both rounded products; their rounding is far below it)
_SAME_INSTANT = 1e-9


def frame_starts(frame_period: float, timestep: float, step0: int, nstep: int) -> np.ndarray:
    """(nstep,) bool: whether physics step k = step0 .. step0+nstep-1 takes a new command.

    frame_period 0: every step (no frame hold).
    """
    if frame_period <= 0:
        return np.ones(nstep, dtype=bool)
    k = np.arange(step0 - 1, step0 + nstep)
    frame = np.floor(k * (timestep / frame_period) + _SAME_INSTANT)
    starts = frame[1:] > frame[:-1]
    if step0 == 0:
        starts[0] = True
    return starts


class ServoInput:
    """The servo's target [rad] from the command: frame hold, then deadband.

    ``active`` is False with both options off: the target is then the command itself and
    callers keep their plain path.
    """

    def __init__(self, params: Params, timestep: float):
        self.frame_period = params.servo.frame_period
        self.deadband = params.servo.deadband
        self.timestep = timestep
        self.active = self.frame_period > 0 or self.deadband > 0
        self.target = np.zeros(4)

    def reset(self, fins: np.ndarray) -> None:
        """The servo holds the reset fin angles as its target."""
        self.target = np.array(fins, dtype=float)

    def _take(self, command: np.ndarray) -> None:
        moved = np.abs(command - self.target) > self.deadband
        self.target = np.where(moved, command, self.target)

    def target_at(self, command: np.ndarray, step: int) -> np.ndarray:
        """The target for physics step `step` (updates the held target)."""
        if frame_starts(self.frame_period, self.timestep, step, 1)[0]:
            self._take(command)
        return self.target

    def targets(self, command: np.ndarray, step0: int, nstep: int) -> np.ndarray:
        """Targets of steps step0 .. step0+nstep-1 (updates the held target).

        command: (..., 4) held over the steps, or (nsim, nstep, 4) one per step; the
        result is (..., nstep, 4), resp. (nsim, nstep, 4).
        """
        per_step = command.ndim == 3
        starts = frame_starts(self.frame_period, self.timestep, step0, nstep)
        lead = command.shape[:-2] if per_step else command.shape[:-1]
        out = np.empty(lead + (nstep, command.shape[-1]))
        for k in range(nstep):
            if starts[k]:
                self._take(command[:, k] if per_step else command)
            out[..., k, :] = self.target
        return out


def delay_steps(params: Params) -> int:
    """``imu.filter_delay`` in physics steps; a ParamError unless it is a whole number (the
    shared whole-steps check of the file readers)."""
    return KeyReader(params.source, ParamError).whole_steps(
        params.imu.filter_delay, params.simulation.timestep, key="imu.filter_delay",
        at_least=0, fix="give a multiple of simulation.timestep")


def gyro_bias(params: Params) -> np.ndarray:
    """``imu.gyro_bias`` as (3,) [rad/s] (p, q, r); zeros when the preset leaves it out."""
    bias = params.imu.gyro_bias
    if len(bias) not in (0, 3):
        raise ParamError(
            f"{params.source}: 'imu.gyro_bias' has {len(bias)} values; give three (p, q, r) "
            "or leave it out")
    return np.array(bias, dtype=float) if bias else np.zeros(3)


class ImuDelay:
    """The sensor values of the last D + 1 instants the simulation reached (D =
    `delay_steps`), so that a read-out at t reports the values of instant t - D.

    `reset` records the starting instant's values, `record_sequence` those of the
    instants each physics step reaches; until D steps have passed, `delayed` gives the
    starting instant's. ``active`` is False for D = 0.
    """

    def __init__(self, params: Params):
        self.steps = delay_steps(params)
        self.active = self.steps > 0
        self._history: deque = deque(maxlen=self.steps + 1)

    def reset(self, values: np.ndarray) -> None:
        """Start again from the values of the starting instant (a copy is kept)."""
        self._history.clear()
        self._history.append(np.array(values, dtype=float))

    def record_sequence(self, values: np.ndarray) -> None:
        """Add ``(..., nstep, n)`` values of nstep instants reached, oldest first."""
        for k in range(max(0, values.shape[-2] - self.steps - 1), values.shape[-2]):
            self._history.append(np.array(values[..., k, :], dtype=float))

    @property
    def lookback(self) -> int:
        """How many of the latest instants `record_sequence` needs: D + 1."""
        return self.steps + 1

    def delayed(self) -> np.ndarray:
        """The sensor values of instant t - D (the starting instant's before t = D)."""
        return self._history[0]


def slew_sequence(ref: np.ndarray, command: np.ndarray, dmax, nstep: int) -> np.ndarray:
    """Servo references of the next nstep physics steps, ``(nsim, nstep, 4)`` [rad].

    Each step moves the reference towards the command by at most dmax [rad] (a scalar or
    (nsim, 1)), the servo controller's own slew limiter (applied before every step).
    command: (nsim, 4) held, or (nsim, nstep, 4) one per step.
    """
    out = np.empty((ref.shape[0], nstep, ref.shape[1]))
    per_step = command.ndim == 3
    lo = -dmax
    r = ref.copy()
    for k in range(nstep):  # np.minimum(np.maximum()) is np.clip, without its wrappers' cost
        r = r + np.minimum(np.maximum((command[:, k] if per_step else command) - r, lo), dmax)
        out[:, k] = r
    return out
