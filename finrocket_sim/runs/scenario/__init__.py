"""Scenarios: what to feed a backend (inputs, wind, initial state) and for how long.

A scenario is a YAML mapping; every physical value is written as ``{value: ..., unit: ...}``
(the units a key accepts are listed in ``scenarios/README.md`` and in the error messages).
Angles are degrees (or radians) in the file and radians here, past the edge. Loading
rejects unknown keys, wrong types, wrong units and non-physical values with a
`ScenarioError` that names the file, the key path and the fix.

Time base. Outputs are sampled every ``1 / sample_rate`` seconds, which must be a whole
number of physics steps; the fin commands and the wind are sampled at the same instants
and held in between (zero-order hold, as the rig's computer drives its servos). Sample k
is at ``t_k = k / sample_rate`` for k = 0 ... duration * sample_rate.

Inputs. Each entry of ``inputs`` is one signal s(t) [rad] on a target: a paper channel
(``channel: pitch|yaw|roll``, the fin patterns U_theta = [1 0 -1 0], U_psi = [0 1 0 -1],
U_phi = [1 1 1 1] of Eq. 45) or one fin (``fin: 1..4``). The fin command is the sum
delta(t) = sum_k pattern_k s_k(t).

Wind. The air velocity in tunnel axes (x upstream, y right, z down, the body axes at
trim) is (-(V + u), v, w): V the mean free-stream speed, (u, v, w) the perturbation
(u > 0: faster air), made of a constant part, steps, 1-cosine gusts and seeded
turbulence. Turbulence is a first-order (Dryden-like) filtered white noise per component:
an Ornstein-Uhlenbeck process of standard deviation ``intensity`` [m/s] and correlation
time ``length_scale / V`` [s] (spectrum 2 sigma^2 tau / (1 + (omega tau)^2)), discretised
exactly at the sample period and started from its stationary distribution.

The package holds the scenario's parts (`inputs`: the input signals; `wind`: the tunnel
air; `spec`: the validated `Scenario`, its initial state and the frame time base) and the
reading of scenario files (`loader`: `load_scenario`, `scenario_from_dict`; `validator`:
the checks of each key, through the one unit parser of `finrocket_sim.core.units`).
Closed loop. A ``controller`` (a controller file relative to the scenario, or an inline
mapping in the schema of controllers/README.md) flies the scenario and tracks its
``references`` (each a signal shape as above on ``track: pitch|yaw|roll_rate|roll_angle``);
the ``inputs`` are then disturbances added to the controller's fin command.

Importing it loads neither python-control nor MuJoCo (a controller section loads the
control layer when it is read).
"""

from finrocket_sim.core.names import CONFIGS
from finrocket_sim.runs.scenario.inputs import (
    SIGNALS,
    TRACKS,
    InputTerm,
    ReferenceTerm,
    SignalShape,
    reference_values,
)
from finrocket_sim.runs.scenario.loader import load_scenario, scenario_from_dict
from finrocket_sim.runs.scenario.spec import InitialState, Scenario, frame_steps
from finrocket_sim.runs.scenario.validator import ScenarioError
from finrocket_sim.runs.scenario.wind import Gust, Turbulence, Wind, WindStep

__all__ = [
    "CONFIGS", "SIGNALS", "TRACKS", "Gust", "InitialState", "InputTerm", "ReferenceTerm",
    "Scenario", "ScenarioError", "SignalShape", "Turbulence", "Wind", "WindStep",
    "frame_steps", "load_scenario", "reference_values", "scenario_from_dict",
]
