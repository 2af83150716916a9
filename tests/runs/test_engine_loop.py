"""The loop inside the engine gives the per-sample loop's bits, on the same draws.

Each case flies one controller on a batch of three rigs twice through `fly`: once sample by
sample from Python (the reference: `Controller.update`, `RigBatch.advance`) and once inside
the engine (`finrocket_sim.runs.engine_loop`, src/plugins/controller.c). Every imperfection
is on at once: per-run presets (servo slew, IMU noise), gyro bias, IMU delay, servo frame hold
and deadband, IMU noise and saturation, binding channel and fin limits (anti-windup), roll
resolution with a roll through +-180 deg (unwrapping), with and without the resolver's
lead, a computation delay line, transport
delays of whole and partial periods, a disturbance, and air that changes mid-run. Every
record must be equal bit for bit: no tolerance, since both paths make the same operations in
the same order.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from finrocket_sim.control.files import controller_from_dict, load_controller
from finrocket_sim.control.interface import Controller
from finrocket_sim.params.presets import load_preset
from finrocket_sim.runs.engine_loop import state_size
from finrocket_sim.runs.loop import RigPlant, RigRun, Timing, fly
from finrocket_sim.runs.scenario import InitialState

P = load_preset("paper")
DT = P.simulation.timestep
DEG = math.pi / 180
REPO = Path(__file__).resolve().parents[2]


def _with(p, **groups):
    return p.replace(**{g: dataclasses.replace(getattr(p, g), **ch) for g, ch in groups.items()})


def _imperfect(rate_limit_deg: float, gyro_noise: float):
    """The preset with every servo and IMU imperfection on."""
    return _with(P, servo={"frame_period": 3 * DT, "deadband": 0.05 * DEG,
                           "rate_limit": rate_limit_deg * DEG},
                 imu={"gyro_bias": (0.01, -0.02, 0.005), "filter_delay": 2 * DT,
                      "gyro_noise": gyro_noise, "gyro_range": 1.0})


def _state_space():
    # a PI law on the pitch error with one integrator state, two samples of delay
    doc = {"type": "state_space", "rate": {"value": 100, "unit": "Hz"}, "delay_samples": 2,
           "roll": "rate", "fin_limit": {"value": 4, "unit": "deg"},
           "state_space": {"A": [[1.0]], "B": [[0.01, 0.0]], "C": [[2.0]],
                           "D": [[-3.0, -0.1]], "inputs": ["e_theta", "thetadot"],
                           "outputs": ["U_theta"], "integrators": [0]}}
    return controller_from_dict(doc, params=P)


def _controllers():
    lqr = load_controller(REPO / "controllers" / "lqr.yaml", P)
    pid = load_controller(REPO / "controllers" / "pid.yaml", P)
    # limits that bind (saturation and the anti-windup clamp), roll resolution on
    tight = {"fin_limit": 3 * DEG, "channel_limits": (2 * DEG, None, 1 * DEG),
             "resolve_roll": True}
    return {"lqr": Controller(lqr.law, name="lqr", **tight),
            "pid": Controller(pid.law, name="pid", **tight),
            # the resolver's lead: phi + phidot (delay + 1) dt, the same bits in C
            "lqr_lead": Controller(lqr.law, name="lqr_lead", resolver_lead=True, **tight)}


def _fly(controller, config: str, *, engine: bool):
    runs = [RigRun(params=_imperfect(500 + 150 * i, 0.002 * (i + 1)), imu_seed=11 + i,
                   initial=InitialState(euler=(170 * DEG, 2 * DEG * i, 0.0),
                                        euler_rates=(1.5, 0.0, 0.0)),
                   aero_scales=(1.0 + 0.05 * i, 1.0, 1.0 - 0.1 * i)) for i in range(3)]
    ts = DT
    timing = Timing(timestep=ts, controller_steps=controller.steps_per_sample(ts),
                    sample_steps=5, samples=121)
    extra = np.array([0, 7, 23])
    n = timing.samples
    rng = np.random.default_rng(5)
    air = np.broadcast_to([-P.air.speed, 0.0, 0.0], (3, n, 3)).copy()
    air[:, 40:, 1] = np.array([0.5, -0.3, 1.0])[:, None]  # a side gust from sample 40 on
    dist = 0.2 * DEG * rng.standard_normal((3, n, 4))
    law_state = (state_size(controller, timing.controller_steps, int(extra.max()), runs[0].params)
                 if engine else 0)
    plant = RigPlant(runs, config=config, air=air, nthread=1, law_state=law_state)
    t = timing.controller_times()
    refs = {"theta": np.where(t >= 0.1, 8 * DEG, 0.0)}
    if "phidot" in controller.reference_names:
        refs["phidot"] = np.full(t.size, 2.0)  # [rad/s]: a roll through +-180 deg
    # progress reports cut the engine-side loop into many engine calls (in rig)
    return fly(plant, controller, timing, references=refs, disturbance=dist,
               transport_steps=extra, progress=(lambda f: None) if config == "rig" else None)


CASES = [(kind, config) for kind in ("lqr", "pid", "state_space", "lqr_lead")
         for config in ("ideal", "rig")]


@pytest.mark.parametrize(("kind", "config"), CASES)
def test_the_engine_side_loop_gives_the_per_sample_loops_bits(kind, config):
    ctl = _state_space() if kind == "state_space" else _controllers()[kind]
    slow = _fly(ctl, config, engine=False)
    fast = _fly(ctl, config, engine=True)
    assert fast.log.keys() == slow.log.keys()
    for key in slow.log:
        assert fast.log[key].tobytes() == slow.log[key].tobytes(), key
    assert fast.controller_fins.tobytes() == slow.controller_fins.tobytes()
    assert not fast.diverged.any() and not slow.diverged.any()
    if kind == "lqr_lead":  # the lead changes the loop: not the plain LQR's record
        plain = _fly(_controllers()["lqr"], config, engine=True)
        assert plain.controller_fins.tobytes() != fast.controller_fins.tobytes()
    # the case is a real one: the fins saturate and the rocket rolls through +-180 deg
    if kind != "state_space":
        assert np.any(np.abs(slow.controller_fins) >= ctl.fin_limit * (1 - 1e-12))
        phi = slow.log["euler"][:, :, 0]
        assert np.any(phi < math.pi) and np.any(phi > math.pi)
