"""The checks of a scenario mapping, key by key: each failure is a `ScenarioError` naming
the file, the key path and the fix. Mappings, choices and whole numbers are read by the
shared `finrocket_sim.core.key_reader.KeyReader`; every ``{value, unit}`` leaf goes through
the one unit parser (`finrocket_sim.core.units`).
"""

from __future__ import annotations

import csv
import math
from pathlib import Path
from typing import Any

import numpy as np

from finrocket_sim.core.errors import UserError
from finrocket_sim.core.key_reader import KeyReader
from finrocket_sim.core.names import CHANNELS
from finrocket_sim.core.units import parse_quantities, parse_quantity, read_unit, units_of
from finrocket_sim.params import Params
from finrocket_sim.runs.scenario.inputs import (
    INTERPOLATIONS,
    SIGNALS,
    SWEEPS,
    TRACKS,
    InputTerm,
    ReferenceTerm,
    reference_values,
)
from finrocket_sim.runs.scenario.spec import InitialState
from finrocket_sim.runs.scenario.wind import Gust, Turbulence, Wind, WindStep

__all__ = ["TOP_KEYS", "ScenarioError", "Validator"]

TOP_KEYS = ("name", "description", "preset", "config", "duration", "sample_rate", "seed",
            "inputs", "wind", "initial_state", "controller", "references")
_SIGNAL_KEYS = {
    "step": {"amplitude", "start", "stop"},
    "doublet": {"amplitude", "start", "width"},
    "ramp": {"amplitude", "start", "duration"},
    "chirp": {"amplitude", "start", "duration", "f0", "f1", "sweep"},
    "table": {"file", "column", "unit", "interpolation"},
}
_TARGET_KEYS = {"channel", "fin", "signal", "note"}
_REFERENCE_KEYS = {"track", "signal", "note"}
#: the dimension of a tracked signal's values
_TRACK_DIMS = {"theta": "angle", "psi": "angle", "phi": "angle", "phidot": "rate"}
_FIN_PATTERNS = {f"fin{i + 1}": tuple(float(i == k) for k in range(4)) for i in range(4)}


class ScenarioError(UserError, ValueError):
    """A scenario is malformed; the message names the file, the key path and the fix."""


#: the largest fin command any configuration takes [rad] (see `Validator.check_fin_range`)
MAX_FIN_DEFLECTION = math.pi / 2

class Validator(KeyReader):
    """The shared key readers, bound to one scenario file, and the scenario's own checks."""

    def __init__(self, source: str, base_dir: Path):
        super().__init__(source, ScenarioError)
        self.base_dir = base_dir

    def string(self, d: dict, key: str, path: str, *, required: bool = False,
               default: str | None = None) -> str:
        where = self.join(path, key)
        if key not in d:
            if required:
                raise self.err(where, "is missing; give the scenario a name (a string)")
            return default
        val = d[key]
        if not isinstance(val, str) or not val:
            raise self.err(where, f"must be a non-empty string, got {val!r}")
        return val

    def quantity(self, d: dict, key: str, path: str, kind: str, *, check: str = "any",
                 required: bool = False, default: Any = None,
                 size: int | None = None, broadcast: bool = False):
        """A ``{value, unit}`` leaf of dimension `kind` in SI; size: that many numbers."""
        where = self.join(path, key)
        if key not in d:
            if required:
                raise self.err(where, f"is missing; write it as {{value: ..., unit: "
                                      f"{'|'.join(units_of(kind))}}}")
            return default
        kw = dict(source=self.source, key=where, check=check, error=ScenarioError)
        if size is None:
            return parse_quantity(d[key], kind, **kw)
        return parse_quantities(d[key], kind, size=size, broadcast=broadcast, **kw)

    # --- inputs ---------------------------------------------------------------------
    def inputs(self, raw: Any, rate: float) -> list[InputTerm]:
        if raw is None:
            return []
        if not isinstance(raw, list):
            raise self.err("inputs", "must be a list of input terms (each with 'signal' and "
                                     "'channel' or 'fin'), got " + type(raw).__name__)
        return [self.input_term(item, f"inputs[{k}]", rate) for k, item in enumerate(raw)]

    def input_term(self, raw: Any, path: str, rate: float) -> InputTerm:
        d = self.mapping(raw, path)
        signal = self.choice(d, "signal", SIGNALS, at=path)
        self.reject_unknown(d, _TARGET_KEYS | _SIGNAL_KEYS[signal], path)
        has_ch, has_fin = "channel" in d, "fin" in d
        if has_ch == has_fin:
            raise self.err(path, "needs exactly one target: 'channel: pitch|yaw|roll' (the "
                                 "paper's U_theta, U_psi, U_phi) or 'fin: 1|2|3|4'")
        if has_ch:
            target = self.choice(d, "channel", CHANNELS, at=path)
            pattern = tuple(float(x) for x in CHANNELS[target][0])
        else:
            target = f"fin{self.choice(d, 'fin', (1, 2, 3, 4), at=path)}"
            pattern = _FIN_PATTERNS[target]
        return InputTerm(target=target, pattern=pattern,
                         **self.shape(d, path, signal, rate, "angle"))

    def shape(self, d: dict, path: str, signal: str, rate: float, dim: str) -> dict:
        """The keyword arguments of a `SignalShape` whose values have dimension `dim`."""
        kw: dict[str, Any] = {"signal": signal}
        if signal == "table":
            kw.update(self.table(d, path, dim))
            return kw
        kw["amplitude"] = self.quantity(d, "amplitude", path, dim, required=True)
        kw["start"] = self.quantity(d, "start", path, "time", check="nonneg", default=0.0)
        if signal == "step":
            stop = self.quantity(d, "stop", path, "time", default=None)
            if stop is not None and stop <= kw["start"]:
                raise self.err(self.join(path, "stop"), f"({stop:g} s) must come after "
                                                        f"'start' ({kw['start']:g} s)")
            kw["stop"] = stop
        elif signal == "doublet":
            kw["width"] = self.quantity(d, "width", path, "time", check="positive",
                                        required=True)
        elif signal in ("ramp", "chirp"):
            kw["duration"] = self.quantity(d, "duration", path, "time", check="positive",
                                           required=True)
        if signal == "chirp":
            kw["f0"] = self.quantity(d, "f0", path, "frequency", check="positive",
                                     required=True)
            kw["f1"] = self.quantity(d, "f1", path, "frequency", check="positive",
                                     required=True)
            kw["sweep"] = self.choice(d, "sweep", SWEEPS, at=path, default="logarithmic")
            nyq = rate / 2
            for k in ("f0", "f1"):
                if kw[k] >= nyq:
                    raise self.err(self.join(path, k), f"{kw[k]:g} Hz must be below half the "
                                                       f"sample rate ({nyq:g} Hz); lower it or "
                                                       "raise 'sample_rate'")
        return kw

    def table(self, d: dict, path: str, dim: str = "angle") -> dict:
        where = self.join(path, "file")
        fname = d.get("file")
        if not isinstance(fname, str) or not fname:
            raise self.err(where, "must name a CSV file (relative to the scenario file) with "
                                  "a header row holding 't_s' and a value column")
        _, factor = read_unit(d, dim, source=self.source, key=path, error=self.error)
        interp = self.choice(d, "interpolation", INTERPOLATIONS, at=path, default="linear")
        fpath = Path(fname) if Path(fname).is_absolute() else self.base_dir / fname
        if not fpath.is_file():
            raise self.err(where, f"names {fpath}, which does not exist")
        with fpath.open(newline="") as fh:
            rows = [r for r in csv.reader(fh)]
        rows = [r for r in rows if r and not (len(r) == 1 and not r[0].strip())]
        if len(rows) < 2:
            raise self.err(where, f"({fpath}) needs a header row and at least one data row")
        header = [h.strip() for h in rows[0]]
        if "t_s" not in header:
            raise self.err(where, f"({fpath}) has no 't_s' column (time in seconds); header "
                                  f"is {header}")
        others = [h for h in header if h != "t_s"]
        col = d.get("column")
        if col is None:
            if len(others) != 1:
                raise self.err(self.join(path, "column"),
                               f"is missing and {fpath.name} has {len(others)} value columns "
                               f"({', '.join(others)}); name the one to use")
            col = others[0]
        elif col not in others:
            raise self.err(self.join(path, "column"),
                           f"is {col!r}, not a column of {fpath.name}; choose one of "
                           f"{', '.join(others)}")
        it, iy = header.index("t_s"), header.index(col)
        ts, ys = [], []
        for line, row in enumerate(rows[1:], start=2):
            if len(row) != len(header):
                raise self.err(where, f"({fpath.name}) line {line} has {len(row)} fields, the "
                                      f"header {len(header)}: fill the gap or remove the row")
            for idx, name, out in ((it, "t_s", ts), (iy, col, ys)):
                cell = row[idx].strip()
                try:
                    x = float(cell)
                except ValueError:
                    x = math.nan
                if not cell or not math.isfinite(x):
                    raise self.err(where, f"({fpath.name}) line {line}, column '{name}': "
                                          f"{cell!r} is not a number; fill the gap")
                out.append(x)
            if len(ts) > 1 and ts[-1] <= ts[-2]:
                raise self.err(where, f"({fpath.name}) line {line}: t_s = {ts[-1]:g} does not "
                                      f"increase (previous {ts[-2]:g}); sort the table by time "
                                      "and remove duplicate times")
        return {"table_t": tuple(ts), "table_y": tuple(y * factor for y in ys),
                "interpolation": interp, "file": str(fpath)}

    # --- wind -----------------------------------------------------------------------
    def wind(self, raw: Any, preset_speed: float) -> Wind:
        path = "wind"
        d = self.mapping(raw, path, ("speed", "constant", "steps", "gusts", "turbulence",
                                     "note"), null_is_empty=True)
        speed = self.quantity(d, "speed", path, "speed", check="nonneg",
                              default=preset_speed)
        const = self.quantity(d, "constant", path, "speed", size=3,
                              default=(0.0, 0.0, 0.0))
        steps, gusts = [], []
        for k, item in enumerate(self.list_of(d, "steps", path)):
            p = f"{path}.steps[{k}]"
            s = self.mapping(item, p, ("time", "change", "note"))
            steps.append(WindStep(
                time=self.quantity(s, "time", p, "time", check="nonneg", required=True),
                change=self.quantity(s, "change", p, "speed", size=3, required=True)))
        for k, item in enumerate(self.list_of(d, "gusts", path)):
            p = f"{path}.gusts[{k}]"
            g = self.mapping(item, p, ("start", "duration", "peak", "note"))
            gusts.append(Gust(
                start=self.quantity(g, "start", p, "time", check="nonneg", required=True),
                duration=self.quantity(g, "duration", p, "time", check="positive",
                                       required=True),
                peak=self.quantity(g, "peak", p, "speed", size=3, required=True)))
        turb = None
        if d.get("turbulence") is not None:
            p = f"{path}.turbulence"
            t = self.mapping(d["turbulence"], p, ("intensity", "length_scale", "note"))
            turb = Turbulence(
                intensity=self.quantity(t, "intensity", p, "speed", check="nonneg", size=3,
                                        broadcast=True, required=True),
                length_scale=self.quantity(t, "length_scale", p, "length", check="positive",
                                           required=True))
        return Wind(speed=speed, constant=const, steps=tuple(steps), gusts=tuple(gusts),
                    turbulence=turb)

    def list_of(self, d: dict, key: str, path: str) -> list:
        val = d.get(key, [])
        if val is None:
            return []
        if not isinstance(val, list):
            raise self.err(self.join(path, key), f"must be a list, got {type(val).__name__}")
        return val

    # --- initial state --------------------------------------------------------------
    def initial(self, raw: Any, p: Params, config: str) -> InitialState:
        path = "initial_state"
        d = self.mapping(raw, path, ("euler", "euler_rates", "fins", "note"),
                         null_is_empty=True)
        euler = self.quantity(d, "euler", path, "angle", size=3, default=(0.0, 0.0, 0.0))
        rates = self.quantity(d, "euler_rates", path, "rate", size=3, default=(0.0, 0.0, 0.0))
        fins = self.quantity(d, "fins", path, "angle", size=4, default=(0.0,) * 4)
        if not abs(euler[1]) < math.pi / 2:  # every configuration: Z-Y-X angles end there
            raise self.err(f"{path}.euler", f"pitch {math.degrees(euler[1]):g} deg is at or "
                                            "past +-90 deg, where the Z-Y-X Euler angles "
                                            "are singular; give a pitch within +-90 deg")
        self.check_fin_range(np.asarray(fins))
        if config == "rig":
            g, s = p.gimbal, p.servo
            for idx, lim, axis in ((1, g.pitch_limit, "pitch"), (2, g.yaw_limit, "yaw")):
                if abs(euler[idx]) > lim:
                    raise self.err(f"{path}.euler", f"{axis} {math.degrees(euler[idx]):g} deg is "
                                                    f"beyond the rig's travel limit "
                                                    f"{math.degrees(lim):g} deg")
            if any(abs(f) > s.deflection_range for f in fins):
                raise self.err(f"{path}.fins", f"exceeds the servo range "
                                               f"{math.degrees(s.deflection_range):g} deg")
        return InitialState(euler=euler, euler_rates=rates, fins=fins)

    # --- closed loop ----------------------------------------------------------------
    def controller(self, raw: Any, p: Params):
        """The scenario's `Controller` (None without a 'controller' key): a controller file
        (relative to the scenario) or an inline mapping in the same schema."""
        if raw is None:
            return None
        # python-control and the LQR design: only a closed-loop scenario loads them
        from finrocket_sim.control.files import controller_from_dict, load_controller
        from finrocket_sim.control.interface import ControllerError

        try:
            if isinstance(raw, str) and raw:
                path = Path(raw) if Path(raw).is_absolute() else self.base_dir / raw
                if not path.is_file():
                    raise self.err("controller", f"names {path}, which does not exist; give a "
                                                 "controller file (controllers/*.yaml) "
                                                 "relative to the scenario, or a mapping")
                ctl = load_controller(path, p)
            elif isinstance(raw, dict):
                ctl = controller_from_dict(raw, source=f"{self.source}: controller", params=p,
                                           default_name="controller")
            else:
                raise self.err("controller", f"must be a controller file path or a mapping "
                                             f"(controllers/README.md), got {raw!r}")
            ctl.steps_per_sample(p.simulation.timestep)
        except ControllerError as exc:
            raise ScenarioError(f"{self.source}: 'controller': {exc}") from None
        return ctl

    def references(self, raw: Any, rate: float, controller) -> list[ReferenceTerm]:
        if raw is None:
            return []
        if not isinstance(raw, list):
            raise self.err("references", "must be a list of reference terms (each with "
                                         "'track' and 'signal'), got " + type(raw).__name__)
        if raw and controller is None:
            raise self.err("references", "need a 'controller' to track them; add one "
                                         "(e.g. controller: ../controllers/lqr.yaml)")
        tracked = controller.law.reference_names if controller is not None else ()
        out = []
        for k, item in enumerate(raw):
            path = f"references[{k}]"
            d = self.mapping(item, path)
            track = self.choice(d, "track", TRACKS, at=path)
            signal = self.choice(d, "signal", SIGNALS, at=path)
            self.reject_unknown(d, _REFERENCE_KEYS | _SIGNAL_KEYS[signal], path)
            target = TRACKS[track]
            if target not in tracked:
                mode = controller.law.roll_mode
                other = "roll_rate" if mode == "rate" else "roll_angle"
                raise self.err(self.join(path, "track"),
                               f"is {track!r}, but controller '{controller.name}' tracks the "
                               f"roll {mode} (roll: {mode}); use '{other}' or a controller "
                               f"with roll: {'angle' if mode == 'rate' else 'rate'}")
            out.append(ReferenceTerm(target=target,
                                     **self.shape(d, path, signal, rate, _TRACK_DIMS[target])))
        return out

    def check_fin_range(self, commands: np.ndarray) -> None:
        """Fin commands [rad] stay within +-90 deg on every configuration: past it a fin
        faces the flow backwards and neither the aerodynamics nor a servo mean anything
        (the rig clips to its servo range with a note; the ideal rig and the linear model
        fly what they are given and note what lies beyond that range)."""
        peak = float(np.max(np.abs(commands))) if commands.size else 0.0
        if not peak <= MAX_FIN_DEFLECTION:
            raise self.err("inputs", f"ask for a fin deflection of {math.degrees(peak):g} deg; "
                                     "a fin command is within +-90 deg (the servo's range "
                                     "is in the preset's servo.deflection_range)")

    def check_reference_travel(self, refs, tracked, times, p: Params, config: str) -> None:
        """On the rig, a pitch or yaw reference must stay inside the gimbal's travel."""
        if config != "rig" or not refs:
            return
        vals = reference_values(refs, tracked, times)
        for name, lim, axis in (("theta", p.gimbal.pitch_limit, "pitch"),
                                ("psi", p.gimbal.yaw_limit, "yaw")):
            peak = float(np.max(np.abs(vals[name]))) if name in vals else 0.0
            if peak > lim:
                raise self.err("references", f"ask for {axis} {math.degrees(peak):g} deg, "
                                             f"beyond the rig's travel limit "
                                             f"{math.degrees(lim):g} deg")
