"""The five YAML kinds (preset, scenario, controller, sweep, task file) share one reader: a
key the schema does not know, deep inside each, is refused with the file, the key path
and the keys allowed there."""

from __future__ import annotations

import copy

import pytest
import yaml

from finrocket_sim.control.files import load_controller
from finrocket_sim.core.errors import UserError
from finrocket_sim.core.yamlio import MAX_BYTES
from finrocket_sim.envs.config import load_task_file, task_file_path
from finrocket_sim.envs.tasks import PitchTrack
from finrocket_sim.params import load_preset
from finrocket_sim.runs.scenario import load_scenario
from finrocket_sim.runs.sweep import load_sweep
from tests.conftest import paper_doc

SCENARIO = {"name": "s", "preset": "paper", "duration": {"value": 1, "unit": "s"},
            "inputs": [{"channel": "pitch", "signal": "step",
                        "amplitude": {"value": 1, "unit": "deg"}}]}


def _preset(doc):
    doc["gimbal"]["roll"]["slip"] = {"value": 1, "unit": "N m", "source": "assumed"}
    return doc


def _scenario(doc):
    doc["wind"] = {"turbulence": {"intensity": {"value": 0.1, "unit": "m/s"},
                                  "length_scale": {"value": 1, "unit": "m"},
                                  "scale": {"value": 1, "unit": "m"}}}
    return doc


def _controller(_):
    return {"type": "lqr", "rate": {"value": 100, "unit": "Hz"},
            "lqr": {"servo": "none", "weights": {}}}


def _sweep(_):
    return {"name": "k", "scenario": copy.deepcopy(SCENARIO),
            "vary": {"servo.kp": {"distribution": "normal", "mean": 0, "std": 1,
                                  "median": 0, "unit": "%"}}}


def _task(doc):
    doc["randomise"]["gust_peak"]["units"] = "m/s"
    return doc


# (what the file is, its start, the change, the loader, the key, the keys allowed there)
CASES = [
    ("preset", paper_doc, _preset, load_preset, "gimbal.roll.slip",
     "coulomb, damping, static, stribeck_velocity"),
    ("scenario", lambda: copy.deepcopy(SCENARIO), _scenario, load_scenario,
     "wind.turbulence.scale", "intensity, length_scale, note"),
    ("controller", dict, _controller, load_controller, "lqr.weights",
     "feedforward, max_input, max_state, servo, servo_time_constant"),
    ("sweep", dict, _sweep, load_sweep, "vary.servo.kp.median",
     "distribution, mean, std, unit"),
    ("task file", lambda: yaml.safe_load(task_file_path("pitch_track").read_text()), _task,
     lambda p: load_task_file(p, reference_keys=PitchTrack.REFERENCE_KEYS,
                              reward_keys=PitchTrack.REWARD_KEYS),
     "randomise.gust_peak.units", "note, source, unit, value"),
]


@pytest.mark.parametrize("kind, start, change, load, key, allowed", CASES,
                         ids=[c[0] for c in CASES])
def test_an_unknown_nested_key_names_file_key_and_allowed_set(tmp_path, kind, start, change,
                                                              load, key, allowed):
    path = tmp_path / "file.yaml"
    path.write_text(yaml.safe_dump(change(start()), sort_keys=False))
    with pytest.raises(UserError) as exc:
        load(path)
    assert str(exc.value) == f"{path}: unknown key '{key}'; allowed here: {allowed}"


@pytest.mark.parametrize("kind, start, change, load, key, allowed", CASES,
                         ids=[c[0] for c in CASES])
def test_the_file_without_the_key_loads(tmp_path, kind, start, change, load, key, allowed):
    """The refusal above is of that key alone: the same file without it is read."""
    doc = change(start())
    node = doc
    *parents, last = key.split(".")
    if kind == "sweep":  # the varied key's own path holds a dot
        parents, last = ["vary", "servo.kp"], "median"
    for part in parents:
        node = node[part]
    del node[last]
    if kind == "controller":
        del doc["lqr"]  # an LQR needs its weights: the lightest file of that type instead
        doc.update(type="pid", pid={"pitch": {"kp": {"value": -1, "unit": "-"}}})
    path = tmp_path / "file.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    assert load(path) is not None


@pytest.mark.parametrize("kind, start, change, load, key, allowed", CASES,
                         ids=[c[0] for c in CASES])
def test_every_kind_is_read_through_the_guarded_file_reader(tmp_path, kind, start, change,
                                                            load, key, allowed):
    """A file too large for any of them is refused before it is parsed, naming the file."""
    path = tmp_path / "big.yaml"
    path.write_bytes(b"a: " + b"x" * MAX_BYTES + b"\n")
    with pytest.raises(UserError) as exc:
        load(path)
    assert str(exc.value).startswith(f"{path}: is larger than")
