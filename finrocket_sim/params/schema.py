"""Rig parameters: frozen dataclasses in SI units, loaded from validated YAML presets.

Every quantity in a preset is written as a mapping::

    area: {value: 0.0094, unit: m^2, source: identified, note: "why this value"}

`unit` must be one the field accepts (degrees are converted to radians here, at the
edge), `source` is one of ``paper``, ``measured``, ``identified``, ``assumed``. Loading
rejects unknown keys, wrong types, wrong units and non-physical values with a
`ParamError` that names the file, the key path and what is allowed.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field, fields
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from finrocket_sim.core.errors import UserError

SOURCES = ("paper", "measured", "identified", "assumed")

# accepted unit spellings -> factor to the field's SI unit
_UNIT_FACTORS: dict[str, dict[str, float]] = {
    "m": {"m": 1.0, "mm": 1e-3},
    "m^2": {"m^2": 1.0, "mm^2": 1e-6},
    "kg": {"kg": 1.0, "g": 1e-3},
    "kg/m^3": {"kg/m^3": 1.0},
    "m/s": {"m/s": 1.0},
    "rad": {"rad": 1.0, "deg": math.pi / 180.0},
    "rad/s": {"rad/s": 1.0, "deg/s": math.pi / 180.0},
    "1/rad": {"1/rad": 1.0, "1/deg": 180.0 / math.pi},
    "-": {"-": 1.0},
    "N m": {"N m": 1.0},
    "N m s/rad": {"N m s/rad": 1.0},
    "N m/rad": {"N m/rad": 1.0},
    "s": {"s": 1.0, "ms": 1e-3},
    "kg m^2": {"kg m^2": 1.0},
}


# outward span axis of fin i in body axes: mounted at roll angle (i-1)*90 deg (exact values,
# so that no round-off leaks products of inertia into the model)
FIN_SPAN_AXES = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]])


class ParamError(UserError, ValueError):
    """A preset is malformed; the message names the file, the key path and the fix."""


def quantity(unit: str, doc: str, *, check: str = "positive", default: Any = dataclasses.MISSING):
    """A dataclass field holding an SI quantity read from a ``{value, unit, source}`` leaf.

    check: ``positive`` (> 0), ``nonneg`` (>= 0), ``negative`` (< 0), ``any``, or
    ``unit_interval`` (0..1).
    """
    meta = {"unit": unit, "doc": doc, "check": check, "kind": "quantity"}
    if default is dataclasses.MISSING:
        return field(metadata=meta)
    return field(default=default, metadata=meta)


def quantity_list(unit: str, doc: str, *, check: str = "any"):
    """A field holding a tuple of SI quantities (``value`` is a YAML list)."""
    return field(
        default=(), metadata={"unit": unit, "doc": doc, "check": check, "kind": "list"}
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
                           check="negative")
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
    crossflow_cdc: float = quantity("-", "viscous cross-flow drag coefficient (Allen-Perkins)",
                                    check="nonneg")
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


@dataclass(frozen=True)
class Imu:
    """The IMU on the rocket at the pivot."""

    gyro_range: float = quantity("rad/s", "gyro saturation per axis")
    gyro_noise: float = quantity("rad/s", "gyro white-noise standard deviation", check="nonneg")
    attitude_noise: float = quantity("rad", "attitude white-noise standard deviation",
                                     check="nonneg")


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


# ---------------------------------------------------------------------------
# mass model: the rocket as parts with their own mass and geometry
# ---------------------------------------------------------------------------
def rocket_parts(p: Params) -> list[tuple[str, float, np.ndarray, np.ndarray]]:
    """The rocket's parts as (name, mass [kg], centre (3,) [m], inertia about own centre (3,3)).

    Tube: thin-walled cylinder. Fins: thin rectangular plates in their mount planes.
    Servos: point masses. Roll race: thin ring about x at x=0. Ballast: point on the axis.
    """
    b, f, m = p.body, p.fins, p.parts
    out = []
    r = b.width / 2
    xc = b.x_nose - b.length / 2
    jt = b.tube_mass
    out.append(("tube", jt, np.array([xc, 0, 0.0]),
                np.diag([jt * r**2, jt * (r**2 / 2 + b.length**2 / 12),
                         jt * (r**2 / 2 + b.length**2 / 12)])))
    for i, rad in enumerate(FIN_SPAN_AXES):
        # thin plate: chord extent along x, span extent along `rad`; its mass sits at the CP
        jc, js = f.mass * f.chord**2 / 12, f.mass * f.span**2 / 12
        inertia = (jc * (np.eye(3) - np.outer([1.0, 0, 0], [1.0, 0, 0]))  # chord extent
                   + js * (np.eye(3) - np.outer(rad, rad)))  # span extent
        out.append((f"fin{i + 1}", f.mass, np.array([f.x_cp, 0, 0]) + f.r_cp * rad, inertia))
        out.append((f"servo{i + 1}", m.servo_mass,
                    np.array([m.servo_x, 0, 0]) + m.servo_r * rad, np.zeros((3, 3))))
    jr = m.race_mass * m.race_radius**2
    out.append(("roll_race", m.race_mass, np.zeros(3), np.diag([jr, jr / 2, jr / 2])))
    out.append(("ballast", m.ballast_mass, np.array([m.ballast_x, 0, 0]), np.zeros((3, 3))))
    return out


def mass_properties(p: Params) -> tuple[float, np.ndarray, np.ndarray]:
    """Total mass [kg], CM (3,) [m] and inertia (3,3) about the CM [kg m^2] of the rocket."""
    return combine_parts(rocket_parts(p))


def combine_parts(parts) -> tuple[float, np.ndarray, np.ndarray]:
    """Mass [kg], CM (3,) [m] and inertia about the CM (3,3) [kg m^2] of `rocket_parts` rows."""
    mass = sum(pm for _, pm, _, _ in parts)
    cm = sum(pm * c for _, pm, c, _ in parts) / mass
    inertia = np.zeros((3, 3))
    for _, pm, c, jc in parts:
        d = c - cm
        inertia += jc + pm * (d @ d * np.eye(3) - np.outer(d, d))
    # mirror-image parts cancel only to round-off: clear what is below 1e-12 of the trace
    # (so that exact symmetries, e.g. zero products of inertia, stay exact downstream)
    inertia[np.abs(inertia) < 1e-12 * np.trace(inertia)] = 0.0
    cm[np.abs(cm) < 1e-12] = 0.0
    return mass, cm, inertia


# ---------------------------------------------------------------------------
# loading and validation
# ---------------------------------------------------------------------------
_GROUPS = {
    "air": Air, "fins": Fins, "body": Body, "parts": MassParts, "gimbal": Gimbal,
    "servo": Servo, "imu": Imu, "simulation": Simulation,
}
_BEARING_AXES = ("roll", "pitch", "yaw")


def preset_names() -> list[str]:
    """Names of the presets shipped with the package."""
    d = resources.files("finrocket_sim.params") / "presets"
    return sorted(p.name[:-5] for p in d.iterdir() if p.name.endswith(".yaml"))


def preset_path(name: str) -> Path:
    """Path of a shipped preset."""
    return Path(str(resources.files("finrocket_sim.params") / "presets" / f"{name}.yaml"))


def load_preset(name_or_path: str | Path) -> Params:
    """Load a shipped preset by name, or a preset file by path."""
    s = str(name_or_path)
    if s.endswith((".yaml", ".yml")) or "/" in s:
        path = Path(s)
    else:
        if s not in preset_names():
            raise ParamError(
                f"unknown preset '{s}': choose one of {', '.join(preset_names())} "
                "or give the path of a .yaml preset file")
        path = preset_path(s)
    if not path.is_file():
        raise ParamError(f"{path}: no such preset file")
    try:
        raw = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise ParamError(f"{path}: not valid YAML: {exc}") from None
    return params_from_dict(raw, source=str(path))


def params_from_dict(raw: Any, *, source: str = "<dict>", check: bool = True) -> Params:
    """Build and validate `Params` from a preset mapping (as read from YAML).

    check=False skips the cross-field physics checks (used while identifying values).
    """
    if not isinstance(raw, dict):
        raise ParamError(f"{source}: a preset is a mapping of groups, got {type(raw).__name__}")
    allowed = {"name", "description", *_GROUPS}
    _reject_unknown(raw, allowed, source, "")
    missing = [g for g in _GROUPS if g not in raw]
    if missing:
        raise ParamError(f"{source}: missing group(s) {', '.join(missing)}")
    groups = {}
    for gname, cls in _GROUPS.items():
        groups[gname] = _build(cls, raw[gname], source, gname)
    name = raw.get("name", Path(source).stem)
    if not isinstance(name, str):
        raise ParamError(f"{source}: key 'name' must be a string")
    p = Params(name=name, source=source, **groups)
    if check:
        _check_physics(p)
    return p


def _reject_unknown(d: dict, allowed: set, source: str, path: str) -> None:
    for k in d:
        if k not in allowed:
            where = f"{path}.{k}" if path else str(k)
            raise ParamError(
                f"{source}: unknown key '{where}'; allowed here: {', '.join(sorted(allowed))}")


def _build(cls, raw: Any, source: str, path: str):
    if not isinstance(raw, dict):
        raise ParamError(f"{source}: '{path}' must be a mapping of parameters")
    names = {f.name for f in fields(cls)}
    _reject_unknown(raw, names, source, path)
    kwargs = {}
    for f in fields(cls):
        key = f"{path}.{f.name}"
        kind = f.metadata.get("kind")
        if f.name not in raw:
            if kind == "list":
                kwargs[f.name] = ()
                continue
            raise ParamError(f"{source}: missing key '{key}' ({f.metadata.get('doc', '')})")
        leaf = raw[f.name]
        if kind == "group":
            kwargs[f.name] = _build(Bearing, leaf, source, key)
        elif kind == "setting":
            kwargs[f.name] = _setting(leaf, f, source, key)
        else:
            kwargs[f.name] = _quantity(leaf, f, source, key)
    return cls(**kwargs)


def _setting(leaf: Any, f, source: str, key: str):
    choices = f.metadata.get("choices")
    if choices is not None:
        if leaf not in choices:
            raise ParamError(f"{source}: '{key}' is {leaf!r}; allowed: {', '.join(choices)}")
        return leaf
    if isinstance(leaf, bool) or not isinstance(leaf, int) or leaf < 1:
        raise ParamError(f"{source}: '{key}' must be a positive integer, got {leaf!r}")
    return leaf


def _quantity(leaf: Any, f, source: str, key: str):
    unit = f.metadata["unit"]
    accepted = _UNIT_FACTORS[unit]
    if not isinstance(leaf, dict) or "value" not in leaf:
        raise ParamError(
            f"{source}: '{key}' must be a mapping {{value: ..., unit: {unit}, source: "
            f"{'|'.join(SOURCES)}}}, got {leaf!r}")
    _reject_unknown(leaf, {"value", "unit", "source", "note"}, source, key)
    if leaf.get("unit") not in accepted:
        raise ParamError(
            f"{source}: '{key}.unit' is {leaf.get('unit')!r}; allowed: {', '.join(accepted)}")
    if leaf.get("source") not in SOURCES:
        raise ParamError(
            f"{source}: '{key}.source' is {leaf.get('source')!r}; allowed: {', '.join(SOURCES)}")
    factor = accepted[leaf["unit"]]
    value = leaf["value"]
    if f.metadata["kind"] == "list":
        if not isinstance(value, list) or not all(_is_number(v) for v in value):
            raise ParamError(f"{source}: '{key}.value' must be a list of numbers")
        vals = tuple(float(v) * factor for v in value)
        for v in vals:
            _check_value(v, f.metadata["check"], source, key, unit)
        return vals
    if not _is_number(value):
        raise ParamError(f"{source}: '{key}.value' must be a number, got {value!r}")
    v = float(value) * factor
    _check_value(v, f.metadata["check"], source, key, unit)
    return v


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _check_value(v: float, check: str, source: str, key: str, unit: str) -> None:
    ok = {"positive": v > 0, "nonneg": v >= 0, "negative": v < 0, "any": True,
          "unit_interval": 0 <= v <= 1}[check]
    if not ok:
        need = {"positive": "> 0", "nonneg": ">= 0", "negative": "< 0 (behind the CM)",
                "unit_interval": "between 0 and 1"}[check]
        raise ParamError(f"{source}: '{key}' is {v:g} {unit}; it must be {need}")


def _check_physics(p: Params) -> None:
    """Cross-field checks: a rig that can exist and a model that applies."""
    src = p.source
    f, b = p.fins, p.body
    if f.r_cp <= b.width / 2:
        raise ParamError(
            f"{src}: 'fins.r_cp' {f.r_cp:g} m must lie outside the body radius "
            f"(body.width/2 = {b.width / 2:g} m)")
    tail = b.x_nose - b.length
    if not tail <= f.x_cp <= b.x_nose:
        raise ParamError(
            f"{src}: 'fins.x_cp' {f.x_cp:g} m must lie on the body, between its tail "
            f"{tail:g} m and its nose {b.x_nose:g} m (body.x_nose - body.length)")
    if len(f.stall_alpha) != len(f.stall_cl):
        raise ParamError(f"{src}: 'fins.stall_alpha' and 'fins.stall_cl' must have equal length")
    if f.stall_alpha:
        a = np.asarray(f.stall_alpha)
        if a[0] <= 0 or np.any(np.diff(a) <= 0) or a[-1] > math.pi + 1e-12:
            raise ParamError(f"{src}: 'fins.stall_alpha' must ascend strictly within (0, 180] deg")
        slope = f.stall_cl[0] / a[0]
        if abs(slope - f.lift_slope) > 1e-6 * f.lift_slope:
            raise ParamError(
                f"{src}: the first lift-curve point (fins.stall_alpha[0], fins.stall_cl[0]) "
                f"must lie on the linear lift line: cl/alpha = {slope:.6g} /rad but "
                f"fins.lift_slope = {f.lift_slope:.6g} /rad")
    for axis in _BEARING_AXES:
        br: Bearing = getattr(p.gimbal, axis)
        if br.coulomb > br.static:
            raise ParamError(
                f"{src}: 'gimbal.{axis}.coulomb' {br.coulomb:g} N m exceeds "
                f"'gimbal.{axis}.static' {br.static:g} N m; sliding friction cannot exceed static")
    if p.servo.deflection_range > math.radians(90):
        raise ParamError(f"{src}: 'servo.deflection_range' must be at most 90 deg")
    mass, cm, inertia = mass_properties(p)
    if np.linalg.norm(cm) > 1e-3:
        raise ParamError(
            f"{src}: the rocket's CM is at x = {cm[0]:+.4f} m, not on the pivot; adjust "
            "'parts.ballast_mass' / 'parts.ballast_x' (the gimbal holds the rocket at its CM)")
    ev = np.linalg.eigvalsh(inertia)
    if ev[0] <= 0 or ev[0] + ev[1] < ev[2] * (1 - 1e-12):
        raise ParamError(f"{src}: the parts give a non-physical inertia {ev}")
    dt = p.simulation.timestep
    if dt > 0.01:
        raise ParamError(f"{src}: 'simulation.timestep' {dt:g} s is too coarse; use <= 0.01 s")


def describe(p: Params) -> str:
    """Human-readable listing of the resolved parameters with units."""
    lines = [f"preset: {p.name}  ({p.source})"]
    for gname in _GROUPS:
        g = getattr(p, gname)
        lines.append(f"[{gname}]")
        for f in fields(g):
            v = getattr(g, f.name)
            if f.metadata.get("kind") == "group":
                for bf in fields(v):
                    lines.append(f"  {f.name}.{bf.name:<18} {getattr(v, bf.name):>12.6g} "
                                 f"{bf.metadata['unit']:<10} {bf.metadata['doc']}")
                continue
            unit = f.metadata.get("unit", "")
            if isinstance(v, tuple):
                vs = "[" + ", ".join(f"{x:.4g}" for x in v) + "]"
                lines.append(f"  {f.name:<25} {vs} {unit}  {f.metadata['doc']}")
            elif isinstance(v, float):
                lines.append(f"  {f.name:<25} {v:>12.6g} {unit:<10} {f.metadata['doc']}")
            else:
                lines.append(f"  {f.name:<25} {v!s:>12} {'':<10} {f.metadata['doc']}")
    m, cm, j = mass_properties(p)
    lines.append("[derived]")
    lines.append(f"  dynamic_pressure          {p.q:>12.6g} Pa")
    lines.append(f"  mass                      {m:>12.6g} kg")
    lines.append(f"  J_xx, J_yy, J_zz          {j[0, 0]:.6g}, {j[1, 1]:.6g}, {j[2, 2]:.6g} kg m^2")
    lines.append(f"  J_xx / J_yy               {j[0, 0] / j[1, 1]:>12.6g}")
    lines.append(f"  body planform A_b         {p.body.planform_area:>12.6g} m^2")
    return "\n".join(lines)
