"""Synthetic rig logs for the identification tests: synth-log of one pitch input on the
rig (the paper preset), written by the command line."""

from __future__ import annotations

from pathlib import Path

import yaml

from finrocket_sim.cli import main


def synthetic_log(log: Path, *, seconds: float, rate_hz: float, start_s: float,
                  signal: str = "step", width_s: float | None = None, seed: int = 5) -> Path:
    """synth-log's log at ``log`` of an 8 deg pitch ``signal`` (a step, or a doublet of
    ``width_s`` a side) from ``start_s``, ``seconds`` long at ``rate_hz``; the scenario
    file beside it."""
    pitch = {"channel": "pitch", "signal": signal, "amplitude": {"value": 8, "unit": "deg"},
             "start": {"value": start_s, "unit": "s"}}
    if width_s is not None:
        pitch["width"] = {"value": width_s, "unit": "s"}
    scen = log.with_suffix(".yaml")
    scen.write_text(yaml.safe_dump({
        "name": log.stem, "description": "a synthetic log for the tests", "preset": "paper",
        "config": "rig", "duration": {"value": seconds, "unit": "s"},
        "sample_rate": {"value": rate_hz, "unit": "Hz"}, "seed": seed, "inputs": [pitch]}))
    assert main(["synth-log", str(scen), "--out", str(log)]) == 0
    return log
