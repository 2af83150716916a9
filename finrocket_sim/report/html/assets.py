"""The plotting script the pages load: plotly.js from the plotly package's wheel, one copy
per output tree.

Outputs under a folder named ``out`` (the default layout ``out/<command>/<name>``, or
``--out out/<name>``) share ``out/plotly.min.js``; an output anywhere else holds its own
copy, so that its page works wherever the folder is opened. The copy is rewritten only
when its bytes differ from the installed plotly's, under a temporary name renamed into
place (a page opened meanwhile sees the old script or the new one, never half of one).
"""

from __future__ import annotations

import importlib.util
import os
from pathlib import Path

__all__ = ["SCRIPT", "install_script", "plotly_js", "tree_root"]

#: the script's file name beside the pages
SCRIPT = "plotly.min.js"
#: the folder name that marks an output tree (the commands' default: out/<command>/<name>)
TREE = "out"


def plotly_js() -> Path:
    """plotly.min.js as the installed plotly package ships it (found without importing
    plotly, which would load pandas-like machinery the pages do not need)."""
    spec = importlib.util.find_spec("plotly")
    if spec is None or not spec.submodule_search_locations:
        raise FileNotFoundError("the plotly package is not installed (pip install plotly)")
    path = Path(next(iter(spec.submodule_search_locations))) / "package_data" / SCRIPT
    if not path.is_file():
        raise FileNotFoundError(f"{path}: the plotly package ships no {SCRIPT}")
    return path


def tree_root(final: Path) -> Path | None:
    """The output tree an output folder belongs to: its parent or grandparent named
    ``out``; None for an output elsewhere."""
    final = Path(os.path.abspath(final))
    for up in (final.parent, final.parent.parent):
        if up.name == TREE:
            return up
    return None


def install_script(folder: Path) -> Path:
    """Put the plotting script in ``folder`` unless the same bytes are there already."""
    source = plotly_js()
    target = Path(folder) / SCRIPT
    data = source.read_bytes()
    try:
        if target.stat().st_size == len(data) and target.read_bytes() == data:
            return target
    except OSError:
        pass
    tmp = target.with_name(f".{SCRIPT}.tmp-{os.getpid()}")
    tmp.write_bytes(data)
    os.replace(tmp, target)
    return target
