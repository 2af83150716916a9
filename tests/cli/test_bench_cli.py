"""`finrocket-sim bench --json` prints the documented figures (values are not asserted:
timings on a shared machine are reported by benchmarks/, never tested)."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest


@pytest.mark.slow
def test_bench_json_keys():
    r = subprocess.run([sys.executable, "-m", "finrocket_sim", "bench", "--json", "--nstep",
                        "500", "--nsim", "64"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    for key in ("bare_steps_per_s", "aero_steps_per_s", "batch_steps_per_s", "nthread"):
        assert key in out
    assert out["nsim"] >= 64
    assert all(out[k] > 0 for k in ("bare_steps_per_s", "aero_steps_per_s", "batch_steps_per_s"))
