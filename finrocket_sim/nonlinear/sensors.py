"""The IMU's sensor values computed from the gimbal state, without an engine call.

The model's two sensors sit on the ``imu`` site of the rocket: ``imu_gyro`` (the site's
angular velocity in its own axes [rad/s], saturated at the sensor's cutoff) and
``imu_quat`` (the site's orientation in the world, w x y z). Both depend on the three
hinge angles and rates only, through the chain of bodies from the tunnel to the site
(outer ring, inner ring, rocket in ``rig``; one body with three hinges in ``ideal``):
each body turns by its fixed quaternion and then by its hinges, in the engine's order,
and the angular velocity is the sum of each hinge's axis (in the world) times its rate.

Why not MuJoCo's sensors: after `mj_step` they describe the start of the step, so a
read-out at the new state needs the position and velocity stages recomputed, which on a
batch is a second engine call per sample whose threads meet again. These closed forms
give the same values to round-off (tests/nonlinear/test_sensors.py holds them to
MuJoCo's own sensors in every Euler order), from the state the engine returned.
"""

from __future__ import annotations

import mujoco
import numpy as np


def _qmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product of (..., 4) quaternions (w, x, y, z), broadcast."""
    w1, x1, y1, z1 = np.moveaxis(a, -1, 0)
    w2, x2, y2, z2 = np.moveaxis(b, -1, 0)
    return np.stack([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
                     w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
                     w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2], axis=-1)


def _conj(q: np.ndarray) -> np.ndarray:
    """The inverse of (..., 4) unit quaternions."""
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def _rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """(..., 3) vectors v turned by unit quaternions q (..., 4): q v q*."""
    w, u = q[..., :1], q[..., 1:]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


class ImuSensors:
    """The ``imu_gyro`` and ``imu_quat`` sensor values of a rig model from hinge states.

    Args:
        model: a model built by `finrocket_sim.nonlinear.model.build_model` (any Euler
            order: the hinge axes are read from it).
    """

    def __init__(self, model: mujoco.MjModel):
        m = model
        site = m.site("imu")
        tunnel = m.body("tunnel").id
        if m.body_parentid[tunnel] != 0:
            raise ValueError("the tunnel must be a world body")
        chain = []  # bodies from the tunnel's child out to the imu site's body
        b = int(m.site_bodyid[site.id])
        while b != tunnel:
            if b == 0:
                raise ValueError("the imu site must hang from the tunnel")
            chain.append(b)
            b = int(m.body_parentid[b])
        # links in the engine's order: a body's fixed turn, then each of its hinges
        self._links = []
        for b in reversed(chain):
            self._links.append((m.body_quat[b].copy(), None, 0, 0, 0.0))
            for j in range(m.body_jntadr[b], m.body_jntadr[b] + m.body_jntnum[b]):
                if int(m.jnt_type[j]) != int(mujoco.mjtJoint.mjJNT_HINGE):
                    raise ValueError(f"joint {m.joint(j).name!r} is not a hinge")
                self._links.append((None, m.jnt_axis[j].copy(), int(m.jnt_qposadr[j]),
                                    int(m.jnt_dofadr[j]), float(m.qpos0[m.jnt_qposadr[j]])))
        self._site_quat = m.site_quat[site.id].copy()
        self._tunnel_quat = m.body_quat[tunnel].copy()
        gyro, quat = m.sensor("imu_gyro"), m.sensor("imu_quat")
        self.gyro = slice(int(gyro.adr[0]), int(gyro.adr[0]) + 3)
        self.quat = slice(int(quat.adr[0]), int(quat.adr[0]) + 4)
        self._cutoff = float(m.sensor_cutoff[gyro.id])
        self.nsensordata = int(m.nsensordata)

    def read(self, qpos: np.ndarray, qvel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Of n states ((n, nq) qpos, (n, nv) qvel): the (n, nsensordata) sensor values,
        laid out as ``MjData.sensordata``, and the (n, 3) angular velocity of the site's
        body in its own axes (p, q, r) [rad/s], not saturated."""
        qpos = np.atleast_2d(qpos)
        qvel = np.atleast_2d(qvel)
        n = qpos.shape[0]
        q = np.broadcast_to(self._tunnel_quat, (n, 4))
        omega = np.zeros((n, 3))  # angular velocity in the world [rad/s]
        for body_quat, axis, qadr, dadr, qpos0 in self._links:
            if axis is None:
                q = _qmul(q, body_quat)
                continue
            half = 0.5 * (qpos[:, qadr] - qpos0)
            hinge = np.column_stack([np.cos(half), np.sin(half)[:, None] * axis])
            q = _qmul(q, hinge)
            q = q / np.linalg.norm(q, axis=1, keepdims=True)  # as the engine keeps them unit
            omega += _rotate(q, np.broadcast_to(axis, (n, 3))) * qvel[:, dadr, None]
        body_rates = _rotate(_conj(q), omega)
        site = _qmul(q, self._site_quat)
        site = site / np.linalg.norm(site, axis=1, keepdims=True)
        gyro = _rotate(_conj(site), omega)
        if self._cutoff > 0:
            gyro = np.clip(gyro, -self._cutoff, self._cutoff)
        out = np.zeros((n, self.nsensordata))
        out[:, self.gyro] = gyro
        out[:, self.quat] = site
        return out, body_rates
