"""The error kinds every layer raises, and the exit code each one means.

A module raises the kind that describes what went wrong; only the command line turns a
kind into an exit code (`EXIT_CODES`), so the mapping is written once.
"""

from __future__ import annotations


class UserError(Exception):
    """A mistake in the user's input (file, key, option): one message, exit code 2."""


class CheckFailed(Exception):
    """A check that ran and failed (regression, divergence, rig fault): exit code 1."""


class NoDisplay(Exception):
    """No working OpenGL backend for offscreen rendering: exit code 3."""


#: exit code of each error kind (the most specific class listed first wins)
EXIT_CODES: tuple[tuple[type[BaseException], int], ...] = (
    (NoDisplay, 3),
    (UserError, 2),
    (CheckFailed, 1),
)


def exit_code(exc: BaseException) -> int | None:
    """The exit code of an error kind, None for an error that is not one of ours."""
    for kind, code in EXIT_CODES:
        if isinstance(exc, kind):
            return code
    return None
