"""Jacobian benchmark: one batch of 1 + n simulations against 1 + n serial ones, one run.

    python benchmarks/bench_ident.py [--nparams N] [--duration S]

The identification's forward-difference Jacobian runs the nominal parameters and each
stepped parameter side by side on one `RigBatch` (`finrocket_sim.ident.fit`). This times
that batch against the same 1 + n simulations run one at a time (the baseline, measured in
the same process), over a pitch-step log of the paper preset, and checks that both give
the same outputs. Reported, never asserted: the machines are shared.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from finrocket_sim.ident.logdata import LogData
from finrocket_sim.ident.parameters import cases_for, resolve_parameters
from finrocket_sim.ident.simulate import simulate_log
from finrocket_sim.params import load_preset

KEYS = ("fins.lift_slope", "gimbal.pitch.coulomb", "gimbal.pitch.damping", "servo.kp",
        "body.crossflow_cdc", "scale.drag", "air.speed", "gimbal.roll.coulomb")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--nparams", type=int, default=4, help=f"1..{len(KEYS)}")
    ap.add_argument("--duration", type=float, default=3.0, help="log length [s]")
    args = ap.parse_args()
    p = load_preset("paper")
    free = resolve_parameters(list(KEYS[:args.nparams]), p)
    z = np.array([f.initial for f in free])
    values = np.vstack([z, z * (1 + 1e-3 * np.eye(len(free)))])
    t = np.arange(0.0, args.duration + 0.005, 0.01)
    u = np.radians([8.0, 0.0, -8.0, 0.0])
    log = LogData(name="bench", path="", t=t, commands=np.tile(u, (t.size, 1)),
                  outputs=np.zeros((t.size, 6)), fins0=np.zeros(4), air_speed=p.air.speed,
                  synthetic=True)
    cases = cases_for(free, p, values)
    t0 = time.perf_counter()
    serial = np.concatenate([simulate_log(log, [c], p) for c in cases])
    t_serial = time.perf_counter() - t0
    t0 = time.perf_counter()
    batch = simulate_log(log, cases, p)
    t_batch = time.perf_counter() - t0
    same = bool(np.array_equal(serial, batch))
    print(f"{len(cases)} simulations of {args.duration:g} s: serial {t_serial:.3f} s "
          f"(baseline), one batch {t_batch:.3f} s, speed-up {t_serial / t_batch:.2f}x; "
          f"outputs bit-identical: {same}")


if __name__ == "__main__":
    main()
