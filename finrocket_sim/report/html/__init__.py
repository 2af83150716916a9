"""HTML pages of the outputs: ``report.html`` in every output folder and ``index.html``
over an output tree, made from the files the commands wrote (docs/report.md).

    write_page(folder, command)   the page of one output (also its staging folder)
    rebuild(root)                 every page under an output tree, and its index
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

from finrocket_sim.core import jsonio
from finrocket_sim.core.outputs import MANIFEST, read_manifest, sha256_of
from finrocket_sim.report.html.assets import SCRIPT, SCRIPTS, install_script, tree_root
from finrocket_sim.report.html.document import Page, cell, link_cell
from finrocket_sim.report.html.pages import (
    DRIVE_FORMAT,
    REPORT,
    build_drive_page,
    build_page,
    drive_log_of,
    output_kind,
    verdict,
)
from finrocket_sim.report.html.pages.common import final_of, read_json

__all__ = ["INDEX", "REPORT", "find_outputs", "rebuild", "write_drive_page", "write_index",
           "write_page"]

#: the index's file name at the root of an output tree
INDEX = "index.html"


def write_page(folder: str | Path, command: str | None = None, *,
               root: Path | None = None) -> Path:
    """Write ``report.html`` in an output folder (or its staging folder) and make sure the
    plotting scripts are where the page looks for them: at the root of its output tree
    (``root``, else the ``out`` folder above it, `assets.tree_root`), or in the folder
    itself when it lies in no tree."""
    folder = Path(folder)
    final = final_of(folder)
    root = root if root is not None else tree_root(final)
    if root is None:
        install_script(folder)
        href, index = SCRIPT, None
    else:
        install_script(root)
        href = Path(os.path.relpath(root / SCRIPT, final)).as_posix()
        index = (Path(os.path.relpath(root / INDEX, final)).as_posix()
                 if (root / INDEX).is_file() else None)
    page = build_page(folder, command, script_href=href)
    links = [("all outputs", index)] if index else []
    return page.write(folder / REPORT, href, links)


def find_outputs(root: str | Path) -> list[tuple[Path, str]]:
    """(folder, command) of every output under an output tree, up to three folders down
    (``out/<command>/<name>``, ``out/<name>``, ``out/rig/<verb>/<name>``), and (summary
    file, ``rig drive``) of every drive run's ``LOG.summary.json`` there; hidden folders
    (another command's staging) are left out."""
    root = Path(root)
    found = []
    for path in sorted([*root.glob("*"), *root.glob("*/*"), *root.glob("*/*/*")]):
        rel = path.relative_to(root).parts
        if any(p.startswith(".") for p in rel):
            continue
        if path.is_file() and path.name.endswith(".summary.json"):
            doc = read_json(path)
            if isinstance(doc, dict) and doc.get("format") == DRIVE_FORMAT:
                found.append((path, "rig drive"))
            continue
        if not path.is_dir() or not (path / MANIFEST).is_file():
            continue
        command, _ = output_kind(path)
        if command:
            found.append((path, command))
    return found


def drive_page_path(summary_file: Path) -> Path:
    """Where a drive run's page goes: ``LOG.report.html`` beside the log."""
    return summary_file.with_name(drive_log_of(summary_file).name + ".report.html")


def write_drive_page(summary_file: Path, root: Path | None = None) -> Path:
    """The page of a ``rig drive`` run beside its log: the scripts at the root of its
    output tree (``root``, else the ``out`` folder above the log), or beside the log when
    it lies in no tree."""
    summary_file = Path(summary_file)
    root = root if root is not None else tree_root(summary_file.parent / "log")
    links = []
    if root is None:
        install_script(summary_file.parent)
        href = SCRIPT
    else:
        install_script(root)
        href = Path(os.path.relpath(root / SCRIPT, summary_file.parent)).as_posix()
        if (root / INDEX).is_file():
            links = [("all outputs",
                      Path(os.path.relpath(root / INDEX, summary_file.parent)).as_posix())]
    return build_drive_page(summary_file).write(drive_page_path(summary_file), href, links)


def _relist(folder: Path, name: str) -> None:
    """Update the entry of ``name`` in a finished output's manifest (bytes, SHA-256),
    leaving every other field as the command wrote it; a sweep's own manifest (chunks) is
    not of that format and is left alone."""
    man = read_manifest(folder)
    if man is None or not man.get("complete"):
        return
    path = folder / name
    entry = {"name": name, "bytes": path.stat().st_size, "sha256": sha256_of(path)}
    files = [f for f in man.get("files", []) if f.get("name") != name] + [entry]
    man["files"] = sorted(files, key=lambda f: f["name"])
    tmp = folder / f".{MANIFEST}.tmp"
    tmp.write_text(jsonio.dumps(man, indent=2) + "\n", encoding="utf-8")
    os.replace(tmp, folder / MANIFEST)


def rebuild(root: str | Path) -> tuple[Path | None, list[Path]]:
    """Rebuild every output's page under ``root`` (the script at the root) and the index;
    (index path, page paths). A root that is one output itself gets its page alone, its
    script where a command would put it (no index: it is no tree)."""
    root = Path(root)
    if output_kind(root)[0]:
        page = write_page(root)
        _relist(root, REPORT)
        for name in SCRIPTS:
            if (root / name).is_file():
                _relist(root, name)
        return None, [page]
    outputs = find_outputs(root)
    install_script(root)
    write_index(root, outputs)  # first: the pages link to it
    pages = []
    for folder, command in outputs:
        if command == "rig drive":
            pages.append(write_drive_page(folder, root))
            continue
        pages.append(write_page(folder, command, root=root))
        _relist(folder, REPORT)
    return root / INDEX, pages


def _date(folder: Path, man: dict | None) -> str:
    if man and man.get("written_utc"):
        return str(man["written_utc"])
    try:
        stamp = (folder / "summary.json").stat().st_mtime
    except OSError:
        return "-"
    return time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime(stamp))


def _source_of(folder: Path) -> str | None:
    try:
        return json.loads((folder / "summary.json").read_text(encoding="utf-8")).get("source")
    except (OSError, ValueError, AttributeError):
        return None


def write_index(root: str | Path, outputs: list[tuple[Path, str]]) -> Path:
    """``index.html`` at the root of an output tree: one row per output (command, name,
    date, inputs, a one-line verdict), linking each output's page."""
    root = Path(root)
    page = Page(f"Outputs under {root.resolve().name}/",
                f"{len(outputs)} output{'s' if len(outputs) != 1 else ''}")
    rows = []
    for folder, command in outputs:
        if command == "rig drive":
            doc = read_json(folder) or {}
            rel = drive_page_path(folder).relative_to(root).as_posix()
            rows.append([cell(command), link_cell(drive_log_of(folder).name, rel),
                         cell(str(doc.get("started_utc", "-")), "n"),
                         cell(Path(str(doc.get("scenario", "-"))).name),
                         cell(verdict(folder, command))])
            continue
        man = read_manifest(folder)
        rel = folder.relative_to(root).as_posix()
        inputs = [f"{Path(e.get('path', '')).name} ({e.get('sha256', '?')[:12]})"
                  for e in (man or {}).get("inputs", [])]
        if man is None:  # a sweep's folder: its summary names the sweep file
            source = _source_of(folder)
            inputs = [Path(source).name] if source else []
        rows.append([cell(command), link_cell(rel, f"{rel}/{REPORT}"),
                     cell(_date(folder, man), "n"), cell("; ".join(inputs) or "-"),
                     cell(verdict(folder, command))])
    page.table(["command", "output", "written (UTC)", "inputs (SHA-256)", "verdict"], rows,
               sortable=True)
    page.text(f"Regenerate with: finrocket-sim report {root}", "note")
    return page.write(root / INDEX, None)
