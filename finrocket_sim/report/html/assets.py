"""The plotting scripts the pages load: BokehJS (``bokeh.min.js`` and its plotting API,
``bokeh-api.min.js``) from the bokeh package's wheel, one copy per output tree.

Outputs under a folder named ``out`` (the default layout ``out/<command>/<name>``, or
``--out out/<name>``) share ``out/bokeh.min.js`` and ``out/bokeh-api.min.js``; an output
anywhere else holds its own copies, so that its page works wherever the folder is opened.
A copy is rewritten only when its bytes differ from the installed bokeh's, under a
temporary name renamed into place (a page opened meanwhile sees the old script or the new
one, never half of one).
"""

from __future__ import annotations

import importlib.util
import os
from pathlib import Path

__all__ = ["SCRIPT", "SCRIPTS", "bokeh_js", "install_script", "tree_root"]

#: the scripts' file names beside the pages, in the order they run (the library, then its
#: plotting API: Bokeh.Plotting.figure and show)
SCRIPTS = ("bokeh.min.js", "bokeh-api.min.js")
#: the one a page names (the others lie beside it)
SCRIPT = SCRIPTS[0]
#: the folder name that marks an output tree (the commands' default: out/<command>/<name>)
TREE = "out"


def bokeh_js(name: str = SCRIPT) -> Path:
    """One of SCRIPTS as the installed bokeh package ships it (found without importing
    bokeh, which the pages do not need in Python)."""
    spec = importlib.util.find_spec("bokeh")
    if spec is None or not spec.submodule_search_locations:
        raise FileNotFoundError("the bokeh package is not installed (pip install bokeh)")
    path = (Path(next(iter(spec.submodule_search_locations))) / "server" / "static" / "js"
            / name)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: the bokeh package ships no {name}")
    return path


def tree_root(final: Path) -> Path | None:
    """The output tree an output folder belongs to: its parent or grandparent named
    ``out``; None for an output elsewhere."""
    final = Path(os.path.abspath(final))
    for up in (final.parent, final.parent.parent):
        if up.name == TREE:
            return up
    return None


def install_script(folder: Path) -> list[Path]:
    """Put the plotting scripts in ``folder`` unless the same bytes are there already."""
    written = []
    for name in SCRIPTS:
        data = bokeh_js(name).read_bytes()
        target = Path(folder) / name
        written.append(target)
        try:
            if target.stat().st_size == len(data) and target.read_bytes() == data:
                continue
        except OSError:
            pass
        tmp = target.with_name(f".{name}.tmp-{os.getpid()}")
        tmp.write_bytes(data)
        os.replace(tmp, target)
    return written
