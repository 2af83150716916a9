"""The error kinds every layer raises, and the exit code each one means.

A module raises the kind that describes what went wrong; only the command line turns a
kind into an exit code (`EXIT_CODES`), so the mapping is written once.
"""

from __future__ import annotations

import errno


class UserError(Exception):
    """A mistake in the user's input (file, key, option): one message, exit code 2."""


class CheckFailed(Exception):
    """A check that ran and failed (regression, divergence, rig fault): exit code 1."""


class SimulationDiverged(CheckFailed, RuntimeError):
    """A run left the range its model can mean: non-finite numbers or an engine warning
    on the rig, states beyond physical bounds on the linear model (exit code 1)."""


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


#: what to do about an operating-system error, by its errno
_OS_FIX = {
    errno.ENOSPC: "free space there or write elsewhere (--out)",
    errno.EDQUOT: "free space there or write elsewhere (--out)",
    errno.EFBIG: "the file system refuses a file that large: write elsewhere (--out)",
    errno.EIO: "check the disk, free space or write elsewhere (--out)",
    errno.EACCES: "choose a place you may write (--out)",
    errno.EPERM: "choose a place you may write (--out)",
    errno.EROFS: "the file system is read-only: choose another place (--out)",
    errno.EISDIR: "give the path of a file, not of a folder",
    errno.ENOTDIR: "a part of the path is a file, not a folder: choose another path",
    errno.EEXIST: "choose a path that does not exist yet",
    errno.ENAMETOOLONG: "choose a shorter path",
}


def describe_os_error(exc: OSError) -> str:
    """One line for an operating-system error: what failed (the file, when it names one),
    why, and what to do; a network error (an unreachable scheduler) is not called a write."""
    why = exc.strerror or " ".join(str(exc).split()) or type(exc).__name__
    if isinstance(exc, (ConnectionError, TimeoutError)) or exc.filename is None:
        fix = _OS_FIX.get(exc.errno)
        return f"{why}" + (f"; {fix}" if fix else "")
    fix = _OS_FIX.get(exc.errno, "check that path, or choose another (--out)")
    return f"{exc.filename}: {why}; {fix}"
