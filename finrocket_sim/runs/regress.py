"""Regression gate: a scenario suite on both backends against stored baselines.

`run_suite` plays every case of `SUITE` (the paper's three experiments, the Eq. 45
analysis steps, a large step, a doublet, a gusty run, and closed loops: LQR and PID
reference steps, a roll-rate reference, an attitude hold in gusts) on the linear and the
nonlinear backend and flattens `runner.summarize` into metric paths::

    <case>/<backend>/<axis>/<figure>                  peak, peak_time_s, steady_state,
                                                      overshoot_pct, rise_time_s,
                                                      settling_time_s
    <case>/<backend>/tracking/<axis>/<figure>         closed loops: reference_final, peak,
                                                      overshoot_pct, settling_time_s,
                                                      steady_state_error, max_abs_error,
                                                      rms_error (`runs.tracking`)
    <case>/linear_vs_nonlinear/<axis>/<signal>/<fig>  nrmse_fit_pct, peak_error, rms_error

for every axis (and signal) the run excites (a tracked axis: its reference changes or
its error exceeds 1e-6 in its unit). `compare_metrics` checks them against a
baseline file (``baselines/regress.json``) within `tolerance`; `write_baselines` rewrites
it (``finrocket-sim regress --update``).

Tolerances (|now - baseline| <= atol + rtol |baseline|; see `TOLERANCES`):

* linear backend, rtol 1e-6: a fixed matrix recursion x <- Ad x + Bd u after one expm;
  across machines only BLAS summation order / FMA and LAPACK's expm differ, at ~1e-15
  relative, and the recursion is stable (no amplification). 1e-6 leaves nine orders of
  margin and still catches any change of a parameter or of the model.
* nonlinear backend and comparisons, rtol 1e-4: MuJoCo's RK4 is deterministic on one
  machine (two runs give identical bytes, checked by the tests), but libm's sin/cos/exp
  may differ by an ulp across platforms, and the compiler may contract to FMA. What such
  round-off does was measured by perturbing every case's air speed by 1e-12 relative, and
  separately its initial angles by 1e-12 rad: the largest relative change of any metric
  was 5e-10 (amplification <= ~500), and 1e-9 perturbations gave <= 2.2e-7, i.e. the
  response is linear in the perturbation - no chaotic amplification and no jump, friction
  stick-slip and the 30 s roll included. Machine round-off (~1e-15 on the state) thus
  moves the metrics by ~1e-12; 1e-4 is generous, yet far below any real model change.
* times (peak_time_s, rise_time_s, settling_time_s), atol 1e-3 s on top: crossings are
  interpolated between samples, so a tiny change moves them continuously; a peak time is
  a sample time, and 1e-3 s (a tenth of a sample) only forbids a jump to another sample.
* every figure also gets a small atol (1e-9 in its own unit, 1e-6 % for fits) so that
  values that are zero in the baseline do not demand exact zeros.

A metric that is undefined (None: a response still outside its settling band, say) must
stay undefined; a metric missing on either side is a drift too.
"""

from __future__ import annotations

import json
import math
import os
import platform
import time
from dataclasses import dataclass
from pathlib import Path

from finrocket_sim.core import jsonio
from finrocket_sim.core.errors import UserError
from finrocket_sim.core.shipped import runs_from_checkout, shipped

__all__ = [
    "FORMAT", "SUITE", "SUMMARY_FORMAT", "TOLERANCES", "BaselineError", "Drift",
    "compare_metrics", "default_baselines", "default_scenarios_dir", "format_drifts",
    "load_baselines", "metric_table", "out_name", "run_suite", "suite_cases", "summary",
    "tolerance", "write_baselines",
]

FORMAT = "finrocket-regress 1"
#: the format line of the summary.json a check writes into its output folder
SUMMARY_FORMAT = "finrocket-regress-summary 1"

#: (scenario file stem in scenarios/, config override or None)
SUITE: tuple[tuple[str, str | None], ...] = (
    ("paper_pitch_step", None),      # rig
    ("paper_yaw_step", None),        # rig
    ("paper_roll_step", None),       # rig, 30 s: friction breakaway, long roll
    ("paper_pitch_step", "ideal"),
    ("analysis_pitch_step", None),   # ideal
    ("analysis_yaw_step", None),     # ideal
    ("analysis_roll_step", None),    # ideal
    ("pitch_step_30deg", None),      # ideal, large angles
    ("yaw_doublet", None),           # rig
    ("gusty_pitch", None),           # rig, wind steps, gust, seeded turbulence
    ("lqr_pitch_step", None),        # rig, closed loop: LQR tracks a 10 deg pitch step
    ("pid_pitch_step", None),        # rig, closed loop: PID, the same step
    ("lqr_roll_rate", None),         # rig, closed loop: 360 deg/s against the friction
    ("lqr_gust_hold", None),         # rig, closed loop: attitude hold in gusts
)

_TIME_FIGURES = ("peak_time_s", "rise_time_s", "settling_time_s")

#: metric class -> (rtol, atol, reason)
TOLERANCES = {
    "linear": (1e-6, 1e-9, "deterministic linear recursion; only BLAS/LAPACK round-off "
                           "(~1e-15) varies across machines"),
    "nonlinear": (1e-4, 1e-9, "RK4 is deterministic; a 1e-12 perturbation moves any metric "
                              "by <= 5e-10 relative (libm/FMA round-off is smaller)"),
    "comparison": (1e-4, 1e-9, "built from nonlinear outputs"),
    "time": (1e-4, 1e-3, "interpolated crossing or a sample time: 1e-3 s forbids jumping "
                         "a 10 ms sample"),
    "fit": (1e-4, 1e-6, "percent, from nonlinear outputs"),
}


class BaselineError(UserError, ValueError):
    """The baseline file is missing or malformed (a user error: run --update)."""


@dataclass(frozen=True)
class Drift:
    """One metric outside its tolerance (or missing / newly appeared / undefined)."""

    path: str
    baseline: object
    now: object
    tolerance: str
    reason: str


def in_checkout() -> bool:
    """Whether the package runs from a source checkout (whose baselines --update may
    rewrite), not from an installed copy in site-packages."""
    return runs_from_checkout()


#: how to keep baselines of one's own where the shipped ones must not be rewritten
OWN_BASELINES = ("pass --baselines PATH: a file of your own (made with --update --baselines "
                 "PATH) or a checkout's baselines/regress.json")


def default_baselines() -> Path:
    return shipped("baselines") / "regress.json"


def default_scenarios_dir() -> Path:
    return shipped("scenarios")


def case_name(stem: str, config: str | None) -> str:
    return stem if config is None else f"{stem}@{config}"


def suite_cases(only: list[str] | None = None) -> list[tuple[str, str | None]]:
    """The suite, or the cases named in only (case names as `case_name` spells them)."""
    if not only:
        return list(SUITE)
    names = {case_name(s, c): (s, c) for s, c in SUITE}
    bad = [n for n in only if n not in names]
    if bad:
        raise BaselineError(f"unknown regress case {bad[0]!r}; the suite has "
                            f"{', '.join(names)}")
    return [names[n] for n in only]


_TRACKING_FIGURES = ("reference_final", "peak", "overshoot_pct", "settling_time_s",
                     "steady_state_error", "max_abs_error", "rms_error")
_EXCITED = 1e-6  # as the runner's: below this (deg, deg/s) a tracking error is round-off


def _flatten(case: str, summary: dict) -> dict:
    out = {}
    for backend, b in summary["backends"].items():
        for axis, a in b["axes"].items():
            if not a["excited"]:
                continue
            for k in ("peak", "peak_time_s", "steady_state", "overshoot_pct", "rise_time_s",
                      "settling_time_s"):
                out[f"{case}/{backend}/{axis}/{k}"] = a.get(k)
        for axis, a in b.get("tracking", {}).items():
            if a["reference_change"] == 0.0 and a["max_abs_error"] < _EXCITED:
                continue
            for k in _TRACKING_FIGURES:
                out[f"{case}/{backend}/tracking/{axis}/{k}"] = a.get(k)
    comp = summary.get("comparison")
    if comp:
        for model, axes in comp["models"].items():
            for axis, sigs in axes.items():
                for sig, c in sigs.items():
                    if not c["excited"]:
                        continue
                    for k in ("nrmse_fit_pct", "peak_error", "rms_error"):
                        out[f"{case}/{model}_vs_{comp['reference']}/{axis}/{sig}/{k}"] = c[k]
    return out


def run_suite(scenarios_dir: str | Path | None = None, *, only: list[str] | None = None,
              overrides: dict | None = None, progress=None) -> tuple[dict, dict]:
    """Play the suite; returns (metrics path -> value, case -> seconds).

    overrides: extra scenario overrides for every case (used to measure sensitivity).
    """
    from finrocket_sim.runs.runner import run_scenario, summarize
    from finrocket_sim.runs.scenario import load_scenario

    sdir = Path(scenarios_dir) if scenarios_dir else default_scenarios_dir()
    metrics: dict = {}
    timing: dict = {}
    for stem, config in suite_cases(only):
        path = sdir / f"{stem}.yaml"
        if not path.is_file():
            raise BaselineError(f"{path}: suite scenario missing (give --scenarios DIR)")
        ov = dict(overrides or {})
        if config:
            ov["config"] = config
        t0 = time.perf_counter()
        sc = load_scenario(path, overrides=ov or None)
        trajs = {b: run_scenario(sc, b) for b in ("linear", "nonlinear")}
        case = case_name(stem, config)
        metrics.update(_flatten(case, summarize(sc, trajs)))
        timing[case] = time.perf_counter() - t0
        if progress:
            progress(case, timing[case])
    return metrics, timing


def tolerance(path: str) -> tuple[float, float, str]:
    """(rtol, atol, class) of a metric path."""
    parts = path.split("/")
    figure = parts[-1]
    if figure in _TIME_FIGURES:
        cls = "time"
    elif figure.endswith("_pct") and "_vs_" in parts[1]:
        cls = "fit"
    elif "_vs_" in parts[1]:
        cls = "comparison"
    elif parts[1] == "linear":
        cls = "linear"
    else:
        cls = "nonlinear"
    rtol, atol, _ = TOLERANCES[cls]
    if cls == "time" and parts[1] == "linear":
        rtol = TOLERANCES["linear"][0]
    return rtol, atol, cls


def _check(path: str, base, now) -> Drift | None:
    rtol, atol, cls = tolerance(path)
    tol_text = f"{atol:g} + {rtol:g}*|baseline| ({cls})"
    if base is None or now is None:
        if base is None and now is None:
            return None
        return Drift(path, base, now, tol_text, "defined on one side only")
    if isinstance(base, bool) or not isinstance(base, (int, float)):
        return None if base == now else Drift(path, base, now, "exact", "changed")
    if not isinstance(now, (int, float)) or not math.isfinite(now):
        return Drift(path, base, now, tol_text, "not a finite number")
    if abs(now - base) <= atol + rtol * abs(base):
        return None
    return Drift(path, base, now, tol_text, f"differs by {now - base:+.3g}")


def compare_metrics(baseline: dict, now: dict, *, cases: list[str] | None = None
                    ) -> list[Drift]:
    """Drifts of now against baseline (only metrics of the given cases, if any)."""
    def in_cases(p: str) -> bool:
        return cases is None or p.split("/")[0] in cases

    drifts = []
    for path in sorted(p for p in baseline if in_cases(p)):
        if path not in now:
            drifts.append(Drift(path, baseline[path], None, "-", "missing now (not computed)"))
            continue
        d = _check(path, baseline[path], now[path])
        if d:
            drifts.append(d)
    for path in sorted(p for p in now if in_cases(p) and p not in baseline):
        drifts.append(Drift(path, None, now[path], "-", "new metric, not in the baseline "
                                                       "(run regress --update)"))
    return drifts


def metric_table(baseline: dict, now: dict, drifts: list[Drift], *,
                 cases: list[str] | None = None) -> dict:
    """Every metric compared (those of the baseline in ``cases``, and those new now), by
    path: its baseline, its value now, the tolerance (rtol, atol, class, as `_check` applies
    it), drifted or not and why (the `Drift` of `compare_metrics`)."""
    drifted = {d.path: d for d in drifts}
    paths = {p for p in baseline if cases is None or p.split("/")[0] in cases}
    paths |= set(drifted)
    table = {}
    for path in sorted(paths):
        rtol, atol, cls = tolerance(path)
        d = drifted.get(path)
        table[path] = {"baseline": baseline.get(path), "value": now.get(path),
                       "rtol": rtol, "atol": atol, "class": cls,
                       "drifted": d is not None, "reason": d.reason if d else "",
                       "tolerance": d.tolerance if d else f"{atol:g} + {rtol:g}*|baseline|"}
    return table


def summary(baseline_path: Path, baseline: dict, now: dict, drifts: list[Drift],
            cases: list[str], timing: dict, elapsed_s: float | None = None) -> dict:
    """What one check found, as ``summary.json`` of its output folder: the baseline file,
    the cases and their seconds (``elapsed_s``: the suite's in all, as the terminal says
    it), the counts, and `metric_table` (drifted metrics first in ``drifted``, by path)."""
    table = metric_table(baseline, now, drifts, cases=cases)
    return {"format": SUMMARY_FORMAT, "baselines": str(baseline_path), "cases": cases,
            "case_seconds": {c: timing.get(c) for c in cases}, "elapsed_s": elapsed_s,
            "checked": sum(1 for k in baseline if k.split("/")[0] in cases),
            "compared": len(table), "drifted": [d.path for d in drifts],
            "passed": not drifts, "tolerances": {k: {"rtol": v[0], "atol": v[1], "why": v[2]}
                                                 for k, v in TOLERANCES.items()},
            "metrics": table}


def out_name(baseline_path: Path) -> str:
    """The default output's name: the baseline file's stem, or its folder's name for a
    file named regress.json (``baselines/regress.json``: ``out/regress/baselines``)."""
    baseline_path = Path(baseline_path)
    if baseline_path.stem == "regress" and baseline_path.parent.name:
        return baseline_path.parent.name
    return baseline_path.stem


def _fmt(v) -> str:
    if isinstance(v, float):
        return f"{v:.10g}"
    return "null" if v is None else str(v)


def format_drifts(drifts: list[Drift]) -> str:
    """A readable diff: metric path, baseline, value now, tolerance, reason (the headings
    are the keys of a metric in summary.json)."""
    if not drifts:
        return ""
    w = max(len(d.path) for d in drifts)
    lines = [f"{'metric':<{w}}  {'baseline':>16}  {'value':>16}  tolerance; reason"]
    for d in drifts:
        lines.append(f"{d.path:<{w}}  {_fmt(d.baseline):>16}  {_fmt(d.now):>16}  "
                     f"{d.tolerance}; {d.reason}")
    return "\n".join(lines)


def baseline_file(where: str | Path | None) -> Path:
    """``--baselines``: a folder holding regress.json, or a .json file; default the repo's."""
    if where is None:
        return default_baselines()
    p = Path(where)
    return p if p.suffix == ".json" else p / "regress.json"


def _create_hint(path: Path) -> str:
    """How to make a baseline file anew: the --update that writes this one (the shipped
    file of an installed package is not for rewriting)."""
    if path != default_baselines():
        return f"run `finrocket-sim regress --update --baselines {path}` to create it"
    if in_checkout():
        return "run `finrocket-sim regress --update` to create it"
    return f"the package's shipped baselines are not for rewriting: {OWN_BASELINES}"


def load_baselines(path: str | Path) -> dict:
    """The metrics of a baseline file; BaselineError when missing or malformed."""
    path = Path(path)
    hint = _create_hint(path)
    if not path.is_file():
        raise BaselineError(f"{path}: no baseline file; {hint}")
    try:
        doc = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise BaselineError(f"{path}: not valid JSON ({exc}); {hint}") from None
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        got = doc.get("format") if isinstance(doc, dict) else type(doc).__name__
        raise BaselineError(f"{path}: 'format' is {got!r}, expected {FORMAT!r}; {hint}")
    m = doc.get("metrics")
    if not isinstance(m, dict) or not m:
        raise BaselineError(f"{path}: 'metrics' must be a non-empty mapping; {hint}")
    for k, v in m.items():
        if not (v is None or isinstance(v, (int, float, str, bool))):
            raise BaselineError(f"{path}: metric {k!r} has a {type(v).__name__} value; "
                                f"allowed: a number or null; {hint}")
    return m


def write_baselines(path: str | Path, metrics: dict, *, merge_into: dict | None = None) -> Path:
    """Write the baseline file (sorted keys, full precision); merge_into: keep others.

    No time stamps or timings: the same code and libraries give the same bytes.
    """
    import mujoco
    import numpy
    import scipy

    from finrocket_sim.core.version import __version__

    path = Path(path)
    all_metrics = dict(merge_into or {})
    all_metrics.update(metrics)
    doc = {
        "format": FORMAT,
        "about": "Baselines of `finrocket-sim regress`; rewrite only on purpose with "
                 "`finrocket-sim regress --update`. Tolerances live in "
                 "finrocket_sim/runs/regress.py (TOLERANCES), not here.",
        "suite": [case_name(s, c) for s, c in SUITE],
        "generated_with": {"finrocket_sim": __version__, "mujoco": mujoco.__version__,
                           "numpy": numpy.__version__, "scipy": scipy.__version__,
                           "python": platform.python_version(),
                           "machine": platform.machine()},
        "metrics": {k: all_metrics[k] for k in sorted(all_metrics)},
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    # write beside and rename: an interrupted update never leaves a half-written file
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(jsonio.dumps(doc, indent=1) + "\n")
    os.replace(tmp, path)
    return path
