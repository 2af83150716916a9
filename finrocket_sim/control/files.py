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

from pathlib import Path
from typing import Any

import numpy as np

from finrocket_sim.control import lqr, pid, state_space
from finrocket_sim.control.interface import ROLL_MODES, Controller, ControllerError
from finrocket_sim.control.mixing import CHANNEL_ORDER, COMMAND_NAMES
from finrocket_sim.core.units import parse_quantity
from finrocket_sim.core.yamlio import KeyReader, read_yaml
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


def _quantity(rd: KeyReader, node: Any, key: str, kind: str, *, positive: bool = True) -> float:
    """A ``{value, unit}`` leaf of a controller kind (`DIMENSIONS`) in SI; a leaf may carry a
    ``note`` and a ``source`` as free text."""
    return parse_quantity(node, DIMENSIONS[kind], source=rd.source, key=key,
                          check="positive" if positive else "any", error=rd.error,
                          comment_keys=("note", "source"))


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
    rd = KeyReader(source, ControllerError)
    rd.document(raw, "controller file", _TOP)
    kind = rd.choice(raw, "type", TYPES)
    if ("rate" in raw) == ("period" in raw):
        raise rd.err("rate", "give exactly one of 'rate' {value, unit: Hz} and 'period' "
                             "{value, unit: s|ms}")
    dt = (1.0 / _quantity(rd, raw["rate"], "rate", "frequency") if "rate" in raw
          else _quantity(rd, raw["period"], "period", "time"))
    delay = rd.integer(raw, "delay_samples", lo=0, default=1)
    roll_mode = rd.choice(raw, "roll", ROLL_MODES, default="rate")
    resolve = rd.boolean(raw, "resolve_roll", default=True)
    fin_limit = (_quantity(rd, raw["fin_limit"], "fin_limit", "angle")
                 if "fin_limit" in raw else None)
    ch_lim = [None, None, None]
    if "channel_limits" in raw:
        node = rd.mapping(raw["channel_limits"], "channel_limits", CHANNEL_ORDER)
        for i, axis in enumerate(CHANNEL_ORDER):
            if axis in node:
                ch_lim[i] = _quantity(rd, node[axis], f"channel_limits.{axis}", "angle")
    if kind not in raw:
        raise rd.err(kind, f"is missing; a 'type: {kind}' file needs a '{kind}' section")
    other = [t for t in TYPES if t != kind and t in raw]
    if other:
        raise rd.err(other[0], f"does not belong in a 'type: {kind}' file; remove it")
    builder = {"lqr": _lqr, "pid": _pid, "state_space": _state_space}[kind]
    law = builder(rd, raw[kind], dt=dt, delay=delay, roll_mode=roll_mode,
                  params=params, preset=raw.get("preset", "paper"))
    name = raw.get("name", default_name)
    if not isinstance(name, str):
        raise rd.err("name", f"is {name!r}; it must be a string")
    return Controller(law, fin_limit=fin_limit, channel_limits=ch_lim, resolve_roll=resolve,
                      name=name)


# ---------------------------------------------------------------------------------------
_LQR_KEYS = {"servo", "servo_time_constant", "feedforward", "max_state", "max_input"}
_STATE_DIMS = {"phi": "angle", "theta": "angle", "psi": "angle", "phidot": "rate",
               "thetadot": "rate", "psidot": "rate", "int_theta": "angle_time",
               "int_psi": "angle_time", "int_phi": "angle_time", "int_phidot": "angle"}


def _lqr(rd: KeyReader, node, *, dt, delay, roll_mode, params, preset):
    node = rd.mapping(node, "lqr", _LQR_KEYS)
    servo = rd.choice(node, "servo", lqr.SERVO_MODELS, at="lqr", default="none")
    tau = None
    if servo == "first_order":
        if "servo_time_constant" not in node:
            raise rd.err("lqr.servo_time_constant", "is missing; 'servo: first_order' needs "
                                                    "it ({value: 15, unit: ms})")
        tau = _quantity(rd, node["servo_time_constant"], "lqr.servo_time_constant", "time")
    ff = rd.boolean(node, "feedforward", at="lqr", default=True)
    allowed_states = set(lqr.plant_states(roll_mode)) | {
        f"int_{t}" for t in lqr.tracked_states(roll_mode)}
    states = rd.mapping(node.get("max_state", {}), "lqr.max_state", allowed_states)
    max_state = {k: _quantity(rd, v, f"lqr.max_state.{k}", _STATE_DIMS[k])
                 for k, v in states.items()}
    inputs = rd.mapping(node.get("max_input", {}), "lqr.max_input", COMMAND_NAMES)
    missing = [c for c in COMMAND_NAMES if c not in inputs]
    if missing:
        raise rd.err(f"lqr.max_input.{missing[0]}", "is missing; give the largest acceptable "
                                                    "command of every channel "
                                                    "({value, unit: deg})")
    max_input = {k: _quantity(rd, v, f"lqr.max_input.{k}", "angle")
                 for k, v in inputs.items()}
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


def _pid(rd: KeyReader, node, *, dt, delay, roll_mode, params, preset):
    node = rd.mapping(node, "pid", CHANNEL_ORDER)
    gains = {}
    for axis in CHANNEL_ORDER:
        if axis not in node:
            continue
        ch = rd.mapping(node[axis], f"pid.{axis}", _PID_KEYS)
        rate = axis == "roll" and roll_mode == "rate"
        dims = (("gain_s", "gain", "gain_s2") if rate else ("gain", "gain_per_s", "gain_s"))
        vals = {}
        for key, dim in zip(("kp", "ki", "kd"), dims, strict=True):
            vals[key] = (_quantity(rd, ch[key], f"pid.{axis}.{key}", dim, positive=False)
                         if key in ch else 0.0)
        tf = (_quantity(rd, ch["derivative_filter"], f"pid.{axis}.derivative_filter", "time")
              if "derivative_filter" in ch else 0.0)
        gains[axis] = pid.PIDGains(kp=vals["kp"], ki=vals["ki"], kd=vals["kd"], filter_time=tf)
    return pid.pid_law(gains, dt=dt, delay=delay, roll_mode=roll_mode)


_SS_KEYS = {"A", "B", "C", "D", "inputs", "outputs", "integrators"}


def _state_space(rd: KeyReader, node, *, dt, delay, roll_mode, params, preset):
    node = rd.mapping(node, "state_space", _SS_KEYS)
    for key in ("C", "D", "inputs", "outputs"):
        if key not in node:
            raise rd.err(f"state_space.{key}", "is missing")

    def matrix(key):
        try:
            m = np.array(node.get(key, []), dtype=float)
        except (TypeError, ValueError):
            raise rd.err(f"state_space.{key}", "must be a list of rows of numbers") from None
        if m.size and m.ndim != 2:
            raise rd.err(f"state_space.{key}", "must be a list of rows of numbers")
        return m

    ins, outs = node["inputs"], node["outputs"]
    for key, names in (("inputs", ins), ("outputs", outs)):
        if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
            raise rd.err(f"state_space.{key}", "must be a list of names")
    try:
        return state_space.state_space_law(
            matrix("A"), matrix("B"), matrix("C"), matrix("D"), dt=dt, inputs=ins,
            outputs=outs, delay=delay, roll_mode=roll_mode,
            integrators=node.get("integrators", ()))
    except ControllerError as exc:
        raise ControllerError(f"{rd.source}: {exc}") from None
