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

They are compiled (src/plugins/imu_kinematics.c, in the plugin library, called through
ctypes): a state at a time, so a state gives the same bits alone as in a batch, in about
9-12 us for one state and 17-19 us for 64 (the same closed forms in numpy: 18 us and
300 us; most of a one-state read is the call itself).
"""

from __future__ import annotations

import ctypes

import mujoco
import numpy as np

from finrocket_sim.nonlinear.plugins import plugin_library_path


def _library():
    """The compiled read-out (src/plugins/imu_kinematics.c, in the plugin library)."""
    global _LIB
    if _LIB is None:
        lib = ctypes.CDLL(plugin_library_path())
        f = lib.finrocket_imu_read
        f.restype = None
        f.argtypes = ([ctypes.c_int] + [ctypes.c_void_p] * 7
                      + [ctypes.c_double, ctypes.c_int, ctypes.c_int, ctypes.c_int]
                      + [ctypes.c_void_p] * 2 + [ctypes.c_int] * 3 + [ctypes.c_void_p] * 2)
        _LIB = f
    return _LIB


_LIB = None


def _address(a: np.ndarray) -> int:
    return a.__array_interface__["data"][0]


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
        # (fixed turn, hinge axis, qpos address, dof address, reference angle); a fixed
        # turn has addresses -1, a hinge the identity turn
        links = []
        for b in reversed(chain):
            links.append((m.body_quat[b], (0.0, 0.0, 0.0), -1, -1, 0.0))
            for j in range(m.body_jntadr[b], m.body_jntadr[b] + m.body_jntnum[b]):
                if int(m.jnt_type[j]) != int(mujoco.mjtJoint.mjJNT_HINGE):
                    raise ValueError(f"joint {m.joint(j).name!r} is not a hinge")
                qadr = m.jnt_qposadr[j]
                links.append(((1.0, 0.0, 0.0, 0.0), m.jnt_axis[j], qadr, m.jnt_dofadr[j],
                              m.qpos0[qadr]))
        quats, axes, qadrs, dadrs, qpos0s = zip(*links, strict=True)
        self._link_arrays = (np.array(quats, dtype=float), np.array(axes, dtype=float),
                             np.array(qadrs, dtype=np.intc), np.array(dadrs, dtype=np.intc),
                             np.array(qpos0s, dtype=float), np.array(m.body_quat[tunnel]),
                             np.array(m.site_quat[site.id]))
        self._bind()
        self.nq, self.nv = int(m.nq), int(m.nv)
        gyro, quat = m.sensor("imu_gyro"), m.sensor("imu_quat")
        self.gyro = slice(int(gyro.adr[0]), int(gyro.adr[0]) + 3)
        self.quat = slice(int(quat.adr[0]), int(quat.adr[0]) + 4)
        self._cutoff = float(m.sensor_cutoff[gyro.id])
        self.nsensordata = int(m.nsensordata)

    def _bind(self) -> None:
        """The read-out's arguments that do not change: the link arrays' addresses."""
        self._links = (len(self._link_arrays[2]), *map(_address, self._link_arrays))

    def __getstate__(self) -> dict:  # a copy's arrays have addresses of their own
        return {k: v for k, v in self.__dict__.items() if k != "_links"}

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._bind()

    def read(self, qpos: np.ndarray, qvel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Of n states ((n, nq) qpos, (n, nv) qvel): the (n, nsensordata) sensor values,
        laid out as ``MjData.sensordata``, and the (n, 3) angular velocity of the site's
        body in its own axes (p, q, r) [rad/s], not saturated."""
        qpos = np.ascontiguousarray(np.atleast_2d(qpos), dtype=float)
        qvel = np.ascontiguousarray(np.atleast_2d(qvel), dtype=float)
        n = qpos.shape[0]
        if qpos.shape != (n, self.nq) or qvel.shape != (n, self.nv):
            raise ValueError(f"qpos and qvel must be (n, {self.nq}) and (n, {self.nv}), got "
                             f"{qpos.shape} and {qvel.shape}")
        out = np.zeros((n, self.nsensordata))
        rates = np.empty((n, 3))
        _library()(*self._links, self._cutoff, n, self.nq, self.nv, _address(qpos),
                   _address(qvel), self.nsensordata, self.quat.start, self.gyro.start,
                   _address(out), _address(rates))
        return out, rates
