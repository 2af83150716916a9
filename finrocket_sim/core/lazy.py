"""Names a package hands on from its modules, imported on first use.

A package's face (``finrocket_sim``, ``rig.link``, ``rig.drive``, ``rig.emulator``,
``runs.sweep``) names what its modules define without importing them all: a process that
needs one part (the rig emulator, the log reader, ``--help``) does not pay for the rest.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from importlib import import_module
from typing import Any

__all__ = ["lazy_exports"]


def lazy_exports(package: str, namespace: dict, exports: Mapping[str, str]
                 ) -> Callable[[str], Any]:
    """The module ``__getattr__`` of `package`: name -> the module defining it, imported on
    first use and bound in `namespace` (the package's globals), so later look-ups find it
    directly. (Binding also lets a function win over a submodule of the same name, which
    importing that submodule set as the package's attribute.)"""

    def __getattr__(name: str) -> Any:
        if name not in exports:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        obj = getattr(import_module(exports[name]), name)
        namespace[name] = obj
        return obj

    return __getattr__
