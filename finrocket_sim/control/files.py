"""Controller files (controllers/*.yaml): read, check, build the `Controller`.

Every physical value is a leaf ``{value: ..., unit: ...}`` (an optional ``note``), as in
the presets and scenarios; units are converted to SI here, at the edge. A bad file
raises `ControllerError` (a `UserError`: exit code 2) naming the file, the key path and
the fix. The schema is in docs/control.md; in short::

    name: lqr                      # optional, default the file's stem
    type: lqr | pid | state_space
    rate: {value: 100, unit: Hz}   # or  period: {value: 10, unit: ms}
    delay_samples: 1               # computation delay, whole samples (default 1)
    roll: rate | angle             # what the roll channel tracks (default rate)
    resolve_roll: true             # rotate pitch/yaw commands by the roll angle
    fin_limit: {value: 30, unit: deg}
    channel_limits: {pitch: {value: 20, unit: deg}, ...}    # optional
    lqr: {...} | pid: {...} | state_space: {...}            # the one matching `type`
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from finrocket_sim.control import lqr, pid, state_space
from finrocket_sim.control.interface import ROLL_MODES, Controller, ControllerError
from finrocket_sim.control.mixing import CHANNEL_ORDER, COMMAND_NAMES
from finrocket_sim.core.units import to_si, units_of
from finrocket_sim.core.yamlio import read_yaml
from finrocket_sim.params.schema import Params

TYPES = ("lqr", "pid", "state_space")
#: the kind of each controller quantity -> its dimension in the units table (core/units.py)
DIMENSIONS = {
    "angle": "angle", "rate": "rate", "angle_time": "angle time", "time": "time",
    "frequency": "frequency",
    "gain": "ratio",  # U per unit of the tracked signal
    "gain_per_s": "per time", "gain_s": "time", "gain_s2": "time squared",
}
_TOP = {"name", "description", "type", "rate", "period", "delay_samples", "roll",
        "resolve_roll", "fin_limit", "channel_limits", "preset", *TYPES}


class _Reader:
    """Key-path-aware access to one file's mapping."""

    def __init__(self, source: str):
        self.source = source

    def fail(self, key: str, msg: str):
        raise ControllerError(f"{self.source}: '{key}' {msg}")

    def mapping(self, node: Any, key: str, allowed: set | None = None) -> dict:
        if not isinstance(node, dict):
            self.fail(key, f"must be a mapping, got {node!r}")
        if allowed is not None:
            bad = [k for k in node if k not in allowed]
            if bad:
                where = f"{key}.{bad[0]}" if key else str(bad[0])
                raise ControllerError(f"{self.source}: unknown key '{where}'; allowed here: "
                                      f"{', '.join(sorted(allowed))}")
        return node

    def quantity(self, node: Any, key: str, dim: str, *, positive: bool = True) -> float:
        units = {u: to_si(u) for u in units_of(DIMENSIONS[dim])}
        if not isinstance(node, dict) or "value" not in node:
            self.fail(key, f"must be a mapping {{value: ..., unit: {'|'.join(units)}}}, "
                           f"got {node!r}")
        self.mapping(node, key, {"value", "unit", "note", "source"})
        if node.get("unit") not in units:
            self.fail(f"{key}.unit".removeprefix("."),
                      f"is {node.get('unit')!r}; allowed: {', '.join(units)}")
        v = node["value"]
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            self.fail(f"{key}.value", f"must be a number, got {v!r}")
        if positive and v <= 0:
            self.fail(f"{key}.value", f"is {v!r}; it must be > 0")
        return float(v) * units[node["unit"]]

    def choice(self, node: Any, key: str, choices, default=None):
        if node is None:
            return default
        if node not in choices:
            self.fail(key, f"is {node!r}; choose one of {', '.join(map(str, choices))}")
        return node

    def boolean(self, node: Any, key: str, default: bool) -> bool:
        if node is None:
            return default
        if not isinstance(node, bool):
            self.fail(key, f"must be true or false, got {node!r}")
        return node


def read_controller_file(path: str | Path) -> tuple[dict, str]:
    """(mapping, source) of a controller YAML file."""
    return read_yaml(path, what="controller file", error=ControllerError), str(path)


def load_controller(path: str | Path, params: Params | None = None) -> Controller:
    """Build the controller of a file; params: the preset an LQR is designed on (default
    the file's ``preset``, else ``paper``)."""
    raw, source = read_controller_file(path)
    return controller_from_dict(raw, source=source, params=params,
                                default_name=Path(path).stem)


def controller_from_dict(raw: Any, *, source: str = "<dict>", params: Params | None = None,
                         default_name: str = "controller") -> Controller:
    """Build a `Controller` from a controller mapping (module docstring)."""
    rd = _Reader(source)
    rd.mapping(raw, "", _TOP)
    kind = rd.choice(raw.get("type"), "type", TYPES)
    if kind is None:
        rd.fail("type", f"is missing; choose one of {', '.join(TYPES)}")
    if ("rate" in raw) == ("period" in raw):
        rd.fail("rate", "give exactly one of 'rate' {value, unit: Hz} and 'period' "
                        "{value, unit: s|ms}")
    dt = (1.0 / rd.quantity(raw["rate"], "rate", "frequency") if "rate" in raw
          else rd.quantity(raw["period"], "period", "time"))
    delay = raw.get("delay_samples", 1)
    if isinstance(delay, bool) or not isinstance(delay, int) or delay < 0:
        rd.fail("delay_samples", f"must be a whole number of samples >= 0, got {delay!r}")
    roll_mode = rd.choice(raw.get("roll"), "roll", tuple(ROLL_MODES), "rate")
    resolve = rd.boolean(raw.get("resolve_roll"), "resolve_roll", True)
    fin_limit = (rd.quantity(raw["fin_limit"], "fin_limit", "angle")
                 if "fin_limit" in raw else None)
    ch_lim = [None, None, None]
    if "channel_limits" in raw:
        node = rd.mapping(raw["channel_limits"], "channel_limits", set(CHANNEL_ORDER))
        for i, axis in enumerate(CHANNEL_ORDER):
            if axis in node:
                ch_lim[i] = rd.quantity(node[axis], f"channel_limits.{axis}", "angle")
    if kind not in raw:
        rd.fail(kind, f"is missing: a 'type: {kind}' file needs a '{kind}' section")
    other = [t for t in TYPES if t != kind and t in raw]
    if other:
        rd.fail(other[0], f"does not belong in a 'type: {kind}' file; remove it")
    builder = {"lqr": _lqr, "pid": _pid, "state_space": _state_space}[kind]
    law = builder(rd, raw[kind], dt=dt, delay=delay, roll_mode=roll_mode,
                  params=params, preset=raw.get("preset", "paper"))
    name = raw.get("name", default_name)
    if not isinstance(name, str):
        rd.fail("name", "must be a string")
    return Controller(law, fin_limit=fin_limit, channel_limits=ch_lim, resolve_roll=resolve,
                      name=name)


# ---------------------------------------------------------------------------------------
_LQR_KEYS = {"servo", "servo_time_constant", "feedforward", "max_state", "max_input"}
_STATE_DIMS = {"phi": "angle", "theta": "angle", "psi": "angle", "phidot": "rate",
               "thetadot": "rate", "psidot": "rate", "int_theta": "angle_time",
               "int_psi": "angle_time", "int_phi": "angle_time", "int_phidot": "angle"}


def _lqr(rd: _Reader, node, *, dt, delay, roll_mode, params, preset):
    node = rd.mapping(node, "lqr", _LQR_KEYS)
    servo = rd.choice(node.get("servo"), "lqr.servo", lqr.SERVO_MODELS, "none")
    tau = None
    if servo == "first_order":
        if "servo_time_constant" not in node:
            rd.fail("lqr.servo_time_constant", "is missing; 'servo: first_order' needs it "
                                               "({value: 15, unit: ms})")
        tau = rd.quantity(node["servo_time_constant"], "lqr.servo_time_constant", "time")
    ff = rd.boolean(node.get("feedforward"), "lqr.feedforward", True)
    allowed_states = set(lqr.plant_states(roll_mode)) | {
        f"int_{t}" for t in lqr.tracked_states(roll_mode)}
    states = rd.mapping(node.get("max_state", {}), "lqr.max_state", allowed_states)
    max_state = {k: rd.quantity(v, f"lqr.max_state.{k}", _STATE_DIMS[k])
                 for k, v in states.items()}
    inputs = rd.mapping(node.get("max_input", {}), "lqr.max_input", set(COMMAND_NAMES))
    missing = [c for c in COMMAND_NAMES if c not in inputs]
    if missing:
        rd.fail(f"lqr.max_input.{missing[0]}", "is missing: give the largest acceptable "
                                               "command of every channel ({value, unit: deg})")
    max_input = {k: rd.quantity(v, f"lqr.max_input.{k}", "angle") for k, v in inputs.items()}
    if params is None:
        # reading a preset is heavy only for LQR files: load it where it is needed
        from finrocket_sim.params import load_preset
        params = load_preset(preset)
    spec = lqr.LQRSpec(dt=dt, delay=delay, roll_mode=roll_mode, servo=servo,
                       servo_time_constant=tau, feedforward=ff, max_state=max_state,
                       max_input=max_input)
    try:
        return lqr.design_lqr(params, spec).law
    except ControllerError as exc:
        raise ControllerError(f"{rd.source}: 'lqr': {exc}") from None


_PID_KEYS = {"kp", "ki", "kd", "derivative_filter"}


def _pid(rd: _Reader, node, *, dt, delay, roll_mode, params, preset):
    node = rd.mapping(node, "pid", set(CHANNEL_ORDER))
    gains = {}
    for axis in CHANNEL_ORDER:
        if axis not in node:
            continue
        ch = rd.mapping(node[axis], f"pid.{axis}", _PID_KEYS)
        rate = axis == "roll" and roll_mode == "rate"
        dims = (("gain_s", "gain", "gain_s2") if rate else ("gain", "gain_per_s", "gain_s"))
        vals = {}
        for key, dim in zip(("kp", "ki", "kd"), dims, strict=True):
            vals[key] = (rd.quantity(ch[key], f"pid.{axis}.{key}", dim, positive=False)
                         if key in ch else 0.0)
        tf = (rd.quantity(ch["derivative_filter"], f"pid.{axis}.derivative_filter", "time")
              if "derivative_filter" in ch else 0.0)
        gains[axis] = pid.PIDGains(kp=vals["kp"], ki=vals["ki"], kd=vals["kd"], filter_time=tf)
    return pid.pid_law(gains, dt=dt, delay=delay, roll_mode=roll_mode)


_SS_KEYS = {"A", "B", "C", "D", "inputs", "outputs", "integrators"}


def _state_space(rd: _Reader, node, *, dt, delay, roll_mode, params, preset):
    node = rd.mapping(node, "state_space", _SS_KEYS)
    for key in ("C", "D", "inputs", "outputs"):
        if key not in node:
            rd.fail(f"state_space.{key}", "is missing")

    def matrix(key):
        try:
            m = np.array(node.get(key, []), dtype=float)
        except (TypeError, ValueError):
            rd.fail(f"state_space.{key}", "must be a list of rows of numbers")
        if m.size and m.ndim != 2:
            rd.fail(f"state_space.{key}", "must be a list of rows of numbers")
        return m

    ins, outs = node["inputs"], node["outputs"]
    for key, names in (("inputs", ins), ("outputs", outs)):
        if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
            rd.fail(f"state_space.{key}", "must be a list of names")
    try:
        return state_space.state_space_law(
            matrix("A"), matrix("B"), matrix("C"), matrix("D"), dt=dt, inputs=ins,
            outputs=outs, delay=delay, roll_mode=roll_mode,
            integrators=node.get("integrators", ()))
    except ControllerError as exc:
        raise ControllerError(f"{rd.source}: {exc}") from None
