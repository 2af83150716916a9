"""finrocket-sim: a nonlinear MuJoCo cross-check of the four-fin rocket on a 3-axis gimbal.

Public surface: parameters (`load_preset`, `Params`), the paper's linear model
(`linear_model`, `LinearModel`) and its analysis (`channel_margins`). Imported lazily, so
that a process that needs only part of the package (the rig emulator, the log reader)
does not pay for python-control and scipy at start-up.
"""

from finrocket_sim.core.lazy import lazy_exports
from finrocket_sim.core.version import __version__ as __version__

_EXPORTS = {
    "channel_margins": "finrocket_sim.linear.analysis",
    "margins": "finrocket_sim.linear.analysis",
    "step_information": "finrocket_sim.linear.analysis",
    "INPUT_NAMES": "finrocket_sim.linear.model",
    "STATE_NAMES": "finrocket_sim.linear.model",
    "LinearModel": "finrocket_sim.linear.model",
    "linear_model": "finrocket_sim.linear.model",
    "ParamError": "finrocket_sim.params.schema",
    "Params": "finrocket_sim.params.schema",
    "load_preset": "finrocket_sim.params.presets",
    "params_from_dict": "finrocket_sim.params.presets",
    "RigBatch": "finrocket_sim.nonlinear.batch",
    "load_scenario": "finrocket_sim.runs.scenario",
    "run_scenario": "finrocket_sim.runs.runner",
    "Trajectory": "finrocket_sim.core.trajectory",
}

__all__ = sorted(_EXPORTS)


__getattr__ = lazy_exports(__name__, globals(), _EXPORTS)
