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
  (`finrocket_sim.runs.sweep.closed_loop`).

A sweep whose base scenario has a ``controller`` is closed-loop
(`finrocket_sim.runs.sweep.closed_loop`); the base scenario is a file's path or the
scenario mapping itself, inline.

Every number of the file is checked before anything is drawn: the runs (`MAX_RUNS`, and
`MAX_TABLE_VALUES` for the table every chunk draws), a grid's points, each distribution's
parameters (finite, within `MAX_MAGNITUDE`; std >= 0, low < high, a lognormal's median > 0
and sigma within `MAX_SIGMA`, a truncated normal that keeps at least `MIN_MASS` of its
normal between its bounds) and the kept trajectories (`MAX_KEPT_BYTES`).
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from finrocket_sim.core.columns import EULER_ANGLES, EULER_RATES
from finrocket_sim.core.errors import UserError
from finrocket_sim.core.key_reader import KeyReader
from finrocket_sim.core.names import STEP_SIGNAL
from finrocket_sim.core.units import dimension_of, read_unit, units_of
from finrocket_sim.core.yamlio import decode_text, parse_yaml, read_bytes
from finrocket_sim.params.keys import quantity_at, with_value
from finrocket_sim.params.schema import Params
from finrocket_sim.runs.sweep.closed_loop import (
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
KEEP = ("metrics", "trajectories")

#: most runs of a sweep (and points of a grid): at the engine's few hundred runs a second
#: ten million runs take days
MAX_RUNS = 10_000_000
#: most values of the table of sampled parameters (runs x columns): each chunk draws the
#: whole table (`sample`) to keep run i's draw independent of the chunks, so it must stay
#: small beside a chunk's simulations: 2e7 doubles are 160 MB
MAX_TABLE_VALUES = 20_000_000
#: values a run records per sample (Euler angles and rates: the chunk's RECORDED)
_RECORDED = len((*EULER_ANGLES, *EULER_RATES))
#: most bytes of the kept trajectories (``keep: {what: trajectories}``), which the results
#: hold in memory at once (runs x samples / downsample x 6 doubles)
MAX_KEPT_BYTES = 2**30
#: largest magnitude of a distribution's parameters [SI; a fraction where the unit is '%']:
#: the largest preset quantity is below 100 in SI (the gyro's range, 35 rad/s), so 1e6
#: leaves room for any rig and keeps every draw far from overflowing a double
MAX_MAGNITUDE = 1e6
#: largest magnitude of a ``controller.delay`` distribution's parameters [s]: the longest
#: computation delay a controller file takes (`finrocket_sim.control.files.MAX_DELAY`); the
#: loop holds a run's delay in a buffer of that many physics steps
MAX_DELAY = 1.0
#: largest sigma of a lognormal (of ln x): e^5, a factor of 148 a standard deviation, is
#: wider than any rig's uncertainty; 1e6 e^(6 x 5) still fits a double with room to spare
MAX_SIGMA = 5.0
#: least probability of the untruncated normal that a truncated normal's [low, high] must
#: hold: below it the bounds lie more than 4.7 standard deviations on one side of the mean,
#: and the draws pile up at the nearer bound (a mean or std in the wrong unit, usually)
MIN_MASS = 1e-6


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
    data = read_bytes(path, what="sweep file", error=SweepError)
    raw = parse_yaml(decode_text(data, source=str(path), error=SweepError), source=str(path),
                     error=SweepError)
    return sweep_from_dict(raw, source=str(path), base_dir=path.parent,
                           digest=hashlib.sha256(data).hexdigest(), runs=runs)


def sweep_from_dict(raw: Any, *, source: str = "<dict>", base_dir: str | Path = ".",
                    digest: str = "", runs: int | None = None) -> Sweep:
    rd = KeyReader(source, SweepError)
    if isinstance(raw, dict):  # a sweep's own controller or reference: say where they go
        reject_moved_keys(raw, source=source, error=SweepError)
    rd.document(raw, "sweep", _TOP_KEYS)
    name = raw.get("name")
    if not isinstance(name, str) or not name.replace("_", "").replace("-", "").isalnum():
        raise rd.err("name", f"is {name!r}; it must be a name of letters, digits, '_' and '-'")
    if not isinstance(raw.get("description", ""), str):
        raise rd.err("description", f"is {raw['description']!r}; it must be a text")
    scen = raw.get("scenario")
    if not isinstance(scen, (str, dict)):
        raise rd.err("scenario", "must be the path of a scenario file, or a scenario "
                                 "mapping (name, preset, config, duration, ...)")
    inline = scen if isinstance(scen, dict) else None
    scen_path = (None if inline is not None else
                 Path(scen) if Path(scen).is_absolute() else Path(base_dir) / scen)
    n = rd.integer({"runs": raw.get("runs", 100) if runs is None else runs}, "runs", lo=1,
                   hi=MAX_RUNS)
    seed = rd.integer(raw, "seed", lo=0, hi=2**63 - 1, default=0)
    chunk = rd.integer(raw, "chunk", lo=1, hi=100_000, default=64)
    from finrocket_sim.runs.scenario import load_scenario, scenario_from_dict  # its own checks

    base = (scenario_from_dict(inline, source=f"{source} scenario", base_dir=base_dir)
            if inline is not None else load_scenario(scen_path))
    loop = parse_closed_loop(raw, source=source, scenario=base, error=SweepError)
    vary = raw.get("vary", {})
    if not isinstance(vary, dict) or not vary:
        raise rd.err("vary", "must map at least one key path to a distribution")
    if DELAY_KEY in vary and loop is None:
        raise rd.err(f"vary.{DELAY_KEY}", "varies a controller's delay: the base scenario "
                                           "needs a 'controller' (closed loop)")
    if any(k.split(".")[0] == "simulation" for k in vary):
        raise rd.err("vary", "cannot vary 'simulation.*': the runs of a batch share the "
                             "physics time step")
    variations = tuple(_variation(k, v, base.params, rd) for k, v in vary.items())
    ncol = sum(len(v.columns) for v in variations)
    if n * ncol > MAX_TABLE_VALUES:
        raise rd.err("runs", f"is {n}: with {ncol} sampled columns its table holds {n * ncol:g} "
                             f"values, more than {MAX_TABLE_VALUES:g} (every chunk draws the "
                             f"whole table); give at most {MAX_TABLE_VALUES // ncol} runs")
    metrics = rd.mapping(raw.get("metrics", {}), "metrics", ("axes",))
    default_axes = [loop.axis] if loop else [a for a in STEP_SIGNAL if _excited(base, a)]
    axes = metrics.get("axes", default_axes)
    if not isinstance(axes, list) or not axes or any(a not in STEP_SIGNAL for a in axes):
        raise rd.err("metrics.axes", f"is {axes!r}; it must be a list from "
                                     f"{', '.join(STEP_SIGNAL)}")
    keep = rd.mapping(raw.get("keep", {}), "keep", ("what", "downsample"))
    what = rd.choice(keep, "what", KEEP, at="keep", default="metrics")
    down = rd.integer(keep, "downsample", at="keep", lo=1, hi=100_000, default=10)
    row = _RECORDED * 8  # bytes a run keeps per sample
    kept = n * -(-base.n_samples // down) * row
    if what == "trajectories" and kept > MAX_KEPT_BYTES:
        per_run = MAX_KEPT_BYTES // (n * row)  # samples a run may keep
        fix = (f"raise 'keep.downsample' to at least {-(-base.n_samples // per_run)}, or"
               if 0 < per_run and -(-base.n_samples // per_run) <= 100_000 else "give")
        raise rd.err("keep", f"keeps {kept / 2**20:.0f} MiB of trajectories ({n} runs of "
                             f"{base.n_samples} samples, one in {down} kept), more than "
                             f"{MAX_KEPT_BYTES // 2**20} MiB; {fix} keep: {{what: metrics}}")
    return Sweep(name=name, description=str(raw.get("description", "")), source=source,
                 scenario_path=scen_path, runs=n, seed=seed, chunk=chunk,
                 variations=variations, axes=tuple(axes), keep=what, downsample=down,
                 digest=digest, closed_loop=loop, scenario_inline=inline,
                 base_dir=Path(base_dir))


def _excited(scenario, axis: str) -> bool:
    from finrocket_sim.core.names import CHANNELS

    u = scenario.fin_commands()
    return bool(np.any(np.abs(u @ CHANNELS[axis][0]) > 0))


def _variation(key: str, spec: Any, params: Params, rd: KeyReader) -> Variation:
    where = f"vary.{key}"
    spec = rd.mapping(spec, where)
    dist = rd.choice(spec, "distribution", DISTRIBUTIONS, at=where)
    need = DISTRIBUTIONS[dist]
    rd.reject_unknown(spec, need | {"distribution", "unit"}, where)
    missing = sorted(need - set(spec))
    if missing:
        raise rd.err(f"{where}.{missing[0]}", f"is missing; a {dist} distribution takes "
                                              f"{', '.join(sorted(need))} (and 'unit')")
    per_fin = False
    units = None  # the spellings of the dimension
    hint = None
    if key in SCALE_KEYS:
        dimension, si_unit = "ratio", "-"
    elif key == BIAS_KEY:
        dimension, si_unit, per_fin = "angle", "rad", True
    elif key == DELAY_KEY:
        dimension, si_unit = "time", "s"
    else:
        try:
            _, si_unit = quantity_at(params, key)
        except KeyError as exc:
            raise rd.err(where, f"is not a preset quantity ({exc.args[0]} is unknown); use a "
                                "key path of the preset (e.g. fins.lift_slope), or one of "
                                f"{', '.join((*SCALE_KEYS, BIAS_KEY))}") from None
        dimension = dimension_of(si_unit)
        # '%': relative to the preset's value
        units = tuple(dict.fromkeys(("%", *units_of(dimension))))
        hint = f"% of the preset's value, or units of {dimension}"
    unit, f = read_unit(spec, dimension, source=rd.source, key=where, error=rd.error,
                        units=units, hint=hint, default=si_unit)
    relative = unit == "%" and key not in SCALE_KEYS
    limit, why = ((MAX_DELAY, f"a delay of at most {MAX_DELAY:g} s") if key == DELAY_KEY
                  else (MAX_MAGNITUDE, f"at most {MAX_MAGNITUDE:g} in SI"))
    args = _distribution_args(rd, spec, where, dist, unit, f, limit, why)
    return Variation(key=key, distribution=dist, args=args, unit=unit, si_unit=si_unit,
                     relative=relative, per_fin=per_fin)


def _distribution_args(rd: KeyReader, spec: dict, where: str, dist: str, unit: str,
                       f: float, limit: float, why: str) -> dict:
    """A distribution's parameters in SI (f: the factor of the file's unit), each checked
    against its range before anything is drawn (the module docstring): a magnitude of at
    most `limit` in SI (why: the reason, for the message)."""
    big = limit / f  # the limit in the file's unit

    def number(k, node=spec, at=where, **kw):
        bounds = {"lo": -big, "hi": big, **kw}
        return rd.number(node, k, at=at, unit=unit, why=why, **bounds)

    args = {}
    for k in sorted(DISTRIBUTIONS[dist]):
        if k == "values":
            v = spec[k]
            if not isinstance(v, list) or not v:
                raise rd.err(f"{where}.values", f"is {v!r}; it must be a non-empty list of "
                                                "numbers")
            items = dict(enumerate(v))
            args[k] = tuple(number(i, items, f"{where}.values") * f for i in items)
        elif k == "n":
            args[k] = rd.integer(spec, "n", at=where, lo=1, hi=MAX_RUNS,
                                 why="the runs walk the grid's points in order")
        elif k == "sigma":  # of ln x: no unit
            args[k] = rd.number(spec, "sigma", at=where, lo=0.0, lo_open=True, hi=MAX_SIGMA,
                                why=f"of ln x; e^{MAX_SIGMA:g} is a factor of "
                                    f"{math.exp(MAX_SIGMA):.0f} a standard deviation")
        elif k == "std":
            args[k] = number("std", lo=0.0) * f
        elif k == "median":
            args[k] = number("median", lo=0.0, lo_open=True) * f
        else:
            args[k] = number(k) * f
    if "low" in args and not args["low"] < args["high"]:
        raise rd.err(where, f"has low {spec['low']:g} and high {spec['high']:g} {unit}; it "
                            f"needs low < high (not merely low <= high: for one value give "
                            f"distribution: list, values: [{spec['low']:g}])")
    if dist == "truncated_normal":
        _check_truncated(rd, where, spec, args, unit)
    return args


def _check_truncated(rd: KeyReader, where: str, spec: dict, args: dict, unit: str) -> None:
    """A truncated normal's bounds must keep `MIN_MASS` of its normal (std 0: the mean
    itself must lie between them)."""
    mean, std, lo, hi = args["mean"], args["std"], args["low"], args["high"]
    if std == 0:
        if not lo <= mean <= hi:
            raise rd.err(where, f"has std 0 and mean {spec['mean']:g} {unit} outside [low, "
                                "high]; give a mean between low and high")
        return
    a, b = (lo - mean) / std, (hi - mean) / std  # the bounds in standard deviations
    mass = _normal_mass(a, b)
    if mass < MIN_MASS:
        raise rd.err(where, f"keeps {mass:.2g} of its normal between low and high (they lie "
                            f"{a:.3g} and {b:.3g} standard deviations from the mean); at "
                            f"least {MIN_MASS:g}: put the mean inside [low, high] or widen "
                            "std (in the file's unit)")


def _normal_mass(a: float, b: float) -> float:
    """P(a <= z <= b) of a standard normal z, a < b, accurate in either tail."""
    r = math.sqrt(2.0)
    if a >= 0:
        return 0.5 * (math.erfc(a / r) - math.erfc(b / r))
    if b <= 0:
        return 0.5 * (math.erfc(-b / r) - math.erfc(-a / r))
    return 1.0 - 0.5 * (math.erfc(b / r) + math.erfc(-a / r))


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
