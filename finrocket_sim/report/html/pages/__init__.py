"""The page of one output folder, made from the files its command wrote.

Every figure a page states is read from the folder's files (``summary.json``, the CSVs,
the JSON reports, ``manifest.json``); nothing is recomputed. The plots are drawn from the
CSVs (long records decimated for display, `series.decimate`, which keeps every peak); the
PNG figures a command made are shown as they are where an interactive plot would add
nothing.

One builder per kind of output, chosen by the command named in the folder's manifest, in
one module per family (run.py: run and rig drive; compare.py: compare, rig replay and the
paper's table; sweep.py, design.py, identify.py, envelope.py; analyze.py: analyze and
linearize; regress.py), the pieces they share in common.py; every page ends with the inputs
that made the output (paths and SHA-256), the version and the command line, and the list
of files.
"""

from __future__ import annotations

import json
from pathlib import Path

from finrocket_sim.core.outputs import MANIFEST, read_manifest
from finrocket_sim.report.html.document import Page
from finrocket_sim.report.html.pages.analyze import (
    analyze_page,
    verdict_analyze,
    verdict_files,
    verdict_linearize,
)
from finrocket_sim.report.html.pages.common import REPORT, files_page, files_section, inputs_section
from finrocket_sim.report.html.pages.compare import compare_page, verdict_compare, verdict_paper
from finrocket_sim.report.html.pages.design import design_page, verdict_design
from finrocket_sim.report.html.pages.envelope import envelope_page, verdict_envelope
from finrocket_sim.report.html.pages.identify import identify_page, verdict_identify
from finrocket_sim.report.html.pages.regress import regress_page, verdict_regress
from finrocket_sim.report.html.pages.run import (
    DRIVE_FORMAT,
    drive_log_of,
    drive_page,
    run_page,
    verdict_drive,
    verdict_run,
)
from finrocket_sim.report.html.pages.sweep import sweep_page, verdict_sweep

__all__ = ["DRIVE_FORMAT", "REPORT", "build_drive_page", "build_page", "drive_log_of",
           "output_kind", "verdict"]


# -- what an output is -------------------------------------------------------------------
def output_kind(folder: Path) -> tuple[str, dict | None]:
    """(command, manifest) of an output folder: the command its manifest names; a sweep's
    folder (its own manifest of chunks) is ``sweep``; '' for a folder of neither."""
    man = read_manifest(folder)
    if man is not None:
        return str(man.get("command", "")), man
    try:
        doc = json.loads((folder / MANIFEST).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return "", None
    if isinstance(doc, dict) and "sweep" in doc and (folder / "summary.json").is_file():
        return "sweep", None
    return "", None


def verdict(folder: Path, command: str) -> str:
    """One line saying what the output found (the index and the page's header)."""
    try:
        if command == "rig drive":
            return verdict_drive(folder)
        return _VERDICTS.get(command, verdict_files)(folder)
    except (KeyError, TypeError, ValueError, AttributeError, IndexError):
        return "(its summary could not be read)"


_VERDICTS = {"run": verdict_run, "compare": verdict_compare, "rig replay": verdict_compare,
             "compare --paper": verdict_paper, "sweep": verdict_sweep,
             "design": verdict_design, "envelope": verdict_envelope,
             "identify": verdict_identify, "analyze": verdict_analyze,
             "linearize": verdict_linearize, "regress": verdict_regress,
             "sweep --only": verdict_run}


_BUILDERS = {"run": run_page, "compare": compare_page, "rig replay": compare_page,
             "sweep": sweep_page, "design": design_page, "envelope": envelope_page,
             "identify": identify_page, "analyze": analyze_page, "regress": regress_page,
             "sweep --only": run_page}

TITLES = {"run": "Run", "compare": "Comparison", "rig replay": "Rig replay",
          "compare --paper": "The paper's numbers against the models", "sweep": "Sweep",
          "design": "Controller design", "identify": "Identification",
          "envelope": "Fidelity envelope", "analyze": "Linear analysis",
          "linearize": "Linearization of the rig", "regress": "Regression check",
          "sweep --only": "One run of a sweep"}


def build_drive_page(summary_file: Path) -> Page:
    """The page of a ``rig drive`` run: its summary (timing, link) and its log."""
    page = Page(f"Rig drive: {drive_log_of(summary_file).name}", verdict_drive(summary_file))
    drive_page(page, summary_file)
    return page


def build_page(folder: Path, command: str | None = None, *,
               script_href: str | None = None, index_href: str | None = None) -> Page:
    """The page of an output folder (``command``: as its manifest will say; read from the
    manifest when None)."""
    folder = Path(folder)
    man = read_manifest(folder)
    if command is None:
        command = output_kind(folder)[0]
    title = f"{TITLES.get(command, command or 'Output')}: {_display_name(folder)}"
    page = Page(title, verdict(folder, command))
    _BUILDERS.get(command, files_page)(page, folder, man)
    inputs_section(page, folder, man)
    files_section(page, folder, man)
    return page


def _display_name(folder: Path) -> str:
    name = folder.name
    if ".partial-" in name:  # a staging folder: the final name
        name = name[1:name.index(".partial-")]
    return name
