"""The rig as a dm_control `Physics`: the rig's own MjModel and MjData, not a copy.

`RigPhysics.from_rig` wraps the ``MjData`` of a live rig (`RigBatch` of one simulation
with ``live=True``; dm_control's ``wrapper.MjData`` accepts a native ``mujoco.MjData``),
so named indexing, ``render`` and ``get_state`` see the very arrays the rig steps, with
the aerodynamics and Stribeck plugins loaded as the rig loaded them. ``step`` is the rig's
``advance`` (servo slew limiter in ``rig``, then ``mj_step``): an environment step and a
run's step are the same code of the one rig.

Read-outs are named (gimbal angles, body rates, fin angles, the IMU), never raw indices.
With dm_control's default ``legacy_step`` the position and velocity stages are recomputed
after the last substep (``mj_step1``: no state changes), so the sensors describe the new
state rather than the start of the last substep.
"""

from __future__ import annotations

from collections.abc import Callable

import mujoco
import numpy as np
from dm_control import mujoco as dm_mujoco
from dm_control.mujoco import wrapper
from dm_control.rl import control

from finrocket_sim.core.names import GIMBAL_JOINTS
from finrocket_sim.nonlinear.batch import RigBatch
from finrocket_sim.nonlinear.readouts import SimulationDiverged
from finrocket_sim.params.schema import Params

__all__ = ["RigPhysics", "min_friction_scale"]


def _reader(array: np.ndarray, idx) -> Callable[[], np.ndarray]:
    """A function returning a fresh copy of array[idx].

    Where the indices are consecutive (either way) it is the ``copy`` of a view fixed
    once: the read-outs run every control step, and a view skips both the index array and
    the binding's attribute lookup. (MjData's arrays never move, so the view stays valid.)
    """
    idx = np.asarray(idx)
    step = int(idx[1] - idx[0]) if len(idx) > 1 else 1
    if abs(step) == 1 and np.all(np.diff(idx) == step):
        stop = int(idx[-1]) + step
        return array[int(idx[0]):None if stop < 0 else stop:step].copy
    return lambda: array[idx]  # an index array: the indexing copies


def min_friction_scale(params: Params) -> float:
    """Smallest scale of the bearings' static friction that keeps sliding friction >= 0.

    The Stribeck plugin subtracts the fixed drop (static - coulomb) of the preset from the
    joint's ``frictionloss``; scaling ``frictionloss`` by s leaves a sliding level of
    s static - (static - coulomb), which must not turn negative (a bearing that pushes).
    """
    g = params.gimbal
    worst = 0.0
    for axis in GIMBAL_JOINTS:
        b = getattr(g, axis)
        if b.static > 0:
            worst = max(worst, 1.0 - b.coulomb / b.static)
    return worst


class RigPhysics(dm_mujoco.Physics):
    """dm_control physics over a live rig (configurations ``ideal`` and ``rig``).

    Build it with `from_rig` (or `build`); the plain constructors of
    ``dm_control.mujoco.Physics`` give a physics without the rig's stepping.
    """

    @classmethod
    def build(cls, params: Params, config: str = "rig", *, scene: bool = True) -> RigPhysics:
        """The physics of a preset in a configuration; scene: with the tunnel's cameras."""
        return cls.from_rig(RigBatch(params, config, live=True, scene=scene))

    @classmethod
    def from_rig(cls, rig: RigBatch) -> RigPhysics:
        """Wrap a live rig's MjData (shared, not copied)."""
        if rig.data is None:
            raise ValueError("a dm_control physics wraps a live rig: RigBatch(..., live=True)")
        physics = cls(wrapper.MjData(rig.data))
        physics._bind(rig)
        return physics

    def _bind(self, sim: RigBatch) -> None:
        m = sim.model
        self._sim = sim
        lay = sim.layout
        self._hinge_qpos, self._hinge_dof, self._act = lay.hinge_qpos, lay.hinge_dof, lay.actuators
        gyro, quat = m.sensor("imu_gyro"), m.sensor("imu_quat")
        self._gyro = slice(int(gyro.adr[0]), int(gyro.adr[0]) + 3)
        self._quat = slice(int(quat.adr[0]), int(quat.adr[0]) + 4)
        d = sim.data
        # the read-outs of every control step (see _reader)
        self._read_euler = _reader(d.qpos, self._hinge_qpos)
        self._read_rates = _reader(d.qvel, self._hinge_dof)
        self._read_fins = (
            _reader(d.qpos, lay.fin_qpos) if lay.fin_qpos is not None
            else _reader(d.ctrl, self._act))  # ideal: the fin angle is the command
        self._read_gyro = _reader(d.sensordata, range(self._gyro.start, self._gyro.stop))
        self._imu_quat = d.sensordata[self._quat]  # a view
        self._tunnel_inv = lay.tunnel_inv
        self._tunnel_rot = lay.tunnel_to_world()
        # nominal values of the model fields a domain randomisation scales (see set_*)
        self._friction0 = m.dof_frictionloss[self._hinge_dof].copy()
        self._damping0 = m.dof_damping[self._hinge_dof].copy()
        self._gain0 = m.actuator_gainprm[self._act, 0].copy()
        self._bias0 = m.actuator_biasprm[self._act, 1:3].copy()

    # --- what it is ----------------------------------------------------------------------
    @property
    def rig(self) -> RigBatch:
        """The live rig whose model and data this physics wraps."""
        return self._sim

    @property
    def params(self) -> Params:
        return self._sim.params

    @property
    def config(self) -> str:
        return self._sim.config

    @property
    def deflection_range(self) -> float:
        """Servo deflection limit (symmetric) [rad]."""
        return self._sim.params.servo.deflection_range

    # --- dm_control's Physics interface ---------------------------------------------------
    def reset(self, keyframe_id=None):
        """Back to the ``trim`` keyframe: zero angles and rates, fins neutral, wind nominal."""
        del keyframe_id  # the rig has one keyframe, and the rig's reset uses it
        self._sim.reset()

    def step(self, nstep: int = 1) -> None:
        """nstep physics steps holding the fin command (the rig's own advance)."""
        # no check_invalid_state block: the rig's own check after its steps refuses
        # every MuJoCo warning and a non-finite state, a superset of dm_control's check
        try:
            self._sim.advance(nstep)
        except SimulationDiverged as exc:  # dm_control's name for the same event
            raise control.PhysicsError(str(exc)) from exc
        if self.legacy_step:
            self._sim.refresh_derived()

    def set_control(self, control_):
        """The four fin commands [rad] (see `command`)."""
        self.command(control_)

    def copy(self, share_model=False):
        raise NotImplementedError(
            "RigPhysics shares its data with a live rig and cannot be copied; build "
            "another with RigPhysics.build(params, config), or use get_state/set_state")

    # --- inputs --------------------------------------------------------------------------
    def command(self, fins) -> None:
        """Hold the fin commands (4,) [rad]; ``rig`` clips them to the deflection range."""
        self._sim.command(fins)

    def set_initial_state(self, *, euler=(0.0, 0.0, 0.0), euler_rates=(0.0, 0.0, 0.0),
                          fins=(0.0, 0.0, 0.0, 0.0)) -> None:
        """Gimbal angles (phi, theta, psi) [rad], their rates [rad/s], fin angles [rad].

        Resets the rig (and so the wind and the aerodynamic scales): set those after.
        """
        self._sim.reset(euler=euler, euler_rates=euler_rates, fins=fins)

    def set_air_velocity(self, air_tunnel) -> None:
        """Air velocity (3,) in tunnel axes (x upstream, y right, z down) [m/s]."""
        self._sim.set_air(np.asarray(air_tunnel, dtype=float))

    def air_velocity(self) -> np.ndarray:
        """(3,) air velocity in tunnel axes [m/s]; (-V, 0, 0) in still tunnel air."""
        return self._tunnel_rot.T @ self._sim.wind()[0]

    def set_aero_scales(self, *, fin_lift: float = 1.0, body_lift: float = 1.0,
                        drag: float = 1.0) -> None:
        """Per-simulation scales of the aerodynamic coefficients (1 = preset)."""
        self._sim.set_scales(fin_lift=fin_lift, body_lift=body_lift, drag=drag)

    def set_bearing_friction(self, *, static_scale: float = 1.0,
                             damping_scale: float = 1.0) -> None:
        """Scale the gimbal bearings' static friction and viscous damping (model fields).

        The Stribeck drop stays the preset's (see `min_friction_scale`); ``ideal`` has no
        friction, so this changes nothing there.
        """
        m = self._sim.model
        m.dof_frictionloss[self._hinge_dof] = self._friction0 * static_scale
        m.dof_damping[self._hinge_dof] = self._damping0 * damping_scale

    def set_servo_bandwidth(self, scale: float = 1.0) -> None:
        """Scale the fin servos' natural frequency, damping ratio kept (model fields).

        kp -> scale^2 kp and kv -> scale kv. ``ideal`` has no servos (the fin angle is the
        command): nothing changes there.
        """
        if self.config != "rig":
            return
        m = self._sim.model
        kp = self._gain0 * scale**2
        m.actuator_gainprm[self._act, 0] = kp
        m.actuator_biasprm[self._act, 1] = -kp
        m.actuator_biasprm[self._act, 2] = self._bias0[:, 1] * scale

    # --- read-outs (SI units) ------------------------------------------------------------
    def euler(self) -> np.ndarray:
        """(3,) gimbal angles (phi, theta, psi) [rad], roll unwrapped."""
        return self._read_euler()

    def euler_rates(self) -> np.ndarray:
        """(3,) gimbal joint rates (phidot, thetadot, psidot) [rad/s]."""
        return self._read_rates()

    def body_rates(self) -> np.ndarray:
        """(3,) angular velocity in body axes (p, q, r) [rad/s]."""
        return self._sim.body_rates()[0]

    def fin_angles(self) -> np.ndarray:
        """(4,) actual fin deflections [rad] (the command itself in ``ideal``)."""
        return self._read_fins()

    def imu_gyro(self) -> np.ndarray:
        """(3,) the gyro sensor, body axes [rad/s], before noise (saturated in ``rig``)."""
        return self._read_gyro()

    def imu_quaternion(self) -> np.ndarray:
        """(4,) IMU attitude (w, x, y, z) relative to the tunnel axes, before noise."""
        q = np.empty(4)
        mujoco.mju_mulQuat(q, self._tunnel_inv, self._imu_quat)
        return q

    def body_axes(self) -> np.ndarray:
        """(3, 3) rotation tunnel <- body: columns are the body x, y, z axes in tunnel axes."""
        rot = np.zeros(9)
        mujoco.mju_quat2Mat(rot, self.imu_quaternion())
        return rot.reshape(3, 3)
