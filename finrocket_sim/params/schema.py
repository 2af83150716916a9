"""Rig parameters: frozen dataclasses in SI units, one per group of a preset.

Each field says what a preset must give for it: a quantity (its SI unit, which fixes the
units the file may use, see `finrocket_sim.core.units`, and the range its value must lie
in), a list of quantities, a plain setting, or a group. Reading and checking a preset
file is `finrocket_sim.params.presets`; the mass model is `finrocket_sim.params.mass`.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from finrocket_sim.core.errors import UserError
from finrocket_sim.params.mass import mass_properties

__all__ = ["SOURCES", "Air", "Bearing", "Body", "Fins", "Gimbal", "Imu", "MassParts",
           "ParamError", "Params", "Servo", "Simulation", "quantity", "quantity_list",
           "setting"]

#: where a preset value comes from (every quantity leaf names one)
SOURCES = ("paper", "measured", "identified", "assumed")


class ParamError(UserError, ValueError):
    """A preset is malformed; the message names the file, the key path and the fix."""


def quantity(unit: str, doc: str, *, check: str = "positive", reason: str = "",
             default: Any = dataclasses.MISSING):
    """A dataclass field holding an SI quantity read from a ``{value, unit, source}`` leaf.

    unit: the SI unit (a file may use any unit of its dimension); check: ``positive``
    (> 0), ``nonneg`` (>= 0), ``negative`` (< 0), ``any``, or ``unit_interval`` (0..1);
    reason: why the check holds, for the error message.
    """
    meta = {"unit": unit, "doc": doc, "check": check, "reason": reason, "kind": "quantity"}
    if default is dataclasses.MISSING:
        return field(metadata=meta)
    return field(default=default, metadata=meta)


def quantity_list(unit: str, doc: str, *, check: str = "any"):
    """A field holding a tuple of SI quantities (``value`` is a YAML list)."""
    return field(
        default=(), metadata={"unit": unit, "doc": doc, "check": check, "reason": "",
                              "kind": "list"}
    )


def setting(doc: str, *, choices: tuple | None = None, default: Any = dataclasses.MISSING):
    """A plain (non-quantity) setting: an int or a string from `choices`."""
    meta = {"doc": doc, "choices": choices, "kind": "setting"}
    if default is dataclasses.MISSING:
        return field(metadata=meta)
    return field(default=default, metadata=meta)


@dataclass(frozen=True)
class Air:
    """Tunnel air."""

    density: float = quantity("kg/m^3", "air density rho")
    speed: float = quantity("m/s", "tunnel air speed v_c")

    @property
    def dynamic_pressure(self) -> float:
        """q = rho v^2 / 2 [Pa]."""
        return 0.5 * self.density * self.speed**2


@dataclass(frozen=True)
class Fins:
    """Four identical fins in a '+' arrangement; fin i is mounted at roll angle (i-1)*90 deg."""

    x_cp: float = quantity("m", "x of each fin's centre of pressure L_x (behind the CM)",
                           check="negative", reason="behind the CM")
    r_cp: float = quantity("m", "radial distance of each centre of pressure L_y")
    area: float = quantity("m^2", "planform area S of one fin")
    chord: float = quantity("m", "fin chord (rectangular fin)")
    span: float = quantity("m", "fin span, root on the body surface")
    lift_slope: float = quantity("1/rad", "fin lift-curve slope C_l_alpha,f")
    drag_cd0: float = quantity("-", "fin zero-lift drag coefficient", check="nonneg")
    induced_drag_k: float = quantity("-", "fin induced drag factor k in C_D = C_D0 + k C_L^2",
                                     check="nonneg")
    mass: float = quantity("kg", "mass of one fin with its shaft")
    stall_alpha: tuple = quantity_list("rad", "lift-curve table: angles of attack, ascending")
    stall_cl: tuple = quantity_list("-", "lift-curve table: lift coefficients")


@dataclass(frozen=True)
class Body:
    """The rocket body: a cylinder from x_nose back to x_nose - length, cut into strips."""

    x_nose: float = quantity("m", "x of the nose L_xm", check="any")
    length: float = quantity("m", "body length L_hb")
    width: float = quantity("m", "body width (diameter) L_wb")
    lift_slope: float = quantity("1/rad", "body cross-flow lift slope C_l_alpha,b = C_s_beta,b")
    axial_cd0: float = quantity("-", "axial drag coefficient C_d0,b", check="nonneg")
    axial_area: float = quantity("m^2", "reference area of the axial drag A_x")
    crossflow_cdc: float = quantity("-", "viscous cross-flow drag coefficient C_dc "
                                    "(Allen-Perkins) added on top of lift_slope in `rig`; "
                                    "0 = none (docs/fidelity.md)", check="nonneg")
    n_strips: int = setting("number of body strips in the nonlinear model")
    tube_mass: float = quantity("kg", "mass of the body tube (thin-walled cylinder)")

    @property
    def planform_area(self) -> float:
        """A_b = L_hb L_wb [m^2]."""
        return self.length * self.width


@dataclass(frozen=True)
class MassParts:
    """Parts that turn with the rocket besides the tube and fins (they set J_xx/J_yy ~ 0.12)."""

    servo_mass: float = quantity("kg", "mass of one servo with its fin mount")
    servo_x: float = quantity("m", "x of the servos", check="any")
    servo_r: float = quantity("m", "radial distance of the servos from the x axis", check="nonneg")
    race_mass: float = quantity("kg", "rotating race of the oversized roll bearing (a ring at x=0)")
    race_radius: float = quantity("m", "radius of the roll bearing's rotating race")
    ballast_mass: float = quantity("kg", "nose ballast on the axis that puts the CM on the pivot")
    ballast_x: float = quantity("m", "x of the ballast", check="any")


@dataclass(frozen=True)
class Bearing:
    """One gimbal bearing: static friction above sliding friction (Stribeck), plus viscous."""

    static: float = quantity("N m", "static (breakaway) friction torque", check="nonneg")
    coulomb: float = quantity("N m", "sliding friction torque at high speed", check="nonneg")
    stribeck_velocity: float = quantity("rad/s", "Stribeck velocity of the drop")
    damping: float = quantity("N m s/rad", "viscous damping", check="nonneg")


@dataclass(frozen=True)
class Gimbal:
    """The 3-axis gimbal: rings, bearings, travel limits."""

    euler_order: str = setting("hinge order from the tunnel inwards (3-2-1 = zyx)",
                               choices=("zyx", "zxy", "yzx", "yxz", "xyz", "xzy"))
    yaw_ring_mass: float = quantity("kg", "yaw ring mass (thin ring)")
    yaw_ring_radius: float = quantity("m", "yaw ring radius")
    pitch_ring_mass: float = quantity("kg", "pitch ring mass (thin ring)")
    pitch_ring_radius: float = quantity("m", "pitch ring radius")
    pitch_limit: float = quantity("rad", "pitch travel limit (symmetric, nacelle)")
    yaw_limit: float = quantity("rad", "yaw travel limit (symmetric, nacelle)")
    roll: Bearing = field(metadata={"kind": "group"}, default=None)
    pitch: Bearing = field(metadata={"kind": "group"}, default=None)
    yaw: Bearing = field(metadata={"kind": "group"}, default=None)


@dataclass(frozen=True)
class Servo:
    """Fin position servos."""

    kp: float = quantity("N m/rad", "position gain")
    kv: float = quantity("N m s/rad", "velocity damping")
    deflection_range: float = quantity("rad", "deflection limit (symmetric)")
    rate_limit: float = quantity("rad/s", "slew-rate limit")
    armature: float = quantity("kg m^2", "reflected rotor inertia at the fin shaft")
    frame_period: float = quantity("s", "PWM frame period: the servo takes a new command only "
                                   "at its frame boundaries (0 = every physics step)",
                                   check="nonneg")
    deadband: float = quantity("rad", "command changes within it leave the servo's target "
                               "where it is (0 = none)", check="nonneg")


@dataclass(frozen=True)
class Imu:
    """The IMU on the rocket at the pivot."""

    gyro_range: float = quantity("rad/s", "gyro saturation per axis")
    gyro_noise: float = quantity("rad/s", "gyro white-noise standard deviation", check="nonneg")
    attitude_noise: float = quantity("rad", "attitude white-noise standard deviation",
                                     check="nonneg")
    filter_delay: float = quantity("s", "pure delay of the IMU read-outs, a whole number of "
                                   "physics steps (0 = none)", check="nonneg")
    gyro_bias: tuple = quantity_list("rad/s", "constant gyro bias (p, q, r); left out = none")


@dataclass(frozen=True)
class Simulation:
    """Numerical settings."""

    timestep: float = quantity("s", "physics time step")
    integrator: str = setting("MuJoCo integrator", choices=("RK4", "Euler", "implicitfast"))


@dataclass(frozen=True)
class Params:
    """All parameters of the rig, SI units. Derived quantities are properties."""

    name: str
    air: Air
    fins: Fins
    body: Body
    parts: MassParts
    gimbal: Gimbal
    servo: Servo
    imu: Imu
    simulation: Simulation
    source: str = "<memory>"

    # --- derived quantities --------------------------------------------------
    @property
    def q(self) -> float:
        """Dynamic pressure [Pa]."""
        return self.air.dynamic_pressure

    @property
    def mass(self) -> float:
        """Total mass m of the rocket (tube, fins, servos, race, ballast) [kg]."""
        return mass_properties(self)[0]

    @property
    def inertia(self) -> np.ndarray:
        """(3, 3) inertia tensor J about the CM, body axes [kg m^2]."""
        return mass_properties(self)[2]

    @property
    def cm(self) -> np.ndarray:
        """(3,) centre of mass of the rocket in body axes [m]."""
        return mass_properties(self)[1]

    def replace(self, **changes: Any) -> Params:
        """A copy with top-level groups replaced (``p.replace(air=...)``)."""
        return dataclasses.replace(self, **changes)
