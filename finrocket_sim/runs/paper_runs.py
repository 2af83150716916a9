"""The paper's experiment run on our models: its Eq. 47 fin inputs on every axis.

`paper_scenario` is one axis's experiment as a scenario; `paper_runs` runs it on the
linear model and on the nonlinear rig in both configurations, the trajectories
`finrocket_sim.compare.paper_table.paper_table` tabulates.
"""

from __future__ import annotations

from finrocket_sim.compare.axes import AXES
from finrocket_sim.core.trajectory import Trajectory
from finrocket_sim.params import paper
from finrocket_sim.runs.runner import run_scenario
from finrocket_sim.runs.scenario import scenario_from_dict

__all__ = ["PAPER_RUNS", "paper_runs", "paper_scenario"]

_PAPER_DURATION_S = {"pitch": paper.PITCH_SETTLING_S, "yaw": paper.PITCH_SETTLING_S,
                     "roll": 30.0}


def paper_scenario(axis: str, *, preset: str = "paper", config: str = "rig"):
    """The paper's experiment on one axis (Eq. 47 fin inputs, held from t = 0).

    Pitch and yaw are held 13 s (Sec. V-A), roll runs 30 s (the paper's roll figures are
    over 0-30 s); 100 Hz samples, still air at the preset's speed.
    """
    inputs = [{"fin": i + 1, "signal": "step", "amplitude": {"value": a, "unit": "deg"}}
              for i, a in enumerate(paper.EXPERIMENT_INPUTS_DEG[axis]) if a != 0.0]
    raw = {"name": f"paper_{axis}_experiment",
           "description": f"Eq. (47) {axis} input {paper.EXPERIMENT_INPUTS_DEG[axis]} deg",
           "preset": preset, "config": config,
           "duration": {"value": _PAPER_DURATION_S[axis], "unit": "s"},
           "sample_rate": {"value": 100, "unit": "Hz"}, "seed": 0, "inputs": inputs}
    return scenario_from_dict(raw, source=f"<paper {axis} experiment>")


#: the runs of `paper_runs`: per axis, the linear model and the nonlinear rig ideal and as
#: it is (a command counts them for its progress)
PAPER_RUNS = len(AXES) * 3


def paper_runs(preset: str = "paper", *, progress=None) -> dict[str, dict[str, Trajectory]]:
    """axis -> {linear, nonlinear-ideal, nonlinear-rig} trajectories of the Eq. 47 inputs;
    progress: called (done, PAPER_RUNS) as each run ends."""
    out = {}
    for axis in AXES:
        rig = paper_scenario(axis, preset=preset, config="rig")
        ideal = paper_scenario(axis, preset=preset, config="ideal")
        out[axis] = {}
        for label, scenario, backend in (("linear", rig, "linear"),
                                         ("nonlinear-ideal", ideal, "nonlinear"),
                                         ("nonlinear-rig", rig, "nonlinear")):
            out[axis][label] = run_scenario(scenario, backend)
            if progress is not None:
                progress(sum(map(len, out.values())), PAPER_RUNS)
    return out
