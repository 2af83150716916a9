"""The identified preset: the base preset's file with the estimates written in.

Each identified quantity keeps its key and its unit (the value converted from SI), gets
``source: identified`` and a note naming the logs and the 95 % interval. The aerodynamic
scales are not preset keys; they are folded into the coefficients they multiply in the
plugin:

- ``scale.fin_lift`` s: ``fins.lift_slope`` and the lift table ``fins.stall_cl`` times s,
  ``fins.induced_drag_k`` divided by s^2 (the plugin's drag polar uses the unscaled C_L);
- ``scale.body_lift`` s: ``body.lift_slope`` times s;
- ``scale.drag`` s: ``fins.drag_cd0``, ``fins.induced_drag_k``, ``body.crossflow_cdc`` and
  ``body.axial_cd0`` times s. Exact except past the stall, where the plugin's fin drag is
  the flat plate's 2 sin^2(alpha), which the scale multiplies and the preset cannot.
"""

from __future__ import annotations

from pathlib import Path

import yaml

from finrocket_sim.core.errors import UserError
from finrocket_sim.core.units import to_si
from finrocket_sim.core.yamlio import read_yaml
from finrocket_sim.params.presets import params_from_dict

__all__ = ["identified_preset_document", "write_identified_preset"]

_FOLDS = {
    "scale.fin_lift": (("fins.lift_slope", 1), ("fins.stall_cl", 1), ("fins.induced_drag_k", -2)),
    "scale.body_lift": (("body.lift_slope", 1),),
    "scale.drag": (("fins.drag_cd0", 1), ("fins.induced_drag_k", 1),
                   ("body.crossflow_cdc", 1), ("body.axial_cd0", 1)),
}


def _leaf(doc: dict, key: str) -> dict:
    node = doc
    for part in key.split("."):
        if not isinstance(node, dict) or part not in node:
            raise UserError(f"the base preset has no key '{key}' to write the estimate into")
        node = node[part]
    return node


def identified_preset_document(base_path: str | Path, result, *, name: str | None = None
                               ) -> dict:
    """The base preset file's mapping with the estimates of `result` (an `IdentResult`)."""
    doc = read_yaml(base_path, what="preset file", error=UserError)
    logs = ", ".join(lf.log.name for lf in result.logs)
    for e in result.estimates:
        where = (f"output-error fit to {logs} ({result.config}); 95 % interval +-"
                 f"{e.ci95:.3g} {e.unit}")
        if e.key in _FOLDS:
            for key, power in _FOLDS[e.key]:
                leaf = _leaf(doc, key)
                f = e.value ** power
                v = leaf["value"]
                leaf["value"] = [float(x) * f for x in v] if isinstance(v, list) else float(v) * f
                leaf["source"] = "identified"
                leaf["note"] = f"{e.key} = {e.value:.6g} folded in; {where}"
            continue
        leaf = _leaf(doc, e.key)
        leaf["value"] = float(e.value / to_si(leaf["unit"]))
        leaf["source"] = "identified"
        leaf["note"] = f"{where}; was {e.initial:.6g} {e.unit}"
        if e.key == "fins.lift_slope" and "stall_cl" in doc.get("fins", {}):
            _first_lift_point_on_line(doc)
    if name:
        doc["name"] = name
    doc["description"] = (f"{doc.get('description', '')} Identified from {logs} by "
                          "finrocket-sim identify.").strip()
    return doc


def _first_lift_point_on_line(doc: dict) -> None:
    """Keep the lift table's first point on the (identified) linear lift line."""
    fins = doc["fins"]
    a0 = fins["stall_alpha"]["value"][0] * to_si(fins["stall_alpha"]["unit"])
    slope = fins["lift_slope"]["value"] * to_si(fins["lift_slope"]["unit"])
    fins["stall_cl"]["value"][0] = slope * a0


def write_identified_preset(base_path: str | Path, result, path: str | Path, *,
                            name: str | None = None) -> Path:
    """Write the identified preset as YAML and check that it loads."""
    doc = identified_preset_document(base_path, result, name=name)
    path = Path(path)
    header = ("# finrocket-sim preset written by `finrocket-sim identify`: the values marked "
              "'source: identified'\n# were fitted to rig logs (see their notes).\n")
    path.write_text(header + yaml.safe_dump(doc, sort_keys=False, width=100))
    params_from_dict(read_yaml(path, what="preset file", error=UserError), source=str(path))
    return path
