"""Identification of the rig's parameters from rig logs and from the paper's observations.

One concept per module:

- `parameters`: which key paths may be freed, their units, bounds and scaling, and the
  per-simulation cases they make;
- `logdata`: a rig log as identification data (commands on its time base, SI outputs);
- `simulate`: the nonlinear model over a log's commands, many cases in one batch;
- `residuals`: the weighted output error and the per-axis NRMSE fit;
- `statistics`: confidence intervals and correlations from the Jacobian;
- `fit`: output-error identification with `scipy.optimize.least_squares`;
- `preset_out`: the identified preset as YAML;
- `paper_targets`, `consistency`: the paper's published observations as targets, the
  plausible ranges of the assumed parameters, and the consistency fit against them.
"""

from finrocket_sim.ident.fit import Estimate, IdentResult, LogFit, identify
from finrocket_sim.ident.logdata import LogData, load_log
from finrocket_sim.ident.parameters import FreeParameter, resolve_parameters
from finrocket_sim.ident.preset_out import write_identified_preset

__all__ = ["Estimate", "FreeParameter", "IdentResult", "LogData", "LogFit", "identify",
           "load_log", "resolve_parameters", "write_identified_preset"]
