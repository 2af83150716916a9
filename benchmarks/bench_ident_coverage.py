"""Coverage of `identify`'s 95 % intervals on the rig's own synthetic logs.

    python benchmarks/bench_ident_coverage.py [--seeds N] [--perturbation A|B]
                                              [--studies lift,roll,swing] [--json FILE]

The truth is the `paper` preset with some of its parameters changed (`PERTURBATIONS`);
`finrocket-sim synth-log` writes its logs (rig configuration: servo slew, friction, IMU
noise) with N different noise seeds, and each seed's logs are identified starting from
the paper's values of the study's free parameters (the others at the truth: the model is
right but for what is fitted). Per parameter it reports how often the truth lies inside its 95 %
interval, with the binomial (Clopper-Pearson) 95 % range of that fraction, and how wide
the intervals are against the seeds' own scatter: the mean half-width over 1.96 times the
standard deviation of the estimates (1: the width the scatter asks for; above 1 too wide,
below too narrow). The baseline, measured in the same fits: the white-residual formula
alone (`ident.statistics`, method ``white`` without the starts), what `identify` reported
before the intervals took correlated errors into account.

Studies (each its own fit per seed):

- ``lift``: ``fins.lift_slope`` from a pitch doublet (+-8 deg, 1 s a side, 3 s);
- ``roll``: ``gimbal.roll.coulomb`` from a roll step (-20 deg, which breaks the bearing
  away, 1.5 s);
- ``doublet_step``: both from one 10 s log, the doublet at 0.5 s and the roll step at 5 s
  (the roll's start then shapes the pitch's last seconds too);
- ``swing``: ``gimbal.pitch.damping`` and ``gimbal.pitch.coulomb`` from three wind-off
  swings (a slow coast to rest, 13 s, and pushes at 29 and 46 deg/s; each log's start
  fitted), docs/identification.md.

Wall time, not asserted: a fit is seconds (lift, roll) to a minute (swing) on one core.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import math
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml
from scipy import stats

from finrocket_sim.cli import main as cli_main
from finrocket_sim.ident import identify, load_log, resolve_parameters
from finrocket_sim.params import load_preset, preset_path
from finrocket_sim.params.keys import quantity_at, with_value

#: factors on the paper preset's values that make the truth (A: the study's own; B: the
#: recovery tests' rig, tests/ident/test_ident_recovery.py)
PERTURBATIONS = {
    "A": {"fins.lift_slope": 1.12, "gimbal.roll.coulomb": 0.75,
          "gimbal.pitch.damping": 2.0, "gimbal.pitch.coulomb": 1.2},
    "B": {"fins.lift_slope": 0.85, "gimbal.roll.coulomb": 1.3,
          "gimbal.pitch.damping": 3.0, "gimbal.pitch.coulomb": 1.0},
}

_DEG = lambda v: {"value": v, "unit": "deg"}  # noqa: E731
_SEC = lambda v: {"value": v, "unit": "s"}  # noqa: E731


def _swing(theta0_deg: float, rate_deg_s: float, duration_s: float) -> dict:
    return {"duration": _SEC(duration_s), "inputs": [],
            "wind": {"speed": {"value": 0.0, "unit": "m/s"}},
            "initial_state": {"euler": _DEG([0.0, theta0_deg, 0.0]),
                              "euler_rates": {"value": [0.0, rate_deg_s, 0.0],
                                              "unit": "deg/s"}}}


#: study -> (free keys, {log name: scenario keys})
STUDIES = {
    "lift": (["fins.lift_slope"], {
        "doublet": {"duration": _SEC(3.0), "inputs": [
            {"channel": "pitch", "signal": "doublet", "amplitude": _DEG(8.0),
             "start": _SEC(0.3), "width": _SEC(1.0)}]}}),
    "roll": (["gimbal.roll.coulomb"], {
        "roll_step": {"duration": _SEC(1.5), "inputs": [
            {"channel": "roll", "signal": "step", "amplitude": _DEG(-20.0),
             "start": _SEC(0.3)}]}}),
    "doublet_step": (["fins.lift_slope", "gimbal.roll.coulomb"], {
        "doublet_step": {"duration": _SEC(10.0), "inputs": [
            {"channel": "pitch", "signal": "doublet", "amplitude": _DEG(8.0),
             "start": _SEC(0.5), "width": _SEC(1.0)},
            {"channel": "roll", "signal": "step", "amplitude": _DEG(-20.0),
             "start": _SEC(5.0)}]}}),
    "swing": (["gimbal.pitch.damping", "gimbal.pitch.coulomb"], {
        "swing_slow": _swing(-28.0, 7.45, 13.0),
        "swing_29": _swing(28.0, -28.6, 1.8),
        "swing_46": _swing(-28.0, 45.8, 1.1),
    }),
}


def truth_preset(folder: Path, perturbation: str) -> Path:
    """The perturbed paper preset as a file (the lift table's first point kept on the
    lift line, as the loader insists)."""
    doc = yaml.safe_load(preset_path("paper").read_text())
    for key, factor in PERTURBATIONS[perturbation].items():
        node = doc
        for part in key.split("."):
            node = node[part]
        node["value"] *= factor
    fins = doc["fins"]
    fins["stall_cl"]["value"][0] = fins["lift_slope"]["value"] * math.radians(
        fins["stall_alpha"]["value"][0])
    path = folder / f"truth_{perturbation}.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


def synth_logs(folder: Path, preset: Path, study: str, seed: int) -> list[Path]:
    """The study's logs of the truth with noise seed `seed` (one seed a log)."""
    logs = []
    for k, (name, keys) in enumerate(STUDIES[study][1].items()):
        scen = folder / f"{study}_{name}_{seed}.yaml"
        scen.write_text(yaml.safe_dump({
            "name": name, "description": "coverage study", "preset": str(preset),
            "config": "rig", "sample_rate": {"value": 100, "unit": "Hz"},
            "seed": 1000 * seed + k, **keys}))
        out = folder / f"{study}_{name}_{seed}.csv"
        with contextlib.redirect_stdout(io.StringIO()):
            if cli_main(["synth-log", str(scen), "--out", str(out), "--overwrite"]) != 0:
                raise RuntimeError(f"synth-log failed for {scen}")
        logs.append(out)
    return logs


def clopper_pearson(hits: int, n: int) -> tuple[float, float]:
    """Exact 95 % range of a binomial fraction from hits of n."""
    lo = stats.beta.ppf(0.025, hits, n - hits + 1) if hits > 0 else 0.0
    hi = stats.beta.ppf(0.975, hits + 1, n - hits) if hits < n else 1.0
    return float(lo), float(hi)


def run_study(study: str, seeds, perturbation: str = "A", folder: Path | None = None,
              progress=None) -> dict:
    """Identify the study's parameters from the logs of each seed; per parameter the
    truth, the estimates, their intervals and their coverage (see the module docstring)."""
    keys, _ = STUDIES[study]
    paper = load_preset("paper")
    with contextlib.ExitStack() as stack:
        if folder is None:
            folder = Path(stack.enter_context(tempfile.TemporaryDirectory()))
        preset = truth_preset(folder, perturbation)
        truth = load_preset(preset)
        # the model is right but for the free parameters, which start from the paper's
        base = truth
        for key in keys:
            base = with_value(base, key, quantity_at(paper, key)[0])
        free = resolve_parameters(keys, base)
        rows, t0 = [], time.perf_counter()
        for seed in seeds:
            logs = [load_log(p) for p in synth_logs(folder, preset, study, seed)]
            res = identify(logs, free, base)
            rows.append([(e.value, e.ci95, e.white_ci95, e.effective_samples)
                         for e in res.estimates])
            if progress:
                progress(f"{study} seed {seed}: " + ", ".join(
                    f"{e.key} {e.value:.6g} +- {e.ci95:.3g}" for e in res.estimates))
        wall = time.perf_counter() - t0
    arr = np.array(rows)  # (seed, parameter, [value, ci95, white ci95, n_eff])
    out = {"study": study, "perturbation": perturbation, "seeds": len(rows),
           "wall_s": wall, "parameters": {}}
    for i, key in enumerate(keys):
        true = quantity_at(truth, key)[0]
        value, ci, white, n_eff = arr[:, i].T
        err = value - true
        hits, hits_white = int(np.sum(np.abs(err) <= ci)), int(np.sum(np.abs(err) <= white))
        scatter = float(np.std(value, ddof=1)) if len(rows) > 1 else math.nan
        scatter = scatter if scatter > 0 else math.nan
        out["parameters"][key] = {
            "truth": true, "unit": quantity_at(truth, key)[1],
            "coverage": hits / len(rows), "hits": hits,
            "coverage_range95": clopper_pearson(hits, len(rows)),
            "coverage_white": hits_white / len(rows),
            "coverage_white_range95": clopper_pearson(hits_white, len(rows)),
            "mean_half_width": float(np.mean(ci)),
            "mean_half_width_white": float(np.mean(white)),
            "scatter_sd": scatter,
            "width_over_scatter": float(np.mean(ci)) / (1.96 * scatter),
            "white_width_over_scatter": float(np.mean(white)) / (1.96 * scatter),
            "mean_error": float(np.mean(err)),
            "mean_effective_samples": float(np.mean(n_eff)),
            "estimates": value.tolist(), "half_widths": ci.tolist()}
    return out


def format_study(result: dict) -> str:
    lines = []
    for key, p in result["parameters"].items():
        lo, hi = p["coverage_range95"]
        wlo, whi = p["coverage_white_range95"]
        lines.append(
            f"{result['study']:>5} {key:<22} truth {p['truth']:.6g} {p['unit']}: coverage "
            f"{100 * p['coverage']:.0f} % [{100 * lo:.0f}, {100 * hi:.0f}] "
            f"(white baseline {100 * p['coverage_white']:.0f} % [{100 * wlo:.0f}, "
            f"{100 * whi:.0f}]), half-width {p['mean_half_width']:.3g} = "
            f"{p['width_over_scatter']:.2f} x 1.96 scatter sd {p['scatter_sd']:.3g} "
            f"(white {p['white_width_over_scatter']:.2f} x), mean error "
            f"{p['mean_error']:+.3g}, effective samples {p['mean_effective_samples']:.0f}")
    lines.append(f"{result['study']:>5} {result['seeds']} seeds, perturbation "
                 f"{result['perturbation']}, {result['wall_s']:.0f} s")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=20, help="noise seeds (logs) per study")
    ap.add_argument("--first-seed", type=int, default=0)
    ap.add_argument("--perturbation", choices=sorted(PERTURBATIONS), default="A")
    ap.add_argument("--studies", default=",".join(STUDIES),
                    help=f"comma-separated, of {', '.join(STUDIES)}")
    ap.add_argument("--json", default=None, help="write the results to this file")
    ap.add_argument("--quiet", action="store_true", help="no line per seed")
    args = ap.parse_args(argv)
    seeds = range(args.first_seed, args.first_seed + args.seeds)
    results = []
    for study in args.studies.split(","):
        if study not in STUDIES:
            print(f"unknown study {study!r}; choose from {', '.join(STUDIES)}",
                  file=sys.stderr)
            return 2
        results.append(run_study(study, seeds, args.perturbation,
                                 progress=None if args.quiet else print))
        print(format_study(results[-1]), flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
