"""finrocket-sim: a nonlinear MuJoCo cross-check of the four-fin rocket on a 3-axis gimbal.

Public surface: parameters (`load_preset`, `Params`), the paper's linear model
(`linear_model`, `LinearModel`) and its analysis (`channel_margins`).
"""

from finrocket_sim.analysis import channel_margins, margins, step_information
from finrocket_sim.linear_model import INPUT_NAMES, STATE_NAMES, LinearModel, linear_model
from finrocket_sim.params import ParamError, Params, load_preset, params_from_dict

__version__ = "0.1.0"

__all__ = [
    "INPUT_NAMES", "STATE_NAMES", "LinearModel", "ParamError", "Params", "channel_margins",
    "linear_model", "load_preset", "margins", "params_from_dict", "step_information",
]
