"""Shared helpers: the paper preset as a mutable document, and presets written to tmp files."""

from __future__ import annotations

import copy

import pytest
import yaml

from finrocket_sim.params import params_from_dict, preset_path


def paper_doc() -> dict:
    """The shipped paper preset as a fresh, mutable mapping."""
    return copy.deepcopy(yaml.safe_load(preset_path("paper").read_text()))


def set_value(doc: dict, dotted: str, value) -> dict:
    """Set doc[a][b]['value'] (or a plain setting) for a dotted key path; returns doc."""
    *path, last = dotted.split(".")
    node = doc
    for k in path:
        node = node[k]
    if isinstance(node.get(last), dict) and "value" in node[last]:
        node[last]["value"] = value
    else:
        node[last] = value
    return doc


def params_with(changes: dict, *, recentre: bool = False):
    """Paper parameters with some values changed: params_with({"air.speed": 20.0}).

    recentre: after a geometry change, re-solve the nose ballast mass so that the CM is
    on the pivot again (the loader insists on it).
    """
    doc = paper_doc()
    for k, v in changes.items():
        set_value(doc, k, v)
    if recentre:
        set_value(doc, "parts.ballast_mass", 1e-9)
        p = params_from_dict(doc, source="<test>", check=False)
        moment = p.cm[0] * p.mass
        set_value(doc, "parts.ballast_mass", 1e-9 - moment / p.parts.ballast_x)
    return params_from_dict(doc, source="<test>")


@pytest.fixture
def write_preset(tmp_path):
    def _write(doc, name="preset.yaml"):
        path = tmp_path / name
        path.write_text(yaml.safe_dump(doc, sort_keys=False))
        return path

    return _write
