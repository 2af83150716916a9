"""The repository itself: no build artefacts or large files are tracked, the README is short.

The tracked files are read with `git ls-files` in the checkout this test file lives in; the
git checks are skipped where there is no git or the directory is not a git checkout (an
unpacked source archive, say).
"""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

#: the largest tracked file allowed outside docs/ (figures live there)
MAX_FILE_BYTES = 200 * 1024
#: the README is the entry point; the rest of the documentation is under docs/
MAX_README_BYTES = 8192
#: wheels, source archives and eggs are build outputs, never sources
ARCHIVE_SUFFIXES = (".whl", ".tar.gz", ".tgz", ".zip", ".egg")


def _tracked_files() -> list[str]:
    """Paths (relative to the repository root) of every file git tracks."""
    if shutil.which("git") is None:
        pytest.skip("git is not installed")
    try:
        inside = subprocess.run(["git", "rev-parse", "--show-toplevel"], cwd=ROOT,
                                capture_output=True, text=True, timeout=60)
    except OSError as exc:
        pytest.skip(f"git cannot be run: {exc}")
    if inside.returncode != 0 or Path(inside.stdout.strip()).resolve() != ROOT:
        pytest.skip(f"{ROOT} is not the root of a git checkout")
    listed = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True,
                            timeout=60, check=True)
    return [p for p in listed.stdout.decode("utf-8", "surrogateescape").split("\0") if p]


def test_no_large_tracked_file_outside_docs():
    too_large = []
    for rel in _tracked_files():
        if rel.startswith("docs/"):
            continue
        path = ROOT / rel
        if path.is_file() and not path.is_symlink():  # a deletion not yet committed
            size = path.stat().st_size
            if size > MAX_FILE_BYTES:
                too_large.append(f"{rel} ({size} bytes)")
    assert not too_large, (f"tracked files over {MAX_FILE_BYTES} bytes outside docs/: "
                           + ", ".join(too_large))


def test_no_wheel_or_archive_tracked():
    archives = [rel for rel in _tracked_files() if rel.lower().endswith(ARCHIVE_SUFFIXES)]
    assert not archives, ("wheels or archives are tracked (build outputs; the build takes "
                          "its tools from pyproject.toml's build-system requires): "
                          + ", ".join(archives))


def test_readme_is_short():
    size = (ROOT / "README.md").stat().st_size
    assert size <= MAX_README_BYTES, (f"README.md is {size} bytes, more than "
                                      f"{MAX_README_BYTES}: move the details into docs/")
