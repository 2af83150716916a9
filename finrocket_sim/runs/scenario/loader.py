"""Reading a scenario file: the YAML, the overrides, the preset, the time base, and the
validated `Scenario` (the checks of each key are `finrocket_sim.runs.scenario.validator`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from finrocket_sim.core.names import CONFIGS
from finrocket_sim.core.shipped import find_input
from finrocket_sim.core.yamlio import read_yaml
from finrocket_sim.params import Params, load_preset
from finrocket_sim.runs.scenario.spec import Scenario
from finrocket_sim.runs.scenario.validator import TOP_KEYS, ScenarioError, Validator

__all__ = ["load_scenario", "scenario_from_dict"]


def load_scenario(path: str | Path, *, overrides: dict | None = None) -> Scenario:
    """Load and validate a scenario file.

    overrides: dotted key paths to replace before validation, e.g.
    ``{"config": "ideal", "duration.value": 30}`` (validated like the file itself).
    A bare name that is no file here (``lqr_pitch_step``) is a shipped scenario.
    """
    path = find_input(path, "scenarios")
    raw = read_yaml(path, what="scenario file", error=ScenarioError)
    if overrides:
        if not isinstance(raw, dict):
            raise ScenarioError(f"{path}: a scenario is a mapping, got {type(raw).__name__}")
        for key, value in overrides.items():
            _set_dotted(raw, key, value, path)
    return scenario_from_dict(raw, source=str(path), base_dir=path.parent)


def _set_dotted(raw: dict, dotted: str, value: Any, source: Path) -> None:
    *head, last = dotted.split(".")
    node = raw
    for depth, k in enumerate(head):
        node = node.setdefault(k, {})
        if not isinstance(node, dict):
            where = ".".join(head[:depth + 1])
            raise ScenarioError(f"{source}: cannot set '{dotted}': '{where}' is "
                                f"{node!r}, not a mapping")
    node[last] = value


def scenario_from_dict(raw: Any, *, source: str = "<dict>",
                       base_dir: str | Path = ".") -> Scenario:
    """Build and validate a `Scenario` from a mapping (as read from YAML).

    base_dir: folder that relative paths (preset file, CSV tables, controller file) are
    resolved against.
    """
    v = Validator(source, Path(base_dir))
    v.document(raw, "scenario", TOP_KEYS)
    name = v.string(raw, "name", "", required=True)
    description = v.string(raw, "description", "", default="")
    preset = v.string(raw, "preset", "", default="paper")
    params = _load_params(preset, v)
    config = v.choice(raw, "config", CONFIGS, default="ideal")
    duration = v.quantity(raw, "duration", "", "time", check="positive", required=True)
    rate = v.quantity(raw, "sample_rate", "", "frequency", check="positive", default=100.0)
    seed = v.integer(raw, "seed", lo=0, default=0)
    _check_time_base(v, params, duration, rate)
    inputs = v.inputs(raw.get("inputs", []), rate)
    wind = v.wind(raw.get("wind", {}), params.air.speed)
    initial = v.initial(raw.get("initial_state", {}), params, config)
    controller = v.controller(raw.get("controller"), params)
    refs = v.references(raw.get("references", []), rate, controller)
    sc = Scenario(name=name, description=description, source=source, preset=preset,
                  params=params, config=config, duration=duration, sample_rate=rate,
                  seed=seed, inputs=tuple(inputs), wind=wind, initial=initial,
                  controller=controller, references=tuple(refs), raw=raw)
    v.check_reference_travel(sc.references, sc.tracked, sc.times(), params, config)
    v.check_fin_range(sc.fin_commands())
    return sc


def _load_params(preset: str, v: Validator) -> Params:
    if preset.endswith((".yaml", ".yml")) or "/" in preset:
        path = Path(preset)
        if not path.is_absolute():
            path = v.base_dir / path
        return load_preset(path)
    return load_preset(preset)


def _check_time_base(v: Validator, p: Params, duration: float, rate: float) -> None:
    """The sample period is a whole number of physics steps, the duration a whole number
    of sample periods."""
    dt = p.simulation.timestep
    steps = v.whole_steps(1.0 / rate, dt, key="sample_rate", rate=True, unit="ms",
                          step_name=f"physics step of preset {p.name}")
    v.whole_steps(duration, steps * dt, key="duration", step_name="sample period")
