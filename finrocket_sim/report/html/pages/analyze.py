"""The pages of the linear analysis (``analyze``) and of the rig's linearization
(``linearize``), and the verdict of a page of files alone."""

from __future__ import annotations

from pathlib import Path

from finrocket_sim.core.outputs import MANIFEST, read_manifest

__all__ = ["verdict_analyze", "verdict_files"]


def verdict_analyze(folder: Path) -> str:
    preset = (read_manifest(folder) or {}).get("settings", {}).get("preset") or folder.name
    figures = [p.stem.replace("_", " ") for p in sorted(folder.glob("*.png"))]
    return f"preset {preset}: {', '.join(figures) or 'no figures'}"


def verdict_files(folder: Path) -> str:
    figures = sorted(p.name for p in folder.glob("*.png"))
    reports = sorted(p.name for p in folder.glob("*.json") if p.name != MANIFEST)
    what = ", ".join(reports + figures[:4]) or "no figures"
    return what if len(what) < 120 else what[:117] + "..."
