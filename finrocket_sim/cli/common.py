"""What the command modules share: argument types and the out-folder check. Only the
standard library and core are imported here: registering a parser must stay cheap."""

from __future__ import annotations

import argparse
import math
import os
from pathlib import Path

from finrocket_sim.core.errors import CheckFailed, UserError
from finrocket_sim.core.outputs import check_replaceable

__all__ = ["AIR_SPEED_M_S", "SEED_MAX", "CheckFailed", "OneLineParser", "UserError",
           "check_range", "choice_list", "ensure_out_dir", "in_range", "positive_float",
           "positive_int", "writable_file"]

#: tunnel air speed [m/s]: above 0, at most ~Mach 0.3 where the models' incompressible
#: aerodynamics stop holding (the paper's rig runs near 13 m/s)
AIR_SPEED_M_S = (0.0, 100.0)
#: largest seed numpy's generators take from one 32-bit word (every seed here is one)
SEED_MAX = 2**32 - 1


#: the --preset and --config help every command that takes them shows
PRESET_HELP = "parameter preset: a name (paper) or a .yaml path (default paper)"


def config_help(default: str) -> str:
    return ("rig configuration: ideal (the linear model's assumptions) or rig (friction, "
            f"servos, IMU) (default {default})")


def add_preset_option(parser) -> None:
    """``--preset``: the parameter preset every model-building command takes."""
    parser.add_argument("--preset", default="paper", help=PRESET_HELP)


def add_config_option(parser, default: str) -> None:
    """``--config``: the rig configuration (ideal or rig)."""
    from finrocket_sim.core.names import CONFIGS

    parser.add_argument("--config", default=default, choices=CONFIGS,
                        help=config_help(default))


class _ExamplesFormatter(argparse.HelpFormatter):
    """argparse's formatter, but the examples block is printed line for line."""

    def _fill_text(self, text, width, indent):
        if text.startswith("examples:"):
            return "".join(indent + line for line in text.splitlines(keepends=True))
        return super()._fill_text(text, width, indent)


def with_examples(parser: argparse.ArgumentParser, *commands: str) -> argparse.ArgumentParser:
    """End a sub-command's --help with command lines that work from the repository root
    (each is parsed by tests/cli/test_cli_help.py)."""
    parser.formatter_class = _ExamplesFormatter
    parser.epilog = "examples:\n" + "\n".join(f"  {c}" for c in commands)
    return parser


class OneLineParser(argparse.ArgumentParser):
    """argparse, but a usage mistake is one line on stderr (exit 2), like every other
    user error of the command line, naming where the full usage is."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _num(v: float) -> str:
    return f"{v:g}"


def in_range(lo: float | None = None, hi: float | None = None, *, integer: bool = False,
             lo_open: bool = False, unit: str = ""):
    """argparse type: a finite number (an integer with ``integer``) in [lo, hi]
    (``lo_open``: lo itself excluded). The message states the range the check accepts."""
    def parse(text: str):
        try:
            v = int(text) if integer else float(text)
        except ValueError:
            v = None
        if v is None or not _within(v, lo, hi, lo_open):
            raise argparse.ArgumentTypeError(
                f"must be {_allowed(lo, hi, integer, lo_open, unit)}, got {text!r}")
        return v

    parse.__name__ = "integer" if integer else "number"  # argparse names the type with it
    return parse


def _within(v, lo, hi, lo_open) -> bool:
    if not math.isfinite(v):
        return False
    if lo is not None and not (v > lo if lo_open else v >= lo):
        return False
    return hi is None or v <= hi


def _allowed(lo, hi, integer, lo_open, unit) -> str:
    unit_s = f" {unit}" if unit else ""
    kind = "an integer" if integer else "a number"
    if lo is not None and hi is not None:
        return (f"{kind} > {_num(lo)} and <= {_num(hi)}{unit_s}" if lo_open
                else f"{kind} from {_num(lo)} to {_num(hi)}{unit_s}")
    if lo is not None:
        return f"{kind} {'>' if lo_open else '>='} {_num(lo)}{unit_s}"
    return f"{kind} <= {_num(hi)}{unit_s}"


def check_range(option: str, value, lo: float | None = None, hi: float | None = None, *,
                integer: bool = False, lo_open: bool = False, unit: str = "") -> None:
    """The run-time form of `in_range` for an option already parsed: UserError (exit 2)
    naming the option and the range it accepts. None (an option not given) passes."""
    if value is None or _within(value, lo, hi, lo_open):
        return
    raise UserError(f"{option} {value:g}: must be {_allowed(lo, hi, integer, lo_open, unit)}")


def writable_file(path: str | Path, option: str) -> Path:
    """Check, before any work, that a file can be created at path (a video, a log): its
    folder exists or can be made, it is not a folder, and a file can be written there."""
    path = check_replaceable(path, option)
    parent = path.parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserError(f"{option} {path}: cannot create the folder {parent} "
                        f"({exc.strerror}); choose a writable place") from None
    probe = parent / f".{path.name}.probe-{os.getpid()}"
    try:
        probe.touch()
        probe.unlink()
    except OSError as exc:
        raise UserError(f"{option} {path}: cannot write in {parent} ({exc.strerror}); "
                        "choose a writable place") from None
    if path.exists() and not os.access(path, os.W_OK):
        raise UserError(f"{option} {path}: the existing file is read-only; choose another "
                        "name")
    return path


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
