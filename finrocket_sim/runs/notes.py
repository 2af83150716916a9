"""What a run's notes say: what a model left out of a scenario, or did to it.

The notes travel with a trajectory (`finrocket_sim.core.trajectory.Trajectory.notes`) into
its files and the command's summary, open loop and closed loop alike.
"""

from __future__ import annotations

import math

import numpy as np

from finrocket_sim.core.columns import FIN_COMMANDS, IMU_RATES
from finrocket_sim.runs.scenario import Scenario

__all__ = ["linear_notes", "rig_notes"]


def linear_notes(scenario: Scenario, speed: float) -> list[str]:
    """What the linear model (run at air speed `speed` [m/s]) leaves out of a scenario."""
    notes = []
    w = scenario.wind
    if w.varies:
        parts = [k for k, on in (("steps", w.steps), ("gusts", w.gusts),
                                 ("turbulence", w.turbulence is not None)) if on]
        notes.append(f"wind varies in time ({', '.join(parts)}): the linear model has no "
                     f"wind input; it ran at the mean air speed {speed:.6g} m/s "
                     "and ignored the variation")
    if w.has_crossflow:
        notes.append("lateral/vertical wind (v, w) ignored: the linear model has no wind input")
    if any(f != 0.0 for f in scenario.initial.fins):
        notes.append("initial_state.fins ignored: the linear model takes the commanded "
                     "deflection as the actual one")
    notes += _beyond_servo_range(scenario, np.degrees(scenario.fin_commands()),
                                 "the linear model")
    notes += _spin(scenario)
    return notes


#: a roll-rate reference [rad/s] beyond which a note says the linear model has no spin:
#: 10 deg/s turns the rocket 10 deg in a second, where the pitch/yaw loops begin to differ
SPIN_NOTE_RATE = math.radians(10.0)


def _spin(scenario: Scenario) -> list[str]:
    """A note when the references spin the rocket: the paper's linear model keeps pitch and
    yaw apart from the roll (docs/spin.md)."""
    refs = [r for r in scenario.references if r.target == "phidot"]
    if not refs:
        return []
    t = scenario.times()
    peak = float(np.max(np.abs(sum(r.values(t) for r in refs))))
    if peak <= SPIN_NOTE_RATE:
        return []
    ctl = scenario.controller
    resolving = ctl is not None and getattr(ctl, "resolve_roll", False)
    return [f"roll-rate reference up to {math.degrees(peak):.4g} deg/s: the linear model has "
            "no spin (its fins do not turn with the roll and it has no gyroscopic coupling)"
            + ("; the controller's roll resolution turns its pitch/yaw commands by a roll "
               "angle this plant does not have, so its pitch and yaw say nothing about the "
               "spinning rig (docs/spin.md)" if resolving else "")]


def _beyond_servo_range(scenario: Scenario, commands_deg: np.ndarray, who: str) -> list[str]:
    """A note when the fin commands flown [deg] ask for more than the servo's range, for
    the models that fly a command as given (the rig clips it: `rig_notes`)."""
    lim = math.degrees(scenario.params.servo.deflection_range)
    peak = float(np.max(np.abs(commands_deg))) if commands_deg.size else 0.0
    if peak <= lim:
        return []
    past = (" and past +-90 deg, where a fin faces the flow backwards and no fin model "
            "means anything" if peak > 90.0 else "")
    return [f"fin commands up to {peak:.4g} deg, beyond the servo range +-{lim:g} deg{past}: "
            f"{who} flew them as given (the rig would clip them)"]


def rig_notes(scenario: Scenario, cols: dict, meta: dict) -> list[str]:
    """What the ``rig`` configuration did to a run (columns in degrees): fin commands
    clipped to the servo's range, the IMU gyro saturated (its share of the samples goes
    into meta as ``gyro_saturated_pct``)."""
    cmd = np.column_stack([cols[name] for name in FIN_COMMANDS])
    if scenario.config != "rig":
        return _beyond_servo_range(scenario, cmd, "the ideal rig")
    p, notes = scenario.params, []
    lim = math.degrees(p.servo.deflection_range)
    if np.any(np.abs(cmd) > lim):
        notes.append(f"fin commands beyond the servo range +-{lim:g} deg were clipped "
                     "(delta*_deg is the command as given)")
    gy = np.column_stack([cols[name] for name in IMU_RATES])
    sat = float(np.mean(np.any(np.abs(gy) >= math.degrees(p.imu.gyro_range) * (1 - 1e-9),
                               axis=1)))
    meta["gyro_saturated_pct"] = 100 * sat
    if sat > 0:
        notes.append(f"IMU gyro saturated at +-{math.degrees(p.imu.gyro_range):g} deg/s in "
                     f"{100 * sat:.1f} % of the samples")
    return notes
