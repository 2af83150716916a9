"""Preset quantities addressed by their key path (``fins.lift_slope``, ``gimbal.roll.coulomb``):
read one, or copy a preset with one replaced. Sweeps and identification vary them so.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from finrocket_sim.params.schema import Params

__all__ = ["quantity_at", "with_value"]


def quantity_at(params: Params, key: str) -> tuple[float, str]:
    """(value in SI, its SI unit) of the quantity at a key path; KeyError naming the first
    part of the path that is not a field, or the key if it is not a single quantity."""
    node: Any = params
    parts = key.split(".")
    f = None
    for i, part in enumerate(parts):
        fields = ({fl.name: fl for fl in dataclasses.fields(node)}
                  if dataclasses.is_dataclass(node) else {})
        if part not in fields:
            raise KeyError(".".join(parts[: i + 1]))
        f = fields[part]
        node = getattr(node, part)
    if f is None or f.metadata.get("kind") != "quantity":
        raise KeyError(key)
    return float(node), f.metadata["unit"]


def _replaced(node: Any, path: list[str], value: Any) -> Any:
    if len(path) == 1:
        return dataclasses.replace(node, **{path[0]: value})
    return dataclasses.replace(node, **{path[0]: _replaced(getattr(node, path[0]), path[1:],
                                                           value)})


def with_value(params: Params, key: str, value: float) -> Params:
    """A copy of the preset with the quantity at `key` set to value (SI).

    Changing ``fins.lift_slope`` moves the first point of the lift-curve table with it (the
    loader insists that the table starts on the linear lift line); the rest of the table,
    the stall, stays as it is.
    """
    p = _replaced(params, key.split("."), value)
    if key == "fins.lift_slope" and p.fins.stall_alpha:
        cl = (value * p.fins.stall_alpha[0], *p.fins.stall_cl[1:])
        p = _replaced(p, ["fins", "stall_cl"], cl)
    return p
