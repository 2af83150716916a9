"""JSON output of results that hold numpy values (reports, summaries, tables)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np


def json_default(o):
    """`json.dumps` default: numpy arrays to lists, numpy scalars to Python numbers, paths to
    text."""
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (np.floating, np.integer, np.bool_)):
        return o.item()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def dumps(obj, **kwargs) -> str:
    """`json.dumps` with numpy values converted."""
    return json.dumps(obj, default=json_default, **kwargs)


def write_json(path: str | Path, obj) -> Path:
    """Write obj as indented JSON (trailing newline) to path."""
    path = Path(path)
    path.write_text(dumps(obj, indent=2) + "\n")
    return path


def read_json(path: str | Path):
    """The JSON document in path (a file this project wrote)."""
    return json.loads(Path(path).read_text())
