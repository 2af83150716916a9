"""Rig parameters in SI units: the schema, the shipped presets, the paper's published
numbers and the identification of the paper preset from them.

The public names are re-exported here (``from finrocket_sim.params import load_preset``);
the modules: `schema` (the dataclasses), `mass` (the mass model), `presets` (reading,
checking and describing preset files), `paper` (the published numbers), `paper_preset`
(the identification).
"""

from finrocket_sim.params.presets import (
    describe,
    load_preset,
    params_from_dict,
    preset_names,
    preset_path,
)
from finrocket_sim.params.schema import ParamError, Params

__all__ = ["ParamError", "Params", "describe", "load_preset", "params_from_dict",
           "preset_names", "preset_path"]
