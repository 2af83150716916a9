"""A hand-written scipy model of the nonlinear ``ideal`` rig, for the benchmarks: what a user
would write instead of the MuJoCo model to simulate the same physics.

The ``ideal`` configuration (finrocket_sim/nonlinear/models/README.md and model.py) is one rigid
body, the rocket with its fins, turning about the gimbal's pivot through three hinges yaw (z),
pitch (y), roll (x) in that order: the body-to-tunnel rotation is R = Rz(psi) Ry(theta)
Rx(phi). Its centre of mass is on the pivot and the rings are static, so there is no ring
inertia, no gravity moment and no friction, limits or damping. The fins have no bodies: the
commanded angle is the fin's deflection. The aerodynamics are those of the engine plugin in
``ideal``, recomputed here in numpy at every right-hand-side evaluation:

- per fin i (centre of pressure cp_i, mounted at roll angle (i-1) 90 deg, deflected about
  its span axis by delta_i): the local air velocity u = R^T w - omega x cp_i (rotation rate
  included), its components in the deflected fin's chord plane, the angle of attack
  alpha = atan2(-u_z, -u_x) there and the lift 1/2 rho |u|^2 A C_La alpha, perpendicular to
  the local flow in that plane (linear lift: ``ideal`` has no stall table and no fin drag);
- per body strip j (N midpoint strips along the axis, area width x dx): the cross-flow lift
  1/2 rho A_j C_La,b (-u_x) u_perp with u_perp the strip's air velocity across the axis
  (``ideal`` has no viscous cross-flow). The axial drag acts along the axis through the
  pivot and has no moment about it, so it is left out.

The moments drive Euler's equations J omega_dot = M - omega x J omega (J from
`finrocket_sim.params.mass.mass_properties`, the rocket body's inertia in ``ideal``), and the
hinge rates follow from omega = E(phi, theta) (phidot, thetadot, psidot). The state is
(phi, theta, psi, phidot, thetadot, psidot); the fin commands and the air velocity are held
between samples (the scenario's zero-order hold), each stretch of constant input one
`solve_ivp` call with the samples as t_eval.

Tolerances: DOP853 (the fastest of scipy's explicit methods here) at rtol = atol = 1e-8
(rad, rad/s) makes an error of ~1.5e-8 rad on the 13 s paper pitch step, the order of the
project's stated accuracy (RK4 at 1 ms: ~5e-8 rad over 3 s on the fast runs, docs/model.md
section 7). On this slow, smooth run the engine does far better (~3e-13 rad against a
1e-13 solution), which scipy matches only at rtol = atol = 1e-13 (`TIGHT`): the benchmark
times both.
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from finrocket_sim.params.mass import mass_properties

METHOD, RTOL, ATOL = "DOP853", 1e-8, 1e-8
TIGHT = 1e-13  # rtol = atol of the reference solution (the engine's accuracy on this run)


class IdealRig:
    """Right-hand side of the ``ideal`` rig's equations of motion for a preset `p`."""

    def __init__(self, p):
        _, cm, self.inertia = mass_properties(p)
        if np.any(cm != 0.0):
            raise ValueError("the ideal rig holds the centre of mass on the pivot; "
                             f"this preset's is at {cm} m (gravity would need a moment)")
        self.inertia_inv = np.linalg.inv(self.inertia)
        f, b, rho = p.fins, p.body, p.air.density
        mount = np.arange(4) * np.pi / 2  # fin i on the roll angle (i-1) 90 deg
        self.cos_mount, self.sin_mount = np.cos(mount), np.sin(mount)
        self.fin_cp = np.stack([np.full(4, f.x_cp), f.r_cp * np.round(np.cos(mount)),
                                f.r_cp * np.round(np.sin(mount))], axis=1)  # (4, 3)
        self.fin_k = 0.5 * rho * f.area * f.lift_slope  # lift = k |u|^2 alpha
        dx = b.length / b.n_strips
        self.strip_x = b.x_nose - (np.arange(b.n_strips) + 0.5) * dx  # (N,)
        self.strip_k = 0.5 * rho * b.width * dx * b.lift_slope

    def aero_moment(self, euler, omega, delta, air) -> np.ndarray:
        """Aerodynamic moment about the pivot [N m], body axes, at attitude euler (phi,
        theta, psi), body rates omega, fin angles delta (4,) and air velocity `air` (tunnel)."""
        phi, theta, psi = euler
        cf, sf = np.cos(phi), np.sin(phi)
        ct, st = np.cos(theta), np.sin(theta)
        cp, sp = np.cos(psi), np.sin(psi)
        rot = np.array([[ct * cp, sf * st * cp - cf * sp, cf * st * cp + sf * sp],
                        [ct * sp, sf * st * sp + cf * cp, cf * st * sp - sf * cp],
                        [-st, sf * ct, cf * ct]])  # Rz(psi) Ry(theta) Rx(phi)
        wind = rot.T @ air  # air velocity at the pivot, body axes

        # fins: local flow, then the deflected fin's frame (mount Rx(g), deflection Ry(delta))
        u = wind - np.cross(omega, self.fin_cp)  # (4, 3)
        u_normal = -self.sin_mount * u[:, 1] + self.cos_mount * u[:, 2]  # fin-normal of mount
        cd, sd = np.cos(delta), np.sin(delta)
        chord = cd * u[:, 0] - sd * u_normal  # along the deflected chord
        normal = sd * u[:, 0] + cd * u_normal  # across it
        speed = np.hypot(chord, normal)
        alpha = np.arctan2(-normal, -chord)
        lift = self.fin_k * speed * alpha  # |u|^2 alpha, times the unit (-normal, chord) / |u|
        lx, ln = -lift * normal, lift * chord  # lift in the fin frame: chord, normal parts
        nx, nn = cd * lx + sd * ln, -sd * lx + cd * ln  # back to the mount frame
        force = np.stack([nx, -self.sin_mount * nn, self.cos_mount * nn], axis=1)
        moment = np.cross(self.fin_cp, force).sum(axis=0)

        # body strips at (x, 0, 0): air u = wind - omega x (x, 0, 0)
        x = self.strip_x
        ux = wind[0]
        uy = wind[1] - omega[2] * x
        uz = wind[2] + omega[1] * x
        fy = self.strip_k * (-ux) * uy
        fz = self.strip_k * (-ux) * uz
        moment[1] -= np.sum(x * fz)  # (x, 0, 0) x (0, fy, fz) = (0, -x fz, x fy)
        moment[2] += np.sum(x * fy)
        return moment

    def rhs(self, t, state, delta, air):
        phi, theta, _ = state[:3]
        rates = state[3:]
        cf, sf, ct, st = np.cos(phi), np.sin(phi), np.cos(theta), np.sin(theta)
        # omega = E rates, rates = (phidot, thetadot, psidot)
        e = np.array([[1.0, 0.0, -st], [0.0, cf, sf * ct], [0.0, -sf, cf * ct]])
        omega = e @ rates
        phd, thd, psd = rates
        e_dot_rates = np.array([
            -psd * ct * thd,
            -thd * sf * phd + psd * (cf * ct * phd - sf * st * thd),
            -thd * cf * phd - psd * (sf * ct * phd + cf * st * thd)])
        m = self.aero_moment(state[:3], omega, delta, air)
        omega_dot = self.inertia_inv @ (m - np.cross(omega, self.inertia @ omega))
        acc = np.linalg.solve(e, omega_dot - e_dot_rates)
        return np.concatenate([rates, acc])


def scipy_run(scenario, rtol: float = RTOL, atol: float = ATOL, method: str = METHOD,
              stats: dict | None = None) -> np.ndarray:
    """(n, 6) (phi, theta, psi) [rad] and their rates [rad/s] at the scenario's samples;
    stats, if given, receives ``nfev``, the right-hand-side evaluations of the run."""
    rig = IdealRig(scenario.params)
    t = scenario.times()
    u = scenario.fin_commands()
    air = scenario.air_velocity()
    x = np.zeros(6)
    ini = scenario.initial
    x[:3], x[3:] = ini.euler, ini.euler_rates
    out = np.empty((t.size, 6))
    out[0] = x
    held = np.concatenate([u, air], axis=1)
    change = np.flatnonzero(np.any(held[1:-1] != held[:-2], axis=1)) + 1
    edges = np.concatenate([[0], change, [t.size - 1]])
    nfev = 0
    for lo, hi in zip(edges[:-1], edges[1:], strict=True):
        sol = solve_ivp(rig.rhs, (t[lo], t[hi]), x, method=method, args=(u[lo], air[lo]),
                        t_eval=t[lo + 1:hi + 1], rtol=rtol, atol=atol)
        if not sol.success:
            raise RuntimeError(f"solve_ivp failed at t = {t[lo]:g} s: {sol.message}")
        out[lo + 1:hi + 1] = sol.y.T
        x = sol.y[:, -1]
        nfev += sol.nfev
    if stats is not None:
        stats["nfev"] = nfev
    return out

