"""The package's layers: imports flow one way, from the bottom up.

Every import of the package's own modules, at module level or inside a function, is read
from the source (AST), so a lazy import cannot hide an upward dependency.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

#: bottom to top; a module may import its own layer and the ones before it (docs/
#: development.md). The package face (__init__, __main__) sits on top of all.
LAYERS = ("core", "params", "linear", "nonlinear", "control", "io", "compare", "runs", "ident",
          "envs", "report", "rig", "cli")

PACKAGE = Path(__file__).resolve().parents[1] / "finrocket_sim"


def _layer(dotted: str) -> str | None:
    """The layer of a dotted module name inside the package (None for the package face)."""
    parts = dotted.split(".")
    if parts[0] != "finrocket_sim":
        raise ValueError(dotted)
    return parts[1] if len(parts) > 1 and parts[1] in LAYERS else None


def _module_name(path: Path) -> str:
    rel = path.relative_to(PACKAGE.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _is_module(dotted: str) -> bool:
    base = PACKAGE.parent.joinpath(*dotted.split("."))
    return base.with_suffix(".py").is_file() or (base / "__init__.py").is_file()


def _imports(path: Path) -> list[tuple[int, str]]:
    """(line, imported module) for every import of the package in a file."""
    tree = ast.parse(path.read_text(), filename=str(path))
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:  # relative imports are not used in this package
                found.append((node.lineno, "<relative>"))
            elif node.module:
                # `from finrocket_sim.x import y` may name a submodule y
                subs = [(node.lineno, f"{node.module}.{a.name}") for a in node.names
                        if _is_module(f"{node.module}.{a.name}")]
                if len(subs) < len(node.names):  # names defined in the module itself
                    found.append((node.lineno, node.module))
                found += subs
    return [(line, m) for line, m in found if m == "<relative>" or m.split(".")[0] ==
            "finrocket_sim"]


MODULES = sorted(p for p in PACKAGE.rglob("*.py"))


def test_every_module_is_in_a_layer_or_the_face():
    face = {"finrocket_sim", "finrocket_sim.__main__"}
    loose = [n for n in map(_module_name, MODULES) if _layer(n) is None and n not in face]
    assert not loose, f"modules outside the layers {LAYERS}: {loose}"


@pytest.mark.parametrize("path", MODULES, ids=lambda p: str(p.relative_to(PACKAGE)))
def test_imports_flow_upward_only(path):
    me = _layer(_module_name(path))
    rank = len(LAYERS) if me is None else LAYERS.index(me)
    bad = []
    for line, target in _imports(path):
        if target == "<relative>":
            bad.append(f"line {line}: relative import")
            continue
        layer = _layer(target)
        if target == "finrocket_sim" or (layer is None and target != "finrocket_sim._plugins"):
            if me is not None:
                bad.append(f"line {line}: {target} is the package face")
            continue
        if LAYERS.index(layer) > rank:
            bad.append(f"line {line}: {me} imports {target} ({layer} is above {me})")
    assert not bad, "; ".join(bad)


def test_the_check_sees_an_upward_import(tmp_path):
    """The walker finds imports hidden in a function, of modules and of names (the check
    can fail)."""
    src = tmp_path / "mod.py"
    src.write_text("def f():\n    from finrocket_sim.cli import entry\n"
                   "    from finrocket_sim.cli import main\n    return entry, main\n")
    assert _imports(src) == [(2, "finrocket_sim.cli.entry"), (3, "finrocket_sim.cli")]
