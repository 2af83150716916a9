"""Preset files: find the shipped ones, read one, check it, and describe the result.

Every quantity in a preset is written as a mapping::

    area: {value: 0.0094, unit: m^2, source: identified, note: "why this value"}

`unit` must be one of the field's dimension (degrees are converted to radians here, at
the edge; `finrocket_sim.core.units`), `source` is one of ``paper``, ``measured``,
``identified``, ``assumed``. Loading rejects unknown keys, wrong types, wrong units and
non-physical values with a `ParamError` that names the file, the key path and what is
allowed.
"""

from __future__ import annotations

import functools
import math
from dataclasses import fields
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from finrocket_sim.core.key_reader import KeyReader
from finrocket_sim.core.units import dimension_of, parse_quantities, parse_quantity
from finrocket_sim.core.yamlio import decode_text, parse_yaml, read_bytes
from finrocket_sim.params.mass import mass_properties
from finrocket_sim.params.schema import (
    SOURCES,
    Air,
    Bearing,
    Body,
    Fins,
    Gimbal,
    Imu,
    MassParts,
    ParamError,
    Params,
    Servo,
    Simulation,
)

__all__ = ["describe", "load_preset", "params_from_dict", "preset_names", "preset_path"]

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
    data = read_bytes(path, what="preset file", error=ParamError)
    return _parse_preset(str(path), decode_text(data, source=str(path), error=ParamError))


@functools.lru_cache(maxsize=64)
def _parse_preset(source: str, text: str) -> Params:
    """A preset's text, parsed once: the YAML reader is pure Python (~50 ms for the paper
    preset), and a sweep or an envelope loads the same preset for every run. Keyed by the
    text itself, so an edited file is read anew; Params are frozen, so sharing is safe; a
    text that fails is not cached."""
    return params_from_dict(parse_yaml(text, source=source, error=ParamError), source=source)


def params_from_dict(raw: Any, *, source: str = "<dict>", check: bool = True) -> Params:
    """Build and validate `Params` from a preset mapping (as read from YAML).

    check=False skips the cross-field physics checks (used while identifying values).
    """
    reader = KeyReader(source, ParamError)
    reader.document(raw, "preset", {"name", "description", *_GROUPS})
    missing = [g for g in _GROUPS if g not in raw]
    if missing:
        raise reader.err(missing[0], f"is missing; a preset has every group of "
                                     f"{', '.join(_GROUPS)}")
    groups = {}
    for gname, cls in _GROUPS.items():
        groups[gname] = _build(cls, raw[gname], reader, gname)
    name = raw.get("name", Path(source).stem)
    if not isinstance(name, str):
        raise reader.err("name", f"is {name!r}; it must be a string")
    p = Params(name=name, source=source, **groups)
    if check:
        check_physics(p)
    return p


def _build(cls, raw: Any, reader: KeyReader, path: str):
    raw = reader.mapping(raw, path, [f.name for f in fields(cls)])
    kwargs = {}
    for f in fields(cls):
        key = f"{path}.{f.name}"
        kind = f.metadata.get("kind")
        if f.name not in raw:
            if kind == "list":
                kwargs[f.name] = ()
                continue
            raise reader.err(key, f"is missing; give it ({f.metadata.get('doc', '')})")
        leaf = raw[f.name]
        if kind == "group":
            kwargs[f.name] = _build(Bearing, leaf, reader, key)
        elif kind == "setting":
            kwargs[f.name] = _setting(raw, f, reader, path)
        else:
            kwargs[f.name] = _quantity(leaf, f, reader.source, key)
    return cls(**kwargs)


def _setting(group: dict, f, reader: KeyReader, path: str):
    choices = f.metadata.get("choices")
    if choices is not None:
        return reader.choice(group, f.name, choices, at=path)
    return reader.integer(group, f.name, at=path, lo=1)


def _quantity(leaf: Any, f, source: str, key: str):
    meta = f.metadata
    kw = dict(source=source, key=key, check=meta["check"], reason=meta["reason"],
              error=ParamError, tags={"source": SOURCES})
    if meta["kind"] == "list":
        return parse_quantities(leaf, dimension_of(meta["unit"]), **kw)
    return parse_quantity(leaf, dimension_of(meta["unit"]), **kw)


def check_physics(p: Params) -> None:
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
