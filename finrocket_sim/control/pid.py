"""Per-channel discrete PID: derivative on the measurement through a first-order filter.

For channel c with tracked signal y (theta, psi, and phi or phidot) and reference r,
at sample k (period dt)::

    e[k] = r[k] - y[k]
    D[k] = a D[k-1] + b (y[k] - y[k-1]),  a = Tf / (Tf + dt),  b = kd / (Tf + dt)
    U[k] = kp e[k] + I[k] - D[k]
    I[k+1] = I[k] + ki dt e[k]

D is the backward-Euler form of kd s / (Tf s + 1) acting on the measurement (no kick on
a reference step). Saturation, the clamping anti-windup of I and the computation delay
are the controller interface's (`finrocket_sim.control.interface`), like every law's.

Signs: on the paper's fin patterns all three channels have a negative gain (a positive
U_theta pitches the nose down, a positive U_phi rolls negative), so working gains are
negative.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from finrocket_sim.control.interface import ATTITUDE_NAMES, ROLL_MODES, LinearLaw
from finrocket_sim.control.mixing import CHANNEL_ORDER


@dataclass(frozen=True)
class PIDGains:
    """One channel's gains (SI: U [rad] per rad of error, per rad s, per rad/s) and filter."""

    kp: float = 0.0
    ki: float = 0.0
    kd: float = 0.0
    filter_time: float = 0.0  # Tf [s]; 0: a plain backward difference


def pid_law(gains: dict, *, dt: float, delay: int = 1, roll_mode: str = "rate") -> LinearLaw:
    """The LinearLaw of three channel PIDs; gains: channel name -> PIDGains (absent: zero).

    Law states per channel: (I, D[k-1], y[k-1]).
    """
    tracked = ("theta", "psi", ROLL_MODES[roll_mode])
    nv = 9 + 3 * delay
    a = np.zeros((9, 9))
    b = np.zeros((9, nv))
    c = np.zeros((3, 9))
    d = np.zeros((3, nv))
    names = []
    for ch, axis in enumerate(CHANNEL_ORDER):
        g = gains.get(axis, PIDGains())
        fa = g.filter_time / (g.filter_time + dt)
        fb = g.kd / (g.filter_time + dt)
        iy = ATTITUDE_NAMES.index(tracked[ch])
        ir = 6 + ch
        i_int, i_d, i_y = 3 * ch, 3 * ch + 1, 3 * ch + 2
        # output
        c[ch, i_int], c[ch, i_d], c[ch, i_y] = 1.0, -fa, fb
        d[ch, iy] = -g.kp - fb
        d[ch, ir] = g.kp
        # integrator, filter memory, measurement memory
        a[i_int, i_int] = 1.0
        b[i_int, ir], b[i_int, iy] = g.ki * dt, -g.ki * dt
        a[i_d, i_d], a[i_d, i_y], b[i_d, iy] = fa, -fb, fb
        b[i_y, iy] = 1.0
        names += [f"int_{tracked[ch]}", f"deriv_{tracked[ch]}", f"prev_{tracked[ch]}"]
    return LinearLaw(A=a, B=b, C=c, D=d, dt=dt, delay=delay, roll_mode=roll_mode,
                     integrators=(0, 3, 6), state_names=tuple(names), kind="pid")
