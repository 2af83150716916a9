"""What the command modules share: argument types and the out-folder check. Only the
standard library and core are imported here: registering a parser must stay cheap."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from finrocket_sim.core.errors import CheckFailed, UserError

__all__ = ["CheckFailed", "UserError", "choice_list", "ensure_out_dir", "positive_float",
           "positive_int"]


def ensure_out_dir(path: str | Path) -> Path:
    """Create an output folder before any work is done; UserError if it cannot be one."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise UserError(f"--out {path} is an existing file, not a folder; choose a folder")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserError(f"--out {path}: cannot create the folder ({exc.strerror}); choose a "
                        "writable folder") from None
    return path


def positive_int(text: str) -> int:
    """argparse type: an integer > 0."""
    try:
        v = int(text)
    except ValueError:
        v = 0
    if v <= 0:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text!r}")
    return v


def positive_float(text: str) -> float:
    """argparse type: a finite number > 0."""
    try:
        v = float(text)
    except ValueError:
        v = math.nan
    if not (v > 0 and math.isfinite(v)):
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text!r}")
    return v


def choice_list(text: str, allowed, what: str) -> list[str]:
    """A comma-separated list of names from `allowed`, duplicates dropped, order kept."""
    names = [s.strip() for s in text.split(",") if s.strip()]
    bad = [n for n in names if n not in allowed]
    if not names or bad:
        raise argparse.ArgumentTypeError(
            f"unknown {what} {', '.join(bad) or '(none)'}; choose from "
            f"{', '.join(allowed)}, comma-separated")
    return list(dict.fromkeys(names))
