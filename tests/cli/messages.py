"""What a command tells a person on stderr. A long command also reports its progress
there (cli/progress.py); the one-line rule is for its message, so progress lines are
set apart first."""

from __future__ import annotations

import re

#: a plain progress line: ``LABEL:  45 %  12/64 runs, about 20 s left (9 s so far)``
PROGRESS_LINE = re.compile(r"^[\w -]+: +\d+ %.*(left|done|starting)")


def message_lines(stderr: str) -> list[str]:
    """stderr's lines without the progress lines."""
    return [ln for ln in stderr.strip().splitlines() if not PROGRESS_LINE.match(ln)]


def one_message(stderr: str, code: int, expected: int) -> str:
    """The command's one line, checked: the exit code expected, no traceback, one line."""
    lines = message_lines(stderr)
    assert code == expected, stderr
    assert "Traceback" not in stderr and len(lines) == 1, stderr
    return lines[0]
