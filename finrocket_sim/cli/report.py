"""The ``finrocket-sim report`` sub-command, and the page every output gets.

    finrocket-sim report [OUT]

(Re)builds ``report.html`` in every output folder under OUT (default ``out``), puts the
plotting scripts at OUT/bokeh.min.js and OUT/bokeh-api.min.js (BokehJS) and writes
OUT/index.html: one row per output with its command, name, date, inputs and a one-line
verdict (docs/report.md). OUT may be one
output folder: its page alone is rebuilt.

Every command that writes an output folder gets its page in the same staging folder and
the same swap (`finrocket_sim.core.outputs.OutputFolder.finishers`): `pages_for_outputs`
installs the finisher for the length of one command, as the entry point runs it.

Exit codes: 0 done; 2 OUT is not a folder, or holds no output.
"""

from __future__ import annotations

import contextlib
import sys
from pathlib import Path

from finrocket_sim.cli.common import with_examples
from finrocket_sim.core.errors import UserError
from finrocket_sim.core.outputs import OutputFolder

__all__ = ["pages_for_outputs", "register", "run", "write_report_page"]


def register(subparsers):
    """Add the ``report`` sub-command to the CLI's sub-parsers."""
    sp = subparsers.add_parser(
        "report", help="(re)build the HTML page of every output and the index",
        description="Rebuild report.html in every output folder under OUT and write "
                    "OUT/index.html linking them (command, name, date, inputs, verdict).")
    sp.add_argument("out", nargs="?", default="out",
                    help="the output tree (default: out)")
    return with_examples(
        sp,
        "finrocket-sim report",
        "finrocket-sim report out/run")


def run(args) -> int:
    root = Path(args.out)
    if not root.is_dir():
        raise UserError(f"{root}: no such folder; give the folder the commands wrote "
                        "their outputs under (default out)")
    # the page builder (numpy): only when the command runs
    from finrocket_sim.report.html import find_outputs, output_kind, rebuild

    if not output_kind(root)[0] and not find_outputs(root):
        raise UserError(f"{root}: holds no output of finrocket-sim (no folder with a "
                        "manifest.json); run a command first, e.g. `make paper`")
    index, pages = rebuild(root)
    for page in pages:
        print(f"wrote {page}")
    if index is not None:
        print(f"wrote {index}")
    return 0


def write_report_page(staging: Path, command: str) -> None:
    """The finisher: ``report.html`` in a command's staging folder. A page that cannot be
    built never costs the command its output: the reason goes to stderr in one line and
    the output is committed without a page (``finrocket-sim report`` builds it later)."""
    from finrocket_sim.report.html import write_page

    try:
        write_page(staging, command)
    except Exception as exc:  # noqa: BLE001 - the data matter more than their page
        (Path(staging) / "report.html").unlink(missing_ok=True)
        print(f"finrocket-sim: warning: report.html not written ({type(exc).__name__}: "
              f"{exc}); the command's files are; `finrocket-sim report` builds it",
              file=sys.stderr)


@contextlib.contextmanager
def pages_for_outputs():
    """Every OutputFolder committed inside the block gets its page."""
    OutputFolder.finishers.append(write_report_page)
    try:
        yield
    finally:
        OutputFolder.finishers.remove(write_report_page)
