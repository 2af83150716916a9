"""Slow, obvious reference implementation of the finrocket.aero forces (test helper only).

Written from the physics description, not from the C code: every surface (four fins, N body
strips) is handled separately with explicit rotation matrices, and its force and the point where
it acts are listed; totals are summed at the end. Pure numpy, no MuJoCo.

Conventions: body frame at the CM, x forward (nose), y right, z down; wind in the world frame;
R maps body to world. Air velocity relative to a body-fixed point p (body frame):
    u(p) = R^T wind - (v0 + omega x p).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


def rot_x(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


@dataclass(frozen=True)
class AeroConfig:
    rho: float = 1.204
    wind_speed: float = 12.0
    fin_area: float = 0.0045
    fin_cla: float = 3.6
    fin_cd0: float = 0.03
    fin_k: float = 0.12
    fin_x: float = -0.26
    fin_r: float = 0.07
    fin_alpha: tuple[float, ...] = ()
    fin_cl: tuple[float, ...] = ()
    deflection: str = "ctrl"
    body_x_nose: float = 0.38
    body_length: float = 0.74
    body_width: float = 0.056
    body_nstrips: int = 16
    body_cla: float = 2.0
    body_cdc: float = 1.2
    body_cd0: float = 0.35
    body_axial_area: float = 0.00246
    drag_mode: str = "axial"

    def config_items(self) -> list[tuple[str, str]]:
        """(key, value) strings as they go into the MJCF <config> elements."""
        items = []
        for key, value in self.__dict__.items():
            if key in ("fin_alpha", "fin_cl"):
                if not value:
                    continue
                text = " ".join(repr(float(v)) for v in value)
            elif isinstance(value, str):
                text = value
            elif isinstance(value, int):
                text = str(value)
            else:
                text = repr(float(value))
            items.append((key, text))
        return items


# a lift table that reaches C_L = 0 at alpha = pi (no discontinuity for reversed flow);
# its first slope equals fin_cla = 3.6
TABLE_ALPHA = (0.1, 0.25, 0.5, 1.2, math.pi / 2, 2.5, math.pi)
TABLE_CL = (0.36, 0.85, 1.05, 0.9, 0.6, -0.4, 0.0)


def lift_coefficient(cfg: AeroConfig, alpha: float) -> float:
    """C_L(alpha): linear without a table, else the odd piecewise-linear table curve."""
    if not cfg.fin_alpha:
        return cfg.fin_cla * alpha
    a = abs(alpha)
    points_a = [0.0, *cfg.fin_alpha]
    points_cl = [0.0, *cfg.fin_cl]
    if a >= points_a[-1]:
        cl = points_cl[-1]
    else:
        cl = None
        for k in range(1, len(points_a)):
            if a < points_a[k]:
                t = (a - points_a[k - 1]) / (points_a[k] - points_a[k - 1])
                cl = points_cl[k - 1] + t * (points_cl[k] - points_cl[k - 1])
                break
    return -cl if alpha < 0 else cl


def air_velocity(p, wind_b, v0_b, omega_b) -> np.ndarray:
    return np.asarray(wind_b) - (np.asarray(v0_b) + np.cross(omega_b, p))


def fin_geometry(cfg: AeroConfig, i: int) -> tuple[np.ndarray, np.ndarray]:
    """(centre of pressure, mount rotation R_i = Rx(g_i)) of fin i = 1..4, body frame."""
    g = (i - 1) * math.pi / 2
    mount = rot_x(g)
    cp = np.array([cfg.fin_x, cfg.fin_r * math.cos(g), cfg.fin_r * math.sin(g)])
    return cp, mount


def fin_alpha(cfg, i, delta, wind_b, v0_b, omega_b) -> float:
    """Angle of attack of fin i (used by tests to stay off the +-pi branch cut)."""
    cp, mount = fin_geometry(cfg, i)
    frame = mount @ rot_y(delta)
    uf = frame.T @ air_velocity(cp, wind_b, v0_b, omega_b)
    return math.atan2(-uf[2], -uf[0])


def surface_forces(cfg: AeroConfig, deltas, wind_b, v0_b, omega_b, state):
    """List of (point, force) pairs, body frame, one per fin and per body strip."""
    fin_lift_scale, body_lift_scale, drag_scale = state[3], state[4], state[5]
    out = []

    # fins
    for i in range(1, 5):
        cp, mount = fin_geometry(cfg, i)
        frame = mount @ rot_y(deltas[i - 1])  # fin frame -> body frame
        u = air_velocity(cp, wind_b, v0_b, omega_b)
        uf = frame.T @ u
        s = math.hypot(uf[0], uf[2])
        if s < 1e-12:
            out.append((cp, np.zeros(3)))
            continue
        alpha = math.atan2(-uf[2], -uf[0])
        q = 0.5 * cfg.rho * s * s
        cl = lift_coefficient(cfg, alpha)
        lift = fin_lift_scale * q * cfg.fin_area * cl
        cd = cfg.fin_cd0 + cfg.fin_k * cl * cl
        if len(cfg.fin_alpha):  # with a stall table: at least the flat plate's 2 sin^2(alpha)
            cd = max(cd, 2.0 * math.sin(alpha) ** 2)
        drag = drag_scale * q * cfg.fin_area * cd
        lift_dir = np.array([-uf[2], 0.0, uf[0]]) / s
        drag_dir = np.array([uf[0], 0.0, uf[2]]) / s
        force_fin = lift * lift_dir + drag * drag_dir
        out.append((cp, frame @ force_fin))

    # body strips
    n = cfg.body_nstrips
    dx = cfg.body_length / n
    area = cfg.body_width * dx
    for j in range(n):
        p = np.array([cfg.body_x_nose - (j + 0.5) * dx, 0.0, 0.0])
        u = air_velocity(p, wind_b, v0_b, omega_b)
        u_perp = np.array([0.0, u[1], u[2]])
        lift = body_lift_scale * 0.5 * cfg.rho * area * cfg.body_cla * (-u[0]) * u_perp
        cross = drag_scale * 0.5 * cfg.rho * area * cfg.body_cdc * np.linalg.norm(u_perp) * u_perp
        share = drag_scale * (dx / cfg.body_length) * 0.5 * cfg.rho * cfg.body_axial_area
        share *= cfg.body_cd0
        if cfg.drag_mode == "axial":
            axial = share * np.array([u[0] * abs(u[0]), 0.0, 0.0])
        elif cfg.drag_mode == "flow":
            axial = share * np.linalg.norm(u) * u
        else:
            raise ValueError(cfg.drag_mode)
        out.append((p, lift + cross + axial))
    return out


def body_wrench(cfg: AeroConfig, R, omega_b, v0_b, wind_world, deltas, state):
    """Total (force, moment about the body origin, scale), body frame.

    scale = sum of |F| (1 + |p|) over the surfaces: the magnitude of the summed terms, against
    which floating-point differences between implementations are measured.
    """
    R = np.asarray(R, dtype=float).reshape(3, 3)
    wind_b = R.T @ np.asarray(wind_world, dtype=float)
    force = np.zeros(3)
    moment = np.zeros(3)
    scale = 0.0
    for p, f in surface_forces(cfg, deltas, wind_b, v0_b, omega_b, state):
        force += f
        moment += np.cross(p, f)
        scale += np.linalg.norm(f) * (1.0 + np.linalg.norm(p))
    return force, moment, scale


def gimbal_rotation(yaw: float, pitch: float, roll: float) -> np.ndarray:
    """Rocket body -> world for the test rig: tunnel Rx(pi), then hinges z, y, x in order."""
    return rot_x(math.pi) @ rot_z(yaw) @ rot_y(pitch) @ rot_x(roll)


def gimbal_omega(yaw, pitch, roll, yaw_dot, pitch_dot, roll_dot) -> np.ndarray:
    """Body-frame angular velocity of the yaw(z)-pitch(y)-roll(x) hinge chain."""
    ez, ey, ex = np.eye(3)[2], np.eye(3)[1], np.eye(3)[0]
    return (
        rot_x(roll).T @ rot_y(pitch).T @ (ez * yaw_dot)
        + rot_x(roll).T @ (ey * pitch_dot)
        + ex * roll_dot
    )
