"""The `finrocket-sim` entry point: the parser made of the command modules, and the one
place where an error kind becomes an exit code.

A command is a module of this package with ``register(subparsers) -> parser`` (add its
sub-parser, nothing heavy imported) and ``run(args) -> int``; adding a command is that
module plus one entry in `COMMANDS`.

Exit codes: 0 success, 1 a failed check (a regression, a diverged run, a rig fault),
2 a user mistake (bad preset, scenario or option), 3 no display to render with, 130
Ctrl-C, 143 SIGTERM; every error is one message line, never a traceback.
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading
import warnings

from finrocket_sim.cli import (
    analyze,
    bench,
    compare,
    design,
    env,
    envelope,
    identify,
    linearize,
    model,
    params,
    regress,
    report,
    rig,
    run,
    sweep,
    synth_log,
)
from finrocket_sim.cli.common import OneLineParser
from finrocket_sim.cli.gl_setting import settle_gl_setting
from finrocket_sim.core.errors import describe_os_error, exit_code
from finrocket_sim.core.version import __version__

#: every sub-command, in the order `--help` lists them
COMMANDS = (params, analyze, linearize, bench, run, design, compare, synth_log, envelope, sweep,
            identify, env, model, regress, report, rig)

EXIT_INTERRUPTED = 130  # 128 + SIGINT
EXIT_TERMINATED = 143  # 128 + SIGTERM


class Terminated(Exception):
    """SIGTERM arrived while a command ran (raised by the handler `main` installs)."""


def build_parser() -> argparse.ArgumentParser:
    ap = OneLineParser(
        prog="finrocket-sim",
        description="Cross-check simulator for a four-fin rocket on a 3-axis gimbal.")
    ap.add_argument("--version", action="version", version=f"finrocket-sim {__version__}")
    sub = ap.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for command in COMMANDS:
        command.register(sub).set_defaults(run=command.run)
    _name_every_parser(ap)
    return ap


def _name_every_parser(parser: argparse.ArgumentParser) -> None:
    """Let each (sub-)parser record its name, so that an unknown option is reported by
    the sub-command it was given to (the deepest parser's default wins)."""
    parser.set_defaults(usage_prog=parser.prog)
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for child in action.choices.values():
                _name_every_parser(child)


def exit_status(exc: BaseException) -> int | None:
    """Report an error a command raised on stderr and return its exit code; None for an
    error that is not the user's nor a failed check (a bug: let its traceback show)."""
    code = exit_code(exc)
    if code is not None:
        kind = "check failed" if code == 1 else "error"
        message = f"{kind}: {exc}"
    elif isinstance(exc, OSError):  # a file, a disk or a network the command needed failed
        code = 2
        message = f"error: {describe_os_error(exc)}"
    elif isinstance(exc, KeyboardInterrupt):
        code, message = EXIT_INTERRUPTED, "interrupted"
    elif isinstance(exc, Terminated):
        code, message = EXIT_TERMINATED, "terminated"
    else:
        return None
    print(f"finrocket-sim: {message}", file=sys.stderr)
    return code


def _on_sigterm(signum, frame):
    raise Terminated


def _show_warning(message, category, filename, lineno, file=None, line=None):
    """A warning of ours (something skipped in the user's input) as one line on stderr;
    anyone else's warning as Python prints it."""
    if issubclass(category, UserWarning) and category.__module__.startswith("finrocket_sim"):
        print(f"finrocket-sim: warning: {message}", file=sys.stderr)
    else:
        _python_show_warning(message, category, filename, lineno, file, line)


_python_show_warning = warnings.showwarning


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args, unknown = parser.parse_known_args(argv)
    if unknown:
        prog = getattr(args, "usage_prog", parser.prog)
        parser.exit(2, f"{prog}: error: unrecognized arguments: {' '.join(unknown)} "
                       f"(see {prog} --help)\n")
    warnings.showwarning = _show_warning
    # signal handlers can be set from the main thread only (a test may call main elsewhere)
    in_main_thread = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, _on_sigterm) if in_main_thread else None
    try:
        settle_gl_setting(renders=bool(getattr(args, "video", None)))
        with report.pages_for_outputs():  # every output folder gets its report.html
            return args.run(args)
    except (Exception, KeyboardInterrupt) as exc:
        code = exit_status(exc)
        if code is None:
            raise
        return code
    finally:
        warnings.showwarning = _python_show_warning
        if in_main_thread:
            signal.signal(signal.SIGTERM, previous or signal.SIG_DFL)
