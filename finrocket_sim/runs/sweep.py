"""Dispersions and sweeps: many uncertain rigs of one scenario on the batch engine.

A sweep file names a base scenario, the parameters to vary and how (a distribution each),
how many runs, the seed, and the metrics to collect. Every run's parameters are drawn up
front from one generator, so run i has the same parameters however the runs are cut into
chunks and wherever the chunks run; a chunk is a pure function of (sweep, run indices) and
gives the same bytes when it is retried.

What can vary:

- ``scale.fin_lift``, ``scale.body_lift``, ``scale.drag``: the aerodynamic coefficient
  scales (per-simulation engine state; 1 = the preset);
- ``fin.bias``: a deflection offset of each fin [angle] (servo zero error), drawn per fin;
- any preset quantity by its key path (``fins.lift_slope``, ``gimbal.roll.coulomb``,
  ``servo.kp``, ``servo.rate_limit``, ``air.speed``...): each run gets its own compiled
  model (`mujoco.batch.Batch.set_models`, about 3 ms a compile), servo limits and IMU noise;
- ``controller.delay`` [time], in a closed-loop sweep: the run's computation delay
  (`finrocket_sim.runs.sweep_loop`).

A sweep whose base scenario has a ``controller`` is closed-loop
(`finrocket_sim.runs.sweep_loop`); the base scenario is a file's path or the scenario
mapping itself, inline.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from finrocket_sim.core.errors import UserError
from finrocket_sim.core.names import STEP_SIGNAL
from finrocket_sim.core.units import dimension_of, to_si, units_of
from finrocket_sim.core.yamlio import parse_yaml
from finrocket_sim.params.keys import quantity_at, with_value
from finrocket_sim.params.schema import Params
from finrocket_sim.runs.sweep_loop import (
    DELAY_KEY,
    ClosedLoop,
    parse_closed_loop,
    reject_moved_keys,
)

SCALE_KEYS = ("scale.fin_lift", "scale.body_lift", "scale.drag")
BIAS_KEY = "fin.bias"
DISTRIBUTIONS = {
    "normal": {"mean", "std"},
    "uniform": {"low", "high"},
    "truncated_normal": {"mean", "std", "low", "high"},
    "lognormal": {"median", "sigma"},
    "list": {"values"},
    "grid": {"low", "high", "n"},
}
FIGURES = ("peak", "peak_time_s", "steady_state", "overshoot_pct", "rise_time_s",
           "settling_time_s")
_TOP_KEYS = {"name", "description", "scenario", "runs", "seed", "chunk", "vary", "metrics",
             "keep", "targets"}
_ANGLE = {"deg": math.pi / 180.0, "rad": 1.0}


class SweepError(UserError, ValueError):
    """A mistake in a sweep file: exit code 2."""


@dataclass(frozen=True)
class Variation:
    """One varied quantity: its key, distribution and parameters (SI, or factors of the
    nominal where ``relative``)."""

    key: str
    distribution: str
    args: dict
    unit: str  # the unit the file gave (for the results table)
    si_unit: str  # the SI unit of the sampled values
    relative: bool = False  # args are fractions of the nominal value (unit '%')
    per_fin: bool = False

    @property
    def columns(self) -> list[str]:
        """Results-table columns of this variation."""
        name = self.key.replace(".", "_")
        if self.per_fin:
            return [f"{name}{i}" for i in range(1, 5)]
        return [name]


@dataclass(frozen=True)
class Sweep:
    """A validated sweep (see the module docstring and sweeps/README.md)."""

    name: str
    description: str
    source: str
    scenario_path: Path | None  # the base scenario's file (None: inline)
    runs: int
    seed: int
    chunk: int
    variations: tuple
    axes: tuple  # axes whose step figures are collected
    keep: str  # "metrics" or "trajectories"
    downsample: int
    digest: str  # hash of the file's bytes: a resumed sweep must be the same sweep
    closed_loop: ClosedLoop | None = None
    scenario_inline: dict | None = None  # the base scenario's mapping, when inline
    base_dir: Path = Path(".")

    def columns(self) -> list[str]:
        return [c for v in self.variations for c in v.columns]

    def scenario(self):
        """The base scenario, loaded and validated."""
        from finrocket_sim.runs.scenario import load_scenario, scenario_from_dict

        if self.scenario_inline is not None:
            return scenario_from_dict(self.scenario_inline, source=f"{self.source} scenario",
                                      base_dir=self.base_dir)
        return load_scenario(self.scenario_path)


@dataclass(frozen=True)
class RunSpec:
    """One run's draw: its preset, aerodynamic scales, fin bias [rad] and delay [s]."""

    params: Params
    scales: dict
    bias: np.ndarray
    delay: float | None = None  # computation delay (closed loop; None: the controller's)


# ---------------------------------------------------------------------------------------
# the file
# ---------------------------------------------------------------------------------------
def load_sweep(path: str | Path, *, runs: int | None = None) -> Sweep:
    """Read and validate a sweep file; ``runs`` overrides the file's run count."""
    path = Path(path)
    if path.is_dir():
        raise SweepError(f"{path}: is a directory, not a sweep file")
    if not path.is_file():
        raise SweepError(f"{path}: no such sweep file")
    data = path.read_bytes()
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise SweepError(f"{path}: is not UTF-8 text; save it as UTF-8") from None
    raw = parse_yaml(text, source=str(path), error=SweepError)
    return sweep_from_dict(raw, source=str(path), base_dir=path.parent,
                           digest=hashlib.sha256(data).hexdigest(), runs=runs)


def _err(source: str, key: str, msg: str) -> SweepError:
    return SweepError(f"{source}: '{key}' {msg}")


def _int(raw: dict, key: str, source: str, default: int | None, lo: int, hi: int) -> int:
    v = raw.get(key, default)
    if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
        raise _err(source, key, f"must be an integer in [{lo}, {hi}], got {v!r}")
    return v


def sweep_from_dict(raw: Any, *, source: str = "<dict>", base_dir: str | Path = ".",
                    digest: str = "", runs: int | None = None) -> Sweep:
    if not isinstance(raw, dict):
        raise SweepError(f"{source}: a sweep is a mapping of keys ({', '.join(sorted(_TOP_KEYS))})")
    reject_moved_keys(raw, source=source, error=SweepError)
    unknown = sorted(set(raw) - _TOP_KEYS)
    if unknown:
        raise _err(source, unknown[0],
                   f"is not a sweep key; allowed: {', '.join(sorted(_TOP_KEYS))}")
    name = raw.get("name")
    if not isinstance(name, str) or not name.replace("_", "").replace("-", "").isalnum():
        raise _err(source, "name", "must be a name of letters, digits, '_' and '-'")
    scen = raw.get("scenario")
    if not isinstance(scen, (str, dict)):
        raise _err(source, "scenario", "must be the path of a scenario file, or a scenario "
                                       "mapping (name, preset, config, duration, ...)")
    inline = scen if isinstance(scen, dict) else None
    scen_path = (None if inline is not None else
                 Path(scen) if Path(scen).is_absolute() else Path(base_dir) / scen)
    n = runs if runs is not None else raw.get("runs", 100)
    n = _int({"runs": n}, "runs", source, 100, 1, 10_000_000)
    seed = _int(raw, "seed", source, 0, 0, 2**63 - 1)
    chunk = _int(raw, "chunk", source, 64, 1, 100_000)
    from finrocket_sim.runs.scenario import load_scenario, scenario_from_dict  # its own checks

    base = (scenario_from_dict(inline, source=f"{source} scenario", base_dir=base_dir)
            if inline is not None else load_scenario(scen_path))
    loop = parse_closed_loop(raw, source=source, scenario=base, error=SweepError)
    vary = raw.get("vary", {})
    if not isinstance(vary, dict) or not vary:
        raise _err(source, "vary", "must map at least one key path to a distribution")
    if DELAY_KEY in vary and loop is None:
        raise _err(source, f"vary.{DELAY_KEY}", "varies a controller's delay: the base "
                                                 "scenario needs a 'controller' (closed loop)")
    if any(k.split(".")[0] == "simulation" for k in vary):
        raise _err(source, "vary", "cannot vary 'simulation.*': the runs of a batch share "
                                   "the physics time step")
    variations = tuple(_variation(k, v, base.params, source) for k, v in vary.items())
    metrics = raw.get("metrics", {})
    if not isinstance(metrics, dict):
        raise _err(source, "metrics", "must be a mapping {axes: [pitch, yaw, roll]}")
    default_axes = [loop.axis] if loop else [a for a in STEP_SIGNAL if _excited(base, a)]
    axes = metrics.get("axes", default_axes)
    if not isinstance(axes, list) or not axes or any(a not in STEP_SIGNAL for a in axes):
        raise _err(source, "metrics.axes", f"must be a list from {', '.join(STEP_SIGNAL)}")
    keep = raw.get("keep", {"what": "metrics"})
    what = keep.get("what", "metrics") if isinstance(keep, dict) else None
    if what not in ("metrics", "trajectories"):
        raise _err(source, "keep.what", "must be 'metrics' or 'trajectories'")
    down = _int(keep, "downsample", source + " keep", 10, 1, 100_000)
    return Sweep(name=name, description=str(raw.get("description", "")), source=source,
                 scenario_path=scen_path, runs=n, seed=seed, chunk=chunk,
                 variations=variations, axes=tuple(axes), keep=what, downsample=down,
                 digest=digest, closed_loop=loop, scenario_inline=inline,
                 base_dir=Path(base_dir))


def _excited(scenario, axis: str) -> bool:
    from finrocket_sim.core.names import CHANNELS

    u = scenario.fin_commands()
    return bool(np.any(np.abs(u @ CHANNELS[axis][0]) > 0))


def _variation(key: str, spec: Any, params: Params, source: str) -> Variation:
    where = f"vary.{key}"
    if not isinstance(spec, dict) or spec.get("distribution") not in DISTRIBUTIONS:
        raise _err(source, where, "must be a mapping with 'distribution' one of "
                                  f"{', '.join(DISTRIBUTIONS)}")
    dist = spec["distribution"]
    need = DISTRIBUTIONS[dist]
    extra = sorted(set(spec) - need - {"distribution", "unit"})
    missing = sorted(need - set(spec))
    if extra or missing:
        what = f"unknown key {extra[0]}" if extra else f"missing {missing[0]}"
        raise _err(source, where, f"a {dist} distribution takes {', '.join(sorted(need))} "
                                  f"(and 'unit'); {what}")
    per_fin = False
    if key in SCALE_KEYS:
        factors, si_unit = {"-": 1.0, "%": 0.01}, "-"
    elif key == BIAS_KEY:
        factors, si_unit, per_fin = _ANGLE, "rad", True
    elif key == DELAY_KEY:
        factors, si_unit = {u: to_si(u) for u in units_of("time")}, "s"
    else:
        try:
            _, si_unit = quantity_at(params, key)
        except KeyError as exc:
            raise _err(source, where, f"is not a preset quantity ({exc.args[0]} is unknown); "
                                      "use a key path of the preset (e.g. fins.lift_slope), "
                                      f"or one of {', '.join((*SCALE_KEYS, BIAS_KEY))}") from None
        factors = {"%": 0.01, **{u: to_si(u) for u in units_of(dimension_of(si_unit))}}
    unit = spec.get("unit", si_unit)  # default: the key's own SI unit
    relative = unit == "%" and key not in SCALE_KEYS
    if unit not in factors:
        raise _err(source, f"{where}.unit", f"is {unit!r}; allowed: {', '.join(factors)}")
    f = factors[unit]
    args = {}
    for k in sorted(need):
        v = spec[k]
        if k == "values":
            if not isinstance(v, list) or not v or not all(_number(x) for x in v):
                raise _err(source, f"{where}.values", "must be a non-empty list of numbers")
            args[k] = tuple(float(x) * f for x in v)
        elif k == "n":
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise _err(source, f"{where}.n", "must be a positive integer")
            args[k] = v
        elif k == "sigma":
            if not _number(v) or v <= 0:
                raise _err(source, f"{where}.sigma", "must be a positive number (log-space)")
            args[k] = float(v)
        else:
            if not _number(v):
                raise _err(source, f"{where}.{k}", f"must be a number, got {v!r}")
            args[k] = float(v) * f
    if ("std" in args and args["std"] < 0) or ("low" in args and args["low"] > args["high"]):
        raise _err(source, where, "needs std >= 0 and low <= high")
    return Variation(key=key, distribution=dist, args=args, unit=unit, si_unit=si_unit,
                     relative=relative, per_fin=per_fin)


def _number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


# ---------------------------------------------------------------------------------------
# sampling
# ---------------------------------------------------------------------------------------
def _draw(v: Variation, n: int, rng: np.random.Generator, run0: np.ndarray) -> np.ndarray:
    a = v.args
    d = v.distribution
    if d == "normal":
        return rng.normal(a["mean"], a["std"], n)
    if d == "uniform":
        return rng.uniform(a["low"], a["high"], n)
    if d == "truncated_normal":
        from scipy.stats import truncnorm  # only for this distribution

        if a["std"] == 0:
            return np.full(n, a["mean"])
        lo, hi = (a["low"] - a["mean"]) / a["std"], (a["high"] - a["mean"]) / a["std"]
        return truncnorm.rvs(lo, hi, loc=a["mean"], scale=a["std"], size=n, random_state=rng)
    if d == "lognormal":
        return a["median"] * np.exp(rng.normal(0.0, a["sigma"], n))
    if d == "list":
        return np.asarray(a["values"])[run0 % len(a["values"])]
    grid = np.linspace(a["low"], a["high"], a["n"])  # grid: runs walk the points in order
    return grid[run0 % a["n"]]


def sample(sweep: Sweep, params: Params) -> np.ndarray:
    """(runs, ncolumns) sampled values in SI (factors for scales), run by run.

    One generator, drawn variation by variation in file order: the table does not depend
    on how the runs are later cut into chunks.
    """
    rng = np.random.default_rng(sweep.seed)
    idx = np.arange(sweep.runs)
    cols = []
    for v in sweep.variations:
        k = 4 if v.per_fin else 1
        x = np.column_stack([_draw(v, sweep.runs, rng, idx) for _ in range(k)])
        if v.relative:
            nominal, _ = quantity_at(params, v.key)
            x = nominal * (1.0 + x)
        cols.append(x)
    return np.hstack(cols)


def run_spec(sweep: Sweep, base: Params, row: np.ndarray) -> RunSpec:
    """The run's preset, aero scales, per-fin bias and delay from one sampled row."""
    scales = {"fin_lift": 1.0, "body_lift": 1.0, "drag": 1.0}
    bias = np.zeros(4)
    delay = None
    p = base
    j = 0
    for v in sweep.variations:
        k = len(v.columns)
        vals = row[j:j + k]
        j += k
        if v.key in SCALE_KEYS:
            scales[v.key.split(".", 1)[1]] = float(vals[0])
        elif v.key == BIAS_KEY:
            bias = np.asarray(vals, dtype=float)
        elif v.key == DELAY_KEY:
            delay = float(vals[0])
        else:
            p = with_value(p, v.key, float(vals[0]))
    return RunSpec(params=p, scales=scales, bias=bias, delay=delay)


def run_seed(sweep: Sweep, run: int) -> int:
    """The IMU-noise seed of run i: a function of the sweep's seed and i only."""
    return int(np.random.SeedSequence([sweep.seed, run]).generate_state(1)[0])
