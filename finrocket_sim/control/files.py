"""Controller files (controllers/*.yaml): read, check, build the `Controller`.

Every physical value is a leaf ``{value: ..., unit: ...}`` (an optional ``note``), as in
the presets and scenarios; units are converted to SI here, at the edge. A bad file
raises `ControllerError` (a `UserError`: exit code 2) naming the file, the key path and
the fix. Every number is checked against its range before anything is built: the rate or
period (`MIN_PERIOD`, the preset's physics step, `MAX_PERIOD`), the delay (`MAX_DELAY`,
and `MAX_LAW_STATES` for the states its delay line adds), gains and matrix entries
(`MAX_GAIN`), limits (`MAX_LIMIT`), time constants and Bryson maxima (`BRYSON_RANGE`).
The schema is in docs/control.md; in short::

    name: lqr                      # optional, default the file's stem
    type: lqr | pid | state_space
    rate: {value: 100, unit: Hz}   # or  period: {value: 10, unit: ms}
    delay_samples: 1               # computation delay, whole samples (default 1)
    roll: rate | angle             # what the roll channel tracks (default rate)
    resolve_roll: true             # rotate pitch/yaw commands by the roll angle
    resolver_lead: false           # ... by the angle predicted for when they act (docs/spin.md)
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
from finrocket_sim.core.key_reader import KeyReader
from finrocket_sim.core.units import parse_quantity
from finrocket_sim.core.yamlio import read_yaml
from finrocket_sim.params.schema import Params

TYPES = ("lqr", "pid", "state_space", "sil")
#: the kind of each controller quantity -> its dimension in the units table (core/units.py)
DIMENSIONS = {
    "angle": "angle", "rate": "rate", "angle_time": "angle time", "time": "time",
    "frequency": "frequency",
    "gain": "ratio",  # U per unit of the tracked signal
    "gain_per_s": "per time", "gain_s": "time", "gain_s2": "time squared",
}
_TOP = {"name", "description", "type", "rate", "period", "delay_samples", "roll",
        "resolve_roll", "resolver_lead", "fin_limit", "channel_limits", "preset", "library",
        *TYPES}
#: the keys of a compiled flight controller's file (type: sil; finrocket_sim/control/sil.py)
_SIL_TOP = {"name", "description", "type", "rate", "period", "delay_samples", "roll",
            "fin_limit", "library"}

#: shortest controller period [s] (10 kHz): ten times faster than the fastest servo
#: update rates (digital servos take commands at up to 1 kHz); with a preset the period
#: must also be at least one of its physics steps, since the plant reads a command per step
MIN_PERIOD = 1e-4
#: longest controller period [s] (0.1 Hz): the rig's attitude modes lie at 1-10 rad/s, so a
#: loop sampled this slowly cannot hold them; also the bound of every time constant
MAX_PERIOD = 10.0
#: longest computation delay [s]: ten times the delay margins of the shipped designs
#: (about 0.1 s, docs/control.md): no loop holds the rig through a delay this long
MAX_DELAY = 1.0
#: most states a law may have with its delay line (3 commands a sample of delay). The
#: design's analysis (`finrocket_sim.control.design`) holds the loop's frequency response
#: at 6000 frequencies: about 2 x 16 x 6000 n^2 bytes for the n states of law and plant
#: (12), measured 0.5 GB at 39 law states and 1.2 GB at 69; 48 keeps it near 0.7 GB, and
#: leaves the shipped laws (9 states) 13 samples of delay
MAX_LAW_STATES = 48
#: largest magnitude of a gain and of a state-space matrix entry [SI: rad of fin command
#: per rad, per rad/s, per rad s]. A gain of 1e6 swings the fins across their whole range
#: (+-35 deg, 0.6 rad) on a microradian of error, a hundred times below the IMU's
#: resolution: no working controller comes near it, and products of such entries stay far
#: from overflowing a double
MAX_GAIN = 1e6
#: largest fin or channel command limit [rad]: no servo turns a fin past 90 deg (a preset
#: with a larger deflection range is refused)
MAX_LIMIT = math.radians(90.0)
#: range of a Bryson maximum [SI]: its weight 1 / max^2 then lies within 1e-8 .. 1e8, so the
#: weights of one design differ by at most 1e16, what the Riccati solver resolves in double
#: precision (and 1e-4 rad is 0.006 deg, below the IMU's resolution)
BRYSON_RANGE = (1e-4, 1e4)


def _quantity(rd: KeyReader, node: Any, key: str, kind: str, *, positive: bool = True,
              lo: float | None = None, hi: float | None = None, why: str = "") -> float:
    """A ``{value, unit}`` leaf of a controller kind (`DIMENSIONS`) in SI, within lo .. hi
    (why: the reason for the range, for the message); a leaf may carry a ``note`` and a
    ``source`` as free text."""
    return parse_quantity(node, DIMENSIONS[kind], source=rd.source, key=key,
                          check="positive" if positive else "any", lo=lo, hi=hi, reason=why,
                          error=rd.error, comment_keys=("note", "source"))


def _period(rd: KeyReader, raw: dict, params: Params | None) -> float:
    """The controller period [s] of the file's ``rate`` or ``period``: at least one physics
    step of the preset (when one is given) and `MIN_PERIOD`, at most `MAX_PERIOD`."""
    if ("rate" in raw) == ("period" in raw):
        raise rd.err("rate", "give exactly one of 'rate' {value, unit: Hz} and 'period' "
                             "{value, unit: s|ms}")
    shortest, why = MIN_PERIOD, f"{MIN_PERIOD * 1e3:g} ms"
    if params is not None and params.simulation.timestep > MIN_PERIOD:
        shortest = params.simulation.timestep
        why = f"one physics step of preset {params.name}, {shortest * 1e3:g} ms,"
    why = f"a period from {why} to {MAX_PERIOD:g} s"
    if "rate" in raw:
        return 1.0 / _quantity(rd, raw["rate"], "rate", "frequency", lo=1.0 / MAX_PERIOD,
                               hi=1.0 / shortest, why=why)
    return _quantity(rd, raw["period"], "period", "time", lo=shortest, hi=MAX_PERIOD, why=why)


def _law_with_delay(rd: KeyReader, raw: dict, dt: float, build) -> Any:
    """The law of `build(delay)` at the file's ``delay_samples``: at most `MAX_DELAY`
    seconds at period dt (or one sample), and at most what keeps the law's states with its
    delay line within `MAX_LAW_STATES`, checked before the law is built with it (a delay
    line of 1e9 samples would take gigabytes)."""
    delay = rd.integer(raw, "delay_samples", lo=0, default=1)
    # one sample is always allowed: the default, a loop that writes at the next tick
    by_time = max(1, math.floor(MAX_DELAY / dt * (1 + 1e-9)))
    if delay <= min(by_time, MAX_LAW_STATES // 3):
        law = build(delay)
        if law.nx + 3 * delay <= MAX_LAW_STATES:
            return law
        nx = law.nx
    else:  # the law's own states, for the bound: built without a delay line (cheap)
        nx = build(0).nx
    by_states = (MAX_LAW_STATES - nx) // 3
    if by_time < by_states:
        why = f"at most {MAX_DELAY:g} s, or one sample, at the {dt * 1e3:g} ms period"
    else:
        why = (f"the law's {nx} states and 3 a sample of delay make at most "
               f"{MAX_LAW_STATES} states, what the design analyses in under 1 GB")
    raise rd.err("delay_samples", f"is {delay}; it must be a whole number from 0 to "
                                  f"{max(0, min(by_time, by_states))} ({why})")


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
    dt = _period(rd, raw, params)
    roll_mode = rd.choice(raw, "roll", ROLL_MODES, default="rate")
    resolve = rd.boolean(raw, "resolve_roll", default=True)
    lead = rd.boolean(raw, "resolver_lead", default=False)
    if lead and not resolve:
        raise rd.err("resolver_lead", "is true with resolve_roll: false; the lead predicts "
                                      "the roll angle the resolver turns by: set "
                                      "resolve_roll: true or drop resolver_lead")
    limit_why = "no servo turns a fin past 90 deg"
    fin_limit = (_quantity(rd, raw["fin_limit"], "fin_limit", "angle", hi=MAX_LIMIT,
                           why=limit_why) if "fin_limit" in raw else None)
    ch_lim = [None, None, None]
    if "channel_limits" in raw:
        node = rd.mapping(raw["channel_limits"], "channel_limits", CHANNEL_ORDER)
        for i, axis in enumerate(CHANNEL_ORDER):
            if axis in node:
                ch_lim[i] = _quantity(rd, node[axis], f"channel_limits.{axis}", "angle",
                                      hi=MAX_LIMIT, why=limit_why)
    name = raw.get("name", default_name)
    if not isinstance(name, str):
        raise rd.err("name", f"is {name!r}; it must be a string")
    if kind == "sil":
        return _sil(rd, raw, dt=dt, roll_mode=roll_mode, fin_limit=fin_limit, name=name)
    if "library" in raw:
        raise rd.err("library", f"belongs to a 'type: sil' file, not a 'type: {kind}' one; "
                                "remove it")
    if kind not in raw:
        raise rd.err(kind, f"is missing; a 'type: {kind}' file needs a '{kind}' section")
    other = [t for t in TYPES if t != kind and t in raw]
    if other:
        raise rd.err(other[0], f"does not belong in a 'type: {kind}' file; remove it")
    builder = {"lqr": _lqr, "pid": _pid, "state_space": _state_space}[kind]
    law = _law_with_delay(rd, raw, dt, lambda delay: builder(
        rd, raw[kind], dt=dt, delay=delay, roll_mode=roll_mode, params=params,
        preset=raw.get("preset", "paper")))
    return Controller(law, fin_limit=fin_limit, channel_limits=ch_lim, resolve_roll=resolve,
                      resolver_lead=lead, name=name)


def _sil(rd: KeyReader, raw: dict, *, dt, roll_mode, fin_limit, name):
    """A compiled flight controller (``type: sil``): its ``library`` relative to the file."""
    from finrocket_sim.control.sil import SilController  # ctypes: only for these files

    extra = sorted(set(raw) - _SIL_TOP)
    if extra:
        raise rd.err(extra[0], "does not belong in a 'type: sil' file (it takes "
                               f"{', '.join(sorted(_SIL_TOP))}); remove it")
    lib = raw.get("library")
    if not isinstance(lib, str) or not lib:
        raise rd.err("library", "is missing; give the path of the controller's shared library "
                                "(relative to this file)")
    path = Path(lib)
    if not path.is_absolute():
        path = Path(rd.source).parent / path if Path(rd.source).is_file() else path
    if not path.is_file():
        raise rd.err("library", f"names {path}, which does not exist; build the controller "
                                "(docs/sil.md) or fix the path")
    delay = rd.integer(raw, "delay_samples", lo=0, default=1)
    by_time = max(1, math.floor(MAX_DELAY / dt * (1 + 1e-9)))
    if delay > by_time:
        raise rd.err("delay_samples", f"is {delay}; it must be a whole number from 0 to "
                                      f"{by_time} (at most {MAX_DELAY:g} s, or one sample)")
    return SilController(path, dt=dt, delay=delay, roll_mode=roll_mode, fin_limit=fin_limit,
                         name=name, source=rd.source)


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
        tau = _quantity(rd, node["servo_time_constant"], "lqr.servo_time_constant", "time",
                        hi=MAX_PERIOD, why=f"at most {MAX_PERIOD:g} s")
    ff = rd.boolean(node, "feedforward", at="lqr", default=True)
    allowed_states = set(lqr.plant_states(roll_mode)) | {
        f"int_{t}" for t in lqr.tracked_states(roll_mode)}
    states = rd.mapping(node.get("max_state", {}), "lqr.max_state", allowed_states)
    lo, hi = BRYSON_RANGE
    bryson = f"Bryson's weight 1/max^2 within {hi ** -2:g} .. {lo ** -2:g} in SI"
    max_state = {k: _quantity(rd, v, f"lqr.max_state.{k}", _STATE_DIMS[k], lo=lo, hi=hi,
                              why=bryson) for k, v in states.items()}
    inputs = rd.mapping(node.get("max_input", {}), "lqr.max_input", COMMAND_NAMES)
    missing = [c for c in COMMAND_NAMES if c not in inputs]
    if missing:
        raise rd.err(f"lqr.max_input.{missing[0]}", "is missing; give the largest acceptable "
                                                    "command of every channel "
                                                    "({value, unit: deg})")
    max_input = {k: _quantity(rd, v, f"lqr.max_input.{k}", "angle", lo=lo,
                              hi=min(hi, MAX_LIMIT), why=f"{bryson}; a command past 90 deg "
                                                          "is past every servo")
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
_GAIN_WHY = (f"a gain of {MAX_GAIN:.0e} swings the fins through their range on a microradian "
             "of error").replace("e+0", "e")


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
            vals[key] = (_quantity(rd, ch[key], f"pid.{axis}.{key}", dim, positive=False,
                                   lo=-MAX_GAIN, hi=MAX_GAIN, why=_GAIN_WHY)
                         if key in ch else 0.0)
        tf = (_quantity(rd, ch["derivative_filter"], f"pid.{axis}.derivative_filter", "time",
                        hi=MAX_PERIOD, why=f"at most {MAX_PERIOD:g} s")
              if "derivative_filter" in ch else 0.0)
        gains[axis] = pid.PIDGains(kp=vals["kp"], ki=vals["ki"], kd=vals["kd"], filter_time=tf)
    return pid.pid_law(gains, dt=dt, delay=delay, roll_mode=roll_mode)


_SS_KEYS = {"A", "B", "C", "D", "inputs", "outputs", "integrators"}


def _state_space(rd: KeyReader, node, *, dt, delay, roll_mode, params, preset):
    node = rd.mapping(node, "state_space", _SS_KEYS)
    for key in ("C", "D", "inputs", "outputs"):
        if key not in node:
            raise rd.err(f"state_space.{key}", "is missing")
    mats = {key: np.array(rd.matrix(node, key, at="state_space", max_abs=MAX_GAIN,
                                    why=_GAIN_WHY, default=()), dtype=float)
            for key in "ABCD"}
    ins = rd.names(node, "inputs", state_space.input_names(roll_mode), at="state_space")
    outs = rd.names(node, "outputs", COMMAND_NAMES, at="state_space")
    nx = mats["A"].shape[0] if mats["A"].size else 0  # [] or [[]]: a static gain
    if nx > MAX_LAW_STATES:
        raise rd.err("state_space.A", f"has {nx} states; at most {MAX_LAW_STATES} (what the "
                                      "design analyses in under 1 GB)")
    integrators = rd.indices(node, "integrators", nx, at="state_space", default=())
    try:
        return state_space.state_space_law(
            mats["A"], mats["B"], mats["C"], mats["D"], dt=dt, inputs=ins, outputs=outs,
            delay=delay, roll_mode=roll_mode, integrators=integrators)
    except ControllerError as exc:
        raise ControllerError(f"{rd.source}: {exc}") from None
