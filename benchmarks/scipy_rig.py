"""A plain scipy model of the rig, for the benchmarks: the paper's equations (docs/model.md,
section 3) integrated by `scipy.integrate.solve_ivp`.

The gimbal holds the centre of mass still (r, r-dot = 0), so the state is the attitude
and its rate, (phi, theta, psi, phidot, thetadot, psidot); the fin commands are held
between samples (the scenario's zero-order hold), each stretch of constant command one
solve_ivp call with the samples as t_eval. Written plainly, the way one would by hand:
the local angles of attack of the four fins, the fin and body moments, J^-1 M.

Tolerance: rtol 1e-9, atol 1e-10 rad (rad/s), below the engine's own RK4 error at 1 ms
(~5e-8 rad over 3 s, docs/model.md section 7), so the comparison is at the project's
accuracy and the figure is not flattered by a loose scipy.
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from finrocket_sim.linear.model import body_area_moments

RTOL, ATOL = 1e-9, 1e-10


def rig_rhs(p, v: float):
    """f(t, x, delta) of the paper's attitude equations at air speed v [m/s]."""
    q = 0.5 * p.air.density * v**2
    lx, ly = p.fins.x_cp, p.fins.r_cp
    kf = p.fins.area * q * p.fins.lift_slope
    kb = q * p.body.lift_slope
    _, l1, l2 = body_area_moments(p)
    j_inv = np.linalg.inv(p.inertia)

    def f(t, x, d):
        phi, theta, psi, phd, thd, psd = x
        a1 = theta + (-lx * thd + ly * phd) / v + d[0]
        a2 = psi + (-lx * psd + ly * phd) / v + d[1]
        a3 = -theta + (lx * thd + ly * phd) / v + d[2]
        a4 = -psi + (lx * psd + ly * phd) / v + d[3]
        m_fin = kf * np.array([-ly * (a1 + a2 + a3 + a4), lx * (a1 - a3), lx * (a2 - a4)])
        m_body = kb * np.array([0.0, l1 * theta - l2 * thd / v, l1 * psi - l2 * psd / v])
        acc = j_inv @ (m_fin + m_body)
        return [phd, thd, psd, acc[0], acc[1], acc[2]]

    return f


def scipy_run(scenario) -> np.ndarray:
    """(n, 6) attitude [rad] and rates [rad/s] at the scenario's samples."""
    t = scenario.times()
    u = scenario.fin_commands()
    f = rig_rhs(scenario.params, scenario.mean_air_speed())
    x = np.zeros(6)
    ini = scenario.initial
    x[:3], x[3:] = ini.euler, ini.euler_rates
    out = np.empty((t.size, 6))
    out[0] = x
    change = np.flatnonzero(np.any(u[1:-1] != u[:-2], axis=1)) + 1
    edges = np.concatenate([[0], change, [t.size - 1]])
    for lo, hi in zip(edges[:-1], edges[1:], strict=True):
        sol = solve_ivp(f, (t[lo], t[hi]), x, args=(u[lo],), t_eval=t[lo + 1:hi + 1],
                        rtol=RTOL, atol=ATOL)
        out[lo + 1:hi + 1] = sol.y.T
        x = sol.y[:, -1]
    return out
