"""The drive loop's clock: deadlines on the monotonic clock, kept to a few microseconds.

- :func:`wait_until` sleeps in the link's own wait (so telemetry is taken in while
  waiting) and does deferred work while there is time for it, then spins for the last
  :data:`SPIN_S`: waking from a sleep costs the OS's timer slack and scheduling delay,
  a spin costs only the CPU it burns.
- :func:`realtime` asks for ``SCHED_FIFO`` (where the OS allows it: Linux, with the
  privilege; otherwise the run goes on under the normal scheduler and says why), so a
  cycle is not queued behind other processes' time slices.
- :func:`single_threaded_blas` keeps the BLAS libraries (OpenBLAS, loaded by numpy and
  scipy) on the calling thread during the loop: their worker threads run at normal
  priority, and a SCHED_FIFO thread that waits for them waits for every process the
  OS runs first (priority inversion: rows that computed a new zero-order hold took
  50-130 ms instead of 1 ms, measured beside a busy loop).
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

__all__ = ["SPIN_S", "WorkCost", "collect_young", "quiet_gc", "realtime",
           "single_threaded_blas", "wait_until"]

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


def wait_until(deadline: float, wait: Callable[[float], object],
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


_BLAS_THREADS = ("openblas_{}_num_threads", "openblas_{}_num_threads64_",
                 "scipy_openblas_{}_num_threads", "scipy_openblas_{}_num_threads64_")


def _blas_libraries() -> list:
    """(get, set) of every OpenBLAS this process has loaded (Linux: /proc/self/maps)."""
    import ctypes  # only where the loop asks for it

    try:
        with open("/proc/self/maps") as maps:
            paths = sorted({ln.split()[-1] for ln in maps if "openblas" in ln.lower()})
    except OSError:
        return []
    found = []
    for path in paths:
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            continue
        for name in _BLAS_THREADS:
            get = getattr(lib, name.format("get"), None)
            put = getattr(lib, name.format("set"), None)
            if get is not None and put is not None:
                found.append((get, put))
                break
    return found


@contextlib.contextmanager
def single_threaded_blas() -> Iterator[None]:
    """One BLAS thread in the block (every OpenBLAS loaded), as many as before afterwards."""
    libs = [(get, put, get()) for get, put in _blas_libraries()]
    for _, put, _ in libs:
        put(1)
    try:
        yield
    finally:
        for _, put, n in libs:
            put(n)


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
