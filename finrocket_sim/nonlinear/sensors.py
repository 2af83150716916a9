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

import math

import mujoco
import numpy as np

# Quaternions (w, x, y, z) and vectors are tuples of components: Python floats for one
# state (a simulator's read-out: ~20x faster than operations on (1,) arrays), (n,) arrays
# for a batch's. Only +, -, *, / and square roots (exactly rounded either way) act on
# them, and sines and cosines come from `math` element by element in both cases, so one
# state gives the same bits alone as in a batch.

def _qmul(a: tuple, b: tuple) -> tuple:
    """Hamilton product a b."""
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return (w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2)


def _unit(q: tuple) -> tuple:
    n2 = q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]
    n = math.sqrt(n2) if isinstance(n2, float) else np.sqrt(n2)
    return tuple(c / n for c in q)


def _cos_sin(x):
    """(cos x, sin x) from `math`, of a float or element by element of an array."""
    if isinstance(x, float):
        return math.cos(x), math.sin(x)
    return (np.fromiter(map(math.cos, x), float, x.size),
            np.fromiter(map(math.sin, x), float, x.size))


def _cross(a: tuple, b: tuple) -> tuple:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _rotate(q: tuple, v: tuple, *, inverse: bool = False) -> tuple:
    """v turned by the unit quaternion q (q v q*), or by its inverse."""
    u = (-q[1], -q[2], -q[3]) if inverse else q[1:]
    t = tuple(2.0 * c for c in _cross(u, v))
    ut = _cross(u, t)
    return tuple(v[k] + q[0] * t[k] + ut[k] for k in range(3))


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
            self._links.append((tuple(map(float, m.body_quat[b])), None, 0, 0, 0.0))
            for j in range(m.body_jntadr[b], m.body_jntadr[b] + m.body_jntnum[b]):
                if int(m.jnt_type[j]) != int(mujoco.mjtJoint.mjJNT_HINGE):
                    raise ValueError(f"joint {m.joint(j).name!r} is not a hinge")
                self._links.append((None, tuple(map(float, m.jnt_axis[j])), int(m.jnt_qposadr[j]),
                                    int(m.jnt_dofadr[j]), float(m.qpos0[m.jnt_qposadr[j]])))
        self._site_quat = tuple(map(float, m.site_quat[site.id]))
        self._tunnel_quat = tuple(map(float, m.body_quat[tunnel]))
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
        if n == 1:
            pos, vel = qpos[0].tolist(), qvel[0].tolist()
            q, omega = self._chain(lambda a: pos[a], lambda a: vel[a])
        else:
            q, omega = self._chain(lambda a: qpos[:, a], lambda a: qvel[:, a])
        site = _unit(_qmul(q, self._site_quat))
        rates = _rotate(q, omega, inverse=True)
        gyro = _rotate(site, omega, inverse=True)
        out = np.zeros((n, self.nsensordata))
        if n == 1:
            c = self._cutoff
            if c > 0:
                gyro = [min(max(g, -c), c) for g in gyro]
            out[0, self.gyro] = gyro
            out[0, self.quat] = site
            return out, np.array([rates])
        out[:, self.gyro] = np.column_stack(gyro)
        if self._cutoff > 0:
            np.clip(out[:, self.gyro], -self._cutoff, self._cutoff, out=out[:, self.gyro])
        out[:, self.quat] = np.column_stack(np.broadcast_arrays(*site))
        return out, np.column_stack(rates)

    def _chain(self, angle_at, rate_at) -> tuple[tuple, tuple]:
        """The last link's orientation (quaternion components) and the angular velocity in
        the world [rad/s], from each hinge's angle and rate (by qpos and dof address)."""
        q = self._tunnel_quat
        omega = (0.0, 0.0, 0.0)
        for body_quat, axis, qadr, dadr, qpos0 in self._links:
            if axis is None:
                q = _qmul(q, body_quat)
                continue
            cos, sin = _cos_sin(0.5 * (angle_at(qadr) - qpos0))
            q = _unit(_qmul(q, (cos, sin * axis[0], sin * axis[1], sin * axis[2])))
            world = _rotate(q, axis)  # the hinge axis in the world
            rate = rate_at(dadr)
            omega = (omega[0] + world[0] * rate, omega[1] + world[1] * rate,
                     omega[2] + world[2] * rate)
        return q, omega
