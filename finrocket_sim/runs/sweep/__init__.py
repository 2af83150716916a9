"""Dispersions and sweeps: many uncertain rigs of one scenario on the batch engine.

- `finrocket_sim.runs.sweep.spec`: the sweep file (keys, variations, distributions),
  sampling, a run's draw (`run_spec`) and its IMU seed (`run_seed`);
- `finrocket_sim.runs.sweep.closed_loop`: the closed-loop sections of a sweep file, the
  reference axis's figures and the targets' count;
- `finrocket_sim.runs.sweep.chunk`: one chunk of runs on the batch engine (`run_chunk`),
  run i as a scenario of its own (`dispersed_scenario`), the open-loop figures;
- `finrocket_sim.runs.sweep.execution`: the chunks on this machine (side by side in worker
  processes) or on Dask, resume, ``results.csv`` and ``summary.json`` (`execute`).

The file's side (spec, closed_loop) is imported with the package; the engine's side
(chunk, execution: mujoco and the loop) only when one of its names is first asked for, so
that reading a sweep file, or a module naming a sweep key, does not load the engine.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from finrocket_sim.core.lazy import lazy_exports
from finrocket_sim.runs.sweep.closed_loop import DELAY_KEY, ClosedLoop
from finrocket_sim.runs.sweep.spec import (
    BIAS_KEY,
    SCALE_KEYS,
    RunSpec,
    Sweep,
    SweepError,
    Variation,
    load_sweep,
    run_seed,
    run_spec,
    sample,
    sweep_from_dict,
)

if TYPE_CHECKING:
    from finrocket_sim.runs.sweep.chunk import (
        RECORDED,
        dispersed_scenario,
        metric_columns,
        run_chunk,
    )
    from finrocket_sim.runs.sweep.execution import assemble, chunk_ranges, execute

#: names of the engine's side, imported on first use (module __getattr__)
_EXPORTS = {**dict.fromkeys(("RECORDED", "dispersed_scenario", "metric_columns", "run_chunk"),
                            "finrocket_sim.runs.sweep.chunk"),
            **dict.fromkeys(("assemble", "chunk_ranges", "execute"),
                            "finrocket_sim.runs.sweep.execution")}

__all__ = ["BIAS_KEY", "DELAY_KEY", "RECORDED", "SCALE_KEYS", "ClosedLoop", "RunSpec", "Sweep",
           "SweepError", "Variation", "assemble", "chunk_ranges", "dispersed_scenario",
           "execute", "load_sweep", "metric_columns", "run_chunk", "run_seed", "run_spec",
           "sample", "sweep_from_dict"]


__getattr__ = lazy_exports(__name__, globals(), _EXPORTS)
