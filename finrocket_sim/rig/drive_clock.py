"""The drive loop's clock: deadlines on the monotonic clock, kept to a few microseconds.

- :func:`wait_until` sleeps in the link's own wait (so telemetry is taken in while
  waiting) and does deferred work while there is time for it, then spins for the last
  :data:`SPIN_S`: waking from a sleep costs the OS's timer slack and scheduling delay,
  a spin costs only the CPU it burns.
- :func:`realtime` asks for ``SCHED_FIFO`` (where the OS allows it: Linux, with the
  privilege; otherwise the run goes on under the normal scheduler and says why), so a
  cycle is not queued behind other processes' time slices.
- :func:`quiet_gc` moves the objects that exist at start-up out of the collector's
  reach (``gc.freeze``: a full collection of numpy, scipy and MuJoCo's objects takes
  ~10 ms) and collects only when the loop says there is time (:func:`collect_young`).
"""

from __future__ import annotations

import contextlib
import gc
import os
import time
from collections.abc import Callable, Iterator

__all__ = ["SPIN_S", "WorkCost", "collect_young", "quiet_gc", "realtime", "wait_until"]

#: spin this long before each deadline [s]; the sleeps before it wake at least this early
SPIN_S = 2e-4
#: SCHED_FIFO priority of the loop: above every normal process, below the kernel's own
#: real-time threads (which use 50 and up)
FIFO_PRIORITY = 20


class WorkCost:
    """How long one unit of deferred work may take [s]: the 90th percentile of the recent
    ones, with a margin, so that work started before a deadline ends before it. (Not the
    longest: one slow unit, the first call of a model say, would stop all work from
    fitting, and so from ever being measured again.)"""

    def __init__(self, first_guess_s: float, margin: float = 1.5, memory: int = 64) -> None:
        self._guess = first_guess_s
        self._recent: list[float] = []
        self._memory = memory
        self._margin = margin

    def add(self, seconds: float) -> None:
        self._recent.append(seconds)
        if len(self._recent) > self._memory:
            del self._recent[0]

    @property
    def bound_s(self) -> float:
        if not self._recent:
            return self._guess
        r = sorted(self._recent)
        return self._margin * r[int(0.9 * (len(r) - 1))]


def wait_until(deadline: float, wait: Callable[[float], None],
               work: Callable[[], bool] | None = None, cost: WorkCost | None = None) -> None:
    """Return at monotonic time ``deadline`` (as soon after it as the CPU allows).

    Until then: ``work()`` (one unit of deferred work, which records its duration in
    ``cost``; False when no more is left) while one more unit fits before
    ``deadline - SPIN_S`` by ``cost``; else ``wait(seconds)`` (a wait that may return
    early, e.g. on input); then a spin.
    """
    busy = work is not None and cost is not None
    while True:
        left = deadline - time.monotonic()
        if left <= SPIN_S:
            break
        if busy and left - SPIN_S > cost.bound_s:
            busy = work()
            continue
        wait(left - SPIN_S)
    while time.monotonic() < deadline:
        pass


@contextlib.contextmanager
def realtime(enabled: bool = True) -> Iterator[str]:
    """Run the block under SCHED_FIFO where the OS allows; yields what was granted (or
    why not), and restores the previous policy afterwards."""
    if not enabled:
        yield "not requested"
        return
    try:
        old_policy, old_param = os.sched_getscheduler(0), os.sched_getparam(0)
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(FIFO_PRIORITY))
    except (AttributeError, OSError) as exc:  # not Linux, or no CAP_SYS_NICE
        yield f"refused: {exc.__class__.__name__}: {exc}"
        return
    try:
        yield f"SCHED_FIFO priority {FIFO_PRIORITY}"
    finally:
        with contextlib.suppress(OSError):
            os.sched_setscheduler(0, old_policy, old_param)


@contextlib.contextmanager
def quiet_gc() -> Iterator[None]:
    """Freeze what exists now and switch automatic collection off for the block; the
    loop calls :func:`collect_young` when it has time. Restored afterwards."""
    gc.collect()
    gc.freeze()
    was = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was:
            gc.enable()
        gc.unfreeze()


def collect_young() -> None:
    """Collect the youngest generation (the loop's own short-lived cycles, if any)."""
    gc.collect(0)
