"""The rig's read-outs and the engine state they come from, shared by every use of the rig
(`finrocket_sim.nonlinear.batch.RigBatch`).

Names keep the three kinds of rate apart: ``euler_rates`` are the gimbal joint rates
(phidot, thetadot, psidot), ``body_rates`` the angular velocity in body axes (p, q, r),
``imu_gyro`` what the IMU reports (body rates, saturated per axis and noisy in ``rig``).

Read-outs describe the instant they are read at. After `mj_step` MuJoCo's derived fields
(sensors, body velocities) are those of the start of the last step, one step late; so the
IMU's sensor values and the body rates are computed from the current state by the
gimbal's kinematics (`finrocket_sim.nonlinear.sensors`, equal to MuJoCo's sensors at that
state to round-off), which leaves the state, and so the next step, untouched.
"""

from __future__ import annotations

import mujoco
import numpy as np

from finrocket_sim.core.errors import SimulationDiverged  # noqa: F401  (raised here)
from finrocket_sim.core.linalg import rows_times
from finrocket_sim.nonlinear.layout import RigLayout

#: the engine state a recorded step holds (time, qpos, qvel, act, plugin state, ...)
STATE_SPEC = mujoco.mjtState.mjSTATE_FULLPHYSICS


def state_fields(model: mujoco.MjModel, states: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(qpos (n, nq), qvel (n, nv)) views of engine states (n, `STATE_SPEC` size): the
    state vector holds its components in the order of their mjtState bits."""
    q0 = mujoco.mj_stateSize(model, mujoco.mjtState.mjSTATE_TIME)
    v0 = q0 + model.nq
    return states[:, q0:v0], states[:, v0:v0 + model.nv]


def quat_to_euler_zyx(q: np.ndarray) -> np.ndarray:
    """(phi, theta, psi) [rad] of a unit quaternion (w, x, y, z), R = Rz(psi) Ry(theta) Rx(phi)."""
    w, x, y, z = q
    phi = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    theta = np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0))
    psi = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return np.array([phi, theta, psi])


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product a (4,) times b (4, n): the (4, n) quaternions (w, x, y, z), in the
    operation order of `mujoco.mju_mulQuat` (so the same bits)."""
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.array([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
                     w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
                     w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2])


def imu_readings(gyro: np.ndarray, quat: np.ndarray, tunnel_inv: np.ndarray,
                 noise: np.ndarray | None = None, *, gyro_noise=0.0, attitude_noise=0.0,
                 gyro_range=np.inf, bias=0.0) -> tuple[np.ndarray, np.ndarray]:
    """What the IMU reports from its sensors' values: (n, 3) gyro [rad/s] and attitude
    (phi, theta, psi) [rad] from (n, 3) `imu_gyro` and (n, 4) `imu_quat` sensor values.

    The attitude is relative to the tunnel (tunnel_inv: the inverse of its quaternion).
    With noise ((n, 2, 3) standard normal draws: gyro, then attitude; ``rig``) the gyro
    gets its bias [rad/s] and gyro_noise times the first draws and saturates at
    gyro_range, the attitude attitude_noise times the second, and roll is wrapped to
    +-pi. The figures are scalars or (n, 1), one per row (a batch's runs).
    """
    att = quat_to_euler_zyx(quat_mul(tunnel_inv, quat.T)).T
    gyro = gyro.copy()
    if noise is not None:
        gyro = np.clip(gyro + bias + gyro_noise * noise[:, 0], -gyro_range, gyro_range)
        att = att + attitude_noise * noise[:, 1]
        att[:, 0] = (att[:, 0] + np.pi) % (2 * np.pi) - np.pi  # noise must not leave +-pi
    return gyro, att


def world_air(layout: RigLayout, air_tunnel: np.ndarray) -> np.ndarray:
    """Air velocities (..., 3) in the tunnel's axes [m/s] turned into the world frame (the
    same bits for one row or many)."""
    return rows_times(air_tunnel, layout.tunnel_to_world())
