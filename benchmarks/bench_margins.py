"""Margins benchmark: margins() vs python-control's stability_margins vs the previous grid.

    python benchmarks/bench_margins.py [--repeat N]

Prints the time per call of finrocket_sim.linear.analysis.margins on the paper's pitch and
roll channels, next to control.stability_margins on the same system and, as the baseline
from the same run, the previous grid-search implementation (kept below for comparison
only). Reported, never asserted: the machines are shared.
"""

from __future__ import annotations

import argparse
import math
import time

import control
import numpy as np
from scipy.optimize import brentq

from finrocket_sim.linear import analysis
from finrocket_sim.linear.model import linear_model
from finrocket_sim.params import load_preset

# ---- previous implementation, kept here for comparison only ----------------------------
# A 40001-point logarithmic grid of direct linear solves, sign changes refined by brentq;
# DC gain judged singular by cond(A) > 1e12. Not used by the package.

_PREVIOUS_GRID = np.logspace(-4, 4, 40001)


def _previous_freqresp(sys, w):
    a, b, c, d = (np.asarray(m, dtype=float) for m in (sys.A, sys.B, sys.C, sys.D))
    eye = np.eye(a.shape[0])
    out = np.empty(w.shape, dtype=complex)
    for k, wk in enumerate(w):
        out[k] = (c @ np.linalg.solve(1j * wk * eye - a, b))[0, 0] + d[0, 0]
    return out


def _previous_dc_gain(sys):
    a = np.asarray(sys.A, dtype=float)
    if np.linalg.cond(a) > 1e12:
        return math.inf
    return float((-np.asarray(sys.C) @ np.linalg.solve(a, sys.B) + sys.D)[0, 0])


def previous_margins(g):
    """The previous analysis.margins (grid search); returns (pm, wc, dm, gm, wpc)."""
    w = _PREVIOUS_GRID
    resp = _previous_freqresp(g, w)
    mag = np.abs(resp)

    def at(x):
        return _previous_freqresp(g, np.array([x]))[0]

    cross = []
    sign = np.sign(mag - 1.0)
    for k in np.nonzero(sign[:-1] * sign[1:] < 0)[0]:
        cross.append(brentq(lambda x: math.log(abs(at(x))), w[k], w[k + 1],
                            xtol=1e-14, rtol=1e-13))
    pms = [(math.degrees(np.angle(-at(wc))) + 360.0) % 360.0 - 180.0 for wc in cross]
    pm = wc = dm = None
    if pms:
        k = int(np.argmin(pms))
        pm, wc = pms[k], cross[k]
        dm = math.radians(pm) / wc * 1e3 if pm > 0 else 0.0
    gms = []
    g0 = _previous_dc_gain(g)
    if math.isfinite(g0) and g0 < 0:
        gms.append((0.0, -20 * math.log10(abs(g0))))
    im = resp.imag
    for k in np.nonzero(np.sign(im[:-1]) * np.sign(im[1:]) < 0)[0]:
        wp = brentq(lambda x: at(x).imag, w[k], w[k + 1], xtol=1e-14, rtol=1e-13)
        val = at(wp)
        if val.real < 0 and abs(val) > 1e-6:
            gms.append((wp, -20 * math.log10(abs(val))))
    wpc, gm = min(gms, key=lambda t: abs(t[1])) if gms else (None, None)
    return pm, wc, dm, gm, wpc

# ---- end of the previous implementation ------------------------------------------------


def per_call_ms(fn, arg, repeat: int) -> float:
    fn(arg)  # warm caches and imports
    best = math.inf
    for _ in range(3):  # best of three batches: the machines are shared
        t0 = time.perf_counter()
        for _ in range(repeat):
            fn(arg)
        best = min(best, (time.perf_counter() - t0) / repeat)
    return best * 1e3


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=200, help="calls per batch (new, python-control)")
    args = ap.parse_args()
    model = linear_model(load_preset("paper"))
    print(f"{'channel':8s} {'margins':>12s} {'stability_margins':>18s} {'previous grid':>14s}"
          f" {'speed-up':>9s}")
    for axis in ("pitch", "roll"):
        g = model.channel(axis)
        new = per_call_ms(analysis.margins, g, args.repeat)
        pc = per_call_ms(control.stability_margins, g, args.repeat)
        prev = per_call_ms(previous_margins, g, 2)
        print(f"{axis:8s} {new:9.3f} ms {pc:15.3f} ms {prev:11.1f} ms {prev / new:8.0f}x")
        m = analysis.margins(g)
        print(f"{'':8s} new:      PM {m.pm_deg} deg @ {m.wc_rad_s} rad/s, DM {m.dm_ms} ms, "
              f"GM {m.gm_db} dB @ {m.wpc_rad_s}")
        pm, wc, dm, gm, wpc = previous_margins(g)
        print(f"{'':8s} previous: PM {pm} deg @ {wc} rad/s, DM {dm} ms, GM {gm} dB @ {wpc}")


if __name__ == "__main__":
    main()
