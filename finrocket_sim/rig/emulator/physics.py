"""The emulated rig in wall-clock time: the physics, the servo command it holds, the watchdog.

The nonlinear simulator (:class:`~finrocket_sim.nonlinear.batch.RigBatch`, one rig)
advances in whole physics steps to the wall clock, with the servo command held between
commands.  The rig-side watchdog of PROTOCOL.md section 6 runs on the way: without a
valid COMMAND for ``WATCHDOG_S`` = 0.25 s (and from boot) the fins are commanded to
0 deg, at the instant the watchdog expired.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from finrocket_sim.rig.protocol import WATCHDOG_S

__all__ = ["EmulatedRig"]


class EmulatedRig:
    """The simulated rig stepped on the wall clock, and its watchdog.

    Args:
        params: The preset (``finrocket_sim.params.schema.Params``).
        config: Simulator configuration, ``rig`` or ``ideal``.
        seed: Seed of the IMU noise.
        counts: The emulator's counters; this adds to ``watchdog_trips``.

    Attributes:
        boot: Monotonic time of rig time 0 (set when the emulator starts serving).
        fins_cmd: The servo command now [rad].
        watchdog: True while the watchdog holds the fins (from boot until the first
            valid COMMAND, and again after ``WATCHDOG_S`` without one).
        limit_deg: The preset's deflection range [deg]; commands are clipped to it.
    """

    def __init__(self, params, config: str, seed: int, counts: dict[str, Any]) -> None:
        from finrocket_sim.nonlinear.batch import RigBatch

        self.sim = RigBatch(params, config, nthread=1, seeds=[seed])
        self.ts = float(self.sim.model.opt.timestep)
        self.limit_deg = math.degrees(params.servo.deflection_range)
        self.counts = counts
        self.boot: float | None = None
        self._steps = 0
        self.fins_cmd = np.zeros(4)  # rad, what the servos are told now
        self.watchdog = True
        self._last_valid_cmd: float | None = None

    def advance(self, now: float) -> None:
        """Bring the physics up to wall time ``now``, running the watchdog on the way."""
        assert self.boot is not None
        last = self._last_valid_cmd
        if not self.watchdog and last is not None and now - last > WATCHDOG_S:
            self._step_to(last + WATCHDOG_S)
            self.watchdog = True
            self.fins_cmd = np.zeros(4)
            self.counts["watchdog_trips"] += 1
        self._step_to(now)

    def _step_to(self, now: float) -> None:
        target = int(math.floor((now - self.boot) / self.ts + 1e-9))
        n = target - self._steps
        if n > 0:
            self.sim.command(self.fins_cmd)
            self.sim.advance(n)
            self._steps = target

    def command(self, fins_rad: np.ndarray, t: float) -> None:
        """Apply a valid COMMAND's fins [rad] received at monotonic time ``t`` (the physics
        is already advanced to ``t``): it holds from now on and feeds the watchdog."""
        self.fins_cmd = fins_rad
        self.watchdog = False
        self._last_valid_cmd = t

    def rig_time(self) -> float:
        """The rig's clock [s]: the whole physics steps taken since boot."""
        return self._steps * self.ts
