"""The parameters an identification may free: their key paths, units, bounds and how each
one reaches a simulation.

A free parameter is named as in a sweep (`finrocket_sim.runs.sweep`):

- ``scale.fin_lift``, ``scale.body_lift``, ``scale.drag``: the aerodynamic coefficient
  scales (engine state of each simulation; 1 = the preset);
- ``air.speed``: the tunnel speed (the air velocity of each simulation);
- any other preset quantity by its key path (``fins.lift_slope``, ``gimbal.roll.coulomb``,
  ``gimbal.pitch.damping``, ``servo.kp`` ...): each simulation gets its own compiled model.

Changing ``fins.lift_slope`` moves the first point of the lift-curve table with it (the
loader insists that the table starts on the linear lift line); the rest of the table, the
stall, stays as it is.

Some quantities cannot be freed, each for a reason (`NOT_IDENTIFIABLE`): the batch applies
the servo's slew limit and deflection range and the IMU's output model from the base
preset, not from a per-simulation model; the masses and positions of the parts move the
centre of mass off the pivot, which the preset loader forbids.

Internally every parameter is the dimensionless ratio z = value / scale with scale = |its
initial value| (or the width of its bounds where the initial value is 0), so that the
optimiser and the finite-difference steps see numbers of order one.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from finrocket_sim.core.errors import UserError

# the sweep's key-path helpers: one implementation of "key path -> preset field"
from finrocket_sim.params.keys import quantity_at, with_value
from finrocket_sim.params.presets import check_physics
from finrocket_sim.params.schema import ParamError, Params
from finrocket_sim.runs.sweep import SCALE_KEYS

__all__ = ["NOT_IDENTIFIABLE", "SCALE_KEYS", "FreeParameter", "Case", "cases_for",
           "resolve_parameters", "with_value"]

WIND_KEY = "air.speed"

#: key prefixes that cannot be freed, and why (shown to the user)
NOT_IDENTIFIABLE = {
    "servo.rate_limit": "the batch applies the servo slew limit of the base preset",
    "servo.deflection_range": "the batch clips commands to the base preset's range",
    "imu.": "the IMU output model (noise, range) is applied from the base preset",
    "simulation.": "a numerical setting, not a property of the rig",
    "parts.": "a part's mass or position moves the CM off the pivot (the loader forbids it)",
    "body.tube_mass": "moves the CM off the pivot (the loader forbids it)",
    "fins.mass": "moves the CM off the pivot (the loader forbids it)",
    "fins.stall_alpha": "a table, not one number",
    "fins.stall_cl": "a table, not one number (free scale.fin_lift instead)",
}

#: default bounds as factors of the initial value (a parameter not otherwise bounded may
#: move one decade either way: wide enough for any credible error of an assumed value,
#: narrow enough to keep the rig physical)
DEFAULT_FACTOR_BOUNDS = (0.1, 10.0)


@dataclass(frozen=True)
class FreeParameter:
    """One identified quantity: key path, SI unit, initial value, bounds (SI)."""

    key: str
    unit: str
    initial: float
    lower: float
    upper: float

    @property
    def kind(self) -> str:
        """``scale`` (engine state), ``wind`` (air velocity) or ``model`` (compiled)."""
        if self.key in SCALE_KEYS:
            return "scale"
        return "wind" if self.key == WIND_KEY else "model"

    @property
    def scale(self) -> float:
        """Value of z = 1 (see the module docstring)."""
        return abs(self.initial) if self.initial != 0 else (self.upper - self.lower)


@dataclass(frozen=True)
class Case:
    """What one simulation of a batch runs with: its preset, aero scales, air speed [m/s]."""

    params: Params
    scales: dict
    speed: float


def _blocked(key: str) -> str | None:
    for prefix, why in NOT_IDENTIFIABLE.items():
        if key == prefix or (prefix.endswith(".") and key.startswith(prefix)):
            return why
    return None


def resolve_parameters(keys: Sequence[str], params: Params,
                       bounds: dict[str, tuple[float, float]] | None = None
                       ) -> list[FreeParameter]:
    """The free parameters of key paths, with initial values from `params` (SI).

    bounds: optional {key: (lower, upper)} in SI (for the scales: factors); the default
    is `DEFAULT_FACTOR_BOUNDS` times the initial value (nonnegative quantities that are 0
    get [0, 1] in their SI unit). UserError for an unknown, repeated or blocked key, or an
    initial value outside its bounds.
    """
    bounds = dict(bounds or {})
    if not keys:
        raise UserError("--params needs at least one key path (e.g. fins.lift_slope)")
    if len(set(keys)) != len(keys):
        raise UserError(f"--params names a key twice: {', '.join(keys)}")
    out = []
    for key in keys:
        why = _blocked(key)
        if why is not None:
            raise UserError(f"parameter '{key}' cannot be identified: {why}")
        if key in SCALE_KEYS:
            initial, unit = 1.0, "-"
        else:
            try:
                initial, unit = quantity_at(params, key)
            except (KeyError, TypeError):
                raise UserError(
                    f"unknown parameter '{key}': use a preset key path (fins.lift_slope, "
                    f"gimbal.roll.coulomb, servo.kp, air.speed ...) or one of "
                    f"{', '.join(SCALE_KEYS)}") from None
        lo, hi = bounds.pop(key, None) or _friction_bounds(key, keys, params,
                                                           _default_bounds(initial))
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise UserError(f"parameter '{key}': bounds [{lo:g}, {hi:g}] are not an interval")
        if not lo <= initial <= hi:
            raise UserError(f"parameter '{key}': the initial value {initial:g} {unit} lies "
                            f"outside its bounds [{lo:g}, {hi:g}]")
        out.append(FreeParameter(key=key, unit=unit, initial=float(initial), lower=float(lo),
                                 upper=float(hi)))
    if bounds:
        raise UserError(f"bounds given for '{next(iter(bounds))}', which is not identified")
    return out


def _friction_bounds(key: str, keys: Sequence[str], params: Params,
                     bounds: tuple[float, float]) -> tuple[float, float]:
    """Default bounds of a bearing's friction kept on the loader's side of its fixed
    partner: sliding friction may not exceed static friction."""
    parts = key.split(".")
    if len(parts) != 3 or parts[0] != "gimbal" or parts[2] not in ("static", "coulomb"):
        return bounds
    other = "coulomb" if parts[2] == "static" else "static"
    if f"gimbal.{parts[1]}.{other}" in keys:
        return bounds
    fixed = getattr(getattr(params.gimbal, parts[1]), other)
    lo, hi = bounds
    return (max(lo, fixed), hi) if other == "coulomb" else (lo, min(hi, fixed))


def _default_bounds(initial: float) -> tuple[float, float]:
    if initial == 0:
        return 0.0, 1.0
    a, b = (initial * f for f in DEFAULT_FACTOR_BOUNDS)
    return min(a, b), max(a, b)


def cases_for(free: Sequence[FreeParameter], base: Params, values: np.ndarray,
              *, base_speed: float | None = None) -> list[Case]:
    """One `Case` per row of values ((ncase, nfree), SI) on top of the base preset.

    base_speed: the air speed when air.speed is not free (default: the preset's; a log's
    own speed is passed here). UserError if a row makes a rig the loader would reject.
    """
    values = np.atleast_2d(np.asarray(values, dtype=float))
    speed0 = base.air.speed if base_speed is None else float(base_speed)
    cases = []
    for row in values:
        p, scales, speed = base, {"fin_lift": 1.0, "body_lift": 1.0, "drag": 1.0}, speed0
        for fp, v in zip(free, row, strict=True):
            if fp.kind == "scale":
                scales[fp.key.split(".", 1)[1]] = float(v)
            elif fp.kind == "wind":
                speed = float(v)
            else:
                p = with_value(p, fp.key, float(v))
        if p is not base:
            try:
                check_physics(p)
            except ParamError as exc:
                names = ", ".join(f"{fp.key} = {v:.6g}" for fp, v in zip(free, row,
                                                                          strict=True))
                raise UserError(f"the rig with {names} is not physical ({exc}); narrow the "
                                "bounds") from None
        cases.append(Case(params=p, scales=scales, speed=speed))
    return cases
