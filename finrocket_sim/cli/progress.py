"""Progress of a long command on stderr, with the time left.

On a terminal: one line redrawn in place (``  sweep [#####.....]  45 %  12/64 runs,
about 20 s left``) at most every 0.1 s. Elsewhere (a pipe, a log, CI): the same text as
plain lines: the first once the work has run ``first_s`` (or at once, for work that is
never quick), then at most one every ``every_s`` seconds, so a piped long command shows it
is alive within seconds and a log does not fill with progress. The time left assumes the
rest goes at the pace so far.
"""

from __future__ import annotations

import math
import sys
import time

__all__ = ["Progress", "duration_text"]


def duration_text(seconds: float) -> str:
    """A duration as a person reads it: ``45 s``, ``3.5 min``, ``1.2 h``."""
    if not math.isfinite(seconds):
        return "?"
    if seconds < 90:
        return f"{seconds:.0f} s"
    if seconds < 5400:
        return f"{seconds / 60:.1f} min"
    return f"{seconds / 3600:.1f} h"


class Progress:
    """Report work done: `fraction` (0..1) or `count` (done of total); `stage` for a
    named step; `close` ends a redrawn line.

    Args:
        label: What is running (``run nonlinear``, ``sweep``).
        unit: What `count` counts (``runs``, ``points``), for the line.
        stream: Where to write (default stderr).
        every_s: Seconds between plain lines when the stream is not a terminal.
        first_s: Seconds before the first line (quick work shows none).
        says_start: Show a report of 0 at once (for work that is never quick: a sweep).
    """

    def __init__(self, label: str, *, unit: str = "", stream=None, every_s: float = 5.0,
                 first_s: float = 1.0, width: int = 24, says_start: bool = False) -> None:
        self.stream = sys.stderr if stream is None else stream
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.label, self.unit, self.width = label, unit, width
        self.every, self.first = every_s, first_s
        self.t0 = time.monotonic()
        self.last = -math.inf
        self.drawn = False
        self.says_start = says_start

    def __call__(self, fraction: float) -> None:
        """Progress as a fraction (the callback the runs layer takes)."""
        self._report(fraction, "")

    def count(self, done: int, total: int, *_ignored) -> None:
        """Progress as a count (extra arguments, such as elapsed seconds, are ignored)."""
        unit = f" {self.unit}" if self.unit else ""
        self._report(done / total if total else 1.0, f"  {done}/{total}{unit}")

    def counter(self, total: int):
        """A callback for one more unit of work done (its arguments ignored), counted out
        of total; the count of none is reported at once, so that a piped command shows it
        is alive from the start."""
        done = [0]

        def one_more(*_ignored) -> None:
            done[0] += 1
            self.count(done[0], total)

        self.count(0, total)
        return one_more

    def stage(self, text: str) -> None:
        """A named step of the work, always shown (one line each)."""
        self._end_line()
        self.stream.write(f"{self.label}: {text}\n")
        self.stream.flush()

    def close(self) -> None:
        self._end_line()

    def _report(self, fraction: float, counted: str) -> None:
        now = time.monotonic()
        f = min(max(float(fraction), 0.0), 1.0)
        elapsed = now - self.t0
        starting = self.says_start and f == 0.0 and self.last == -math.inf
        if not starting and (elapsed < self.first or (
                now - self.last < (0.1 if self.tty else self.every) and f < 1.0)):
            return
        if not self.tty and f >= 1.0 and not self.drawn:
            return  # work done before the first line was due: nothing to tell
        self.last = now
        left = "done" if f >= 1.0 else (
            f"about {duration_text(elapsed * (1 - f) / f)} left" if f > 0 else "starting")
        text = f"{100 * f:3.0f} %{counted}, {left} ({duration_text(elapsed)} so far)"
        if self.tty:
            n = int(round(f * self.width))
            self.stream.write(f"\r{self.label} [{'#' * n}{'.' * (self.width - n)}] {text}")
        else:
            self.stream.write(f"{self.label}: {text}\n")
        self.stream.flush()
        self.drawn = True

    def _end_line(self) -> None:
        if self.tty and self.drawn:
            self.stream.write("\n")
            self.stream.flush()
            self.drawn = False
