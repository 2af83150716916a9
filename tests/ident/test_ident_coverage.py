"""The 95 % intervals of `identify` hold the truth in 95 % of noise seeds on the rig's own
synthetic logs (benchmarks/bench_ident_coverage.py: logs of a perturbed rig written by
synth-log, one per seed; the truth is the perturbed preset, known apart from the fit)."""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import pytest

_PATH = Path(__file__).resolve().parents[2] / "benchmarks" / "bench_ident_coverage.py"
_spec = importlib.util.spec_from_file_location("bench_ident_coverage", _PATH)
bench = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(bench)

SEEDS = 20


@pytest.mark.slow
@pytest.mark.parametrize("study", ["lift", "roll"])
def test_intervals_hold_the_truth_in_the_rig_logs_of_20_seeds(study, tmp_path):
    """Coverage at least 85 % (17 of 20): an honest 95 % interval falls below that in
    1.6 % of 20-seed studies (binomial), one at the white formula's width does not reach
    it on the rig (docs/identification.md). And not wide to pass: the mean half-width is
    at most 1.5 times 1.96 standard deviations of the seeds' own estimates (the deviation
    of 20 draws is known to 1 / sqrt(2 x 19) = 16 %: 1.5 is three of those above the
    honest 1)."""
    result = bench.run_study(study, range(SEEDS), "A", folder=tmp_path)
    for key, p in result["parameters"].items():
        assert p["coverage"] >= 0.85, (key, p["coverage"])
        assert p["width_over_scatter"] < 1.5, (key, p["width_over_scatter"])
        # and the estimates centre on the truth: the mean error within three standard
        # errors of a mean of 20
        assert abs(p["mean_error"]) < 3 * p["scatter_sd"] / math.sqrt(SEEDS), key
