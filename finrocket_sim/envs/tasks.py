"""The rig's tasks on dm_control's control loop: pitch_track, attitude_hold, roll_rate_track.

Each task reads its numbers from ``finrocket_sim/envs/<name>.yaml`` (`config.TaskFile`),
draws everything random (initial state, references, rig variant, wind, IMU noise) from
its ``random`` state, observes the rig as its IMU and servos report it, and rewards each
control step with a value in [0, 1] built from ``dm_control.utils.rewards.tolerance``
against the true state. docs/env.md lists the observations, actions and rewards.

Actions. ``action="fins"``: the four fin commands (delta1..delta4) [rad], bounded by the
servo's deflection range. ``action="channels"``: the paper's channel commands
(U_theta, U_psi, U_phi) [rad], each bounded by the deflection range, mixed into fin
commands by `finrocket_sim.control.mixing.mix` (the channel patterns of
`finrocket_sim.core.names.CHANNELS`); mixed commands beyond the range are clipped.
Out-of-bounds actions are clipped to the bounds and counted
(observation ``action_clipped``, `RigTask.episode_clips`), or with
``out_of_bounds="raise"`` refused; a non-finite action or a wrong shape is always refused
(`ActionError`).
"""

from __future__ import annotations

import collections
import math

import mujoco
import numpy as np
from dm_control.suite import base
from dm_env import specs

from finrocket_sim.control import mixing
from finrocket_sim.envs.config import Range, TaskFile
from finrocket_sim.envs.physics import RigPhysics
from finrocket_sim.envs.randomise import RigVariant, draw_variant, nominal_variant

__all__ = ["ACTIONS", "OUT_OF_BOUNDS", "ActionError", "AttitudeHold", "PitchTrack", "RigTask",
           "RollRateTrack"]

ACTIONS = ("fins", "channels")
OUT_OF_BOUNDS = ("clip", "raise")
_F64 = np.float64


#: dm_control's Gaussian sigmoid at value_at_margin 0.1 (``rewards._sigmoids``)
_GAUSSIAN_SCALE = math.sqrt(-2.0 * math.log(0.1))


def _gaussian(x: float) -> float:
    """``rewards.tolerance``'s Gaussian of the distance x beyond the bounds, in margins:
    1 at 0, 0.1 at 1."""
    return math.exp(-0.5 * (x * _GAUSSIAN_SCALE) ** 2)


class ActionError(ValueError):
    """An action the environment refuses (non-finite, wrong shape, out of bounds if asked)."""


_AXES6 = np.array([0, 3, 6, 2, 5, 8])  # the first and last columns of a row-major 3x3


def _axes6(quat: np.ndarray) -> np.ndarray:
    """(6,) body x axis then body z axis in tunnel axes, of a quaternion (w, x, y, z)."""
    rot = np.empty(9)
    mujoco.mju_quat2Mat(rot, quat)
    return rot[_AXES6]


def _euler_quat(phi: float, theta: float, psi: float) -> np.ndarray:
    """Quaternion of R = Rz(psi) Ry(theta) Rx(phi) (the gimbal's 3-2-1 order)."""
    q = np.zeros(4)
    mujoco.mju_euler2Quat(q, np.array([psi, theta, phi]), "zyx")  # intrinsic: Rz Ry Rx
    return q


class RigTask(base.Task):
    """What the three tasks share: episodes, actions, observations, randomisation.

    Subclasses give `REFERENCE_KEYS` and `REWARD_KEYS` (task file key -> unit kind),
    `_references(n)` (the reference of each control step) and `get_reward`.
    """

    REFERENCE_KEYS: dict[str, str] = {}
    REWARD_KEYS: dict[str, str] = {"control_weight": "scale"}
    REFERENCE_SHAPE: tuple[int, ...] = (1,)
    #: (tolerance key, margin key) of each tracking term of the reward
    TRACKING_TERMS: tuple[tuple[str, str], ...] = (("tolerance", "margin"),)

    def __init__(self, spec: TaskFile, *, episode_steps: int, control_timestep: float,
                 action: str = "fins", out_of_bounds: str = "clip", randomise: bool = True,
                 random=None):
        super().__init__(random=random)
        self.spec = spec
        self.episode_steps = episode_steps
        self.control_timestep = control_timestep
        self.action = action
        self.out_of_bounds = out_of_bounds
        self.randomise = randomise
        self.variant: RigVariant | None = None
        self.episode_clips = 0
        #: fixed reward numbers (SI), read once: the reward runs every control step
        self._rw = {k: r.low for k, r in spec.reward.items()}
        self._terms = [(self._rw[tol], self._rw[margin]) for tol, margin in self.TRACKING_TERMS]
        # |action| of the last step (before_step), for small_control
        self._x_action = np.zeros(self._action_size())
        self._lim = 1.0  # the deflection range, set per episode

    # --- episode -----------------------------------------------------------------------
    def initialize_episode(self, physics: RigPhysics) -> None:
        init = self.spec.initial
        euler = [init[k].draw(self.random) for k in ("roll", "pitch", "yaw")]
        rates = [init[k].draw(self.random) for k in ("roll_rate", "pitch_rate", "yaw_rate")]
        physics.set_initial_state(euler=euler, euler_rates=rates)
        duration = self.episode_steps * self.control_timestep
        if self.randomise:
            self.variant = draw_variant(self.spec.randomise, physics.params, physics.config,
                                        duration, self.random)
        else:
            self.variant = nominal_variant(physics.params, physics.config)
        self.variant.apply(physics)
        times = np.arange(self.episode_steps + 1) * self.control_timestep
        wind_rng = np.random.default_rng(self.random.randint(2**32))
        self._air = self.variant.wind.air_velocity(times, wind_rng)
        physics.set_air_velocity(self._air[0])
        self._wind_varies = self.variant.wind.varies  # still air: set once, not per step
        self._refs = np.asarray(self._references(self.episode_steps + 1), dtype=_F64)
        self._k = 0
        self._target = self._refs[0]
        self._prev_action = np.zeros(self._action_size(), dtype=_F64)
        self._x_action[:] = 0.0
        self._clipped = 0.0
        self.episode_clips = 0
        self._gyro_range = physics.params.imu.gyro_range if physics.config == "rig" else None
        self._lim = physics.deflection_range  # read once: before_step and the reward use it
        self._noisy = self.variant.attitude_noise > 0 or self.variant.gyro_noise > 0
        super().initialize_episode(physics)

    def _references(self, n: int) -> np.ndarray:
        raise NotImplementedError

    def _held_steps(self, n: int, hold: Range, value: Range) -> np.ndarray:
        """(n,) piecewise-constant references: each value held for a drawn time."""
        out = np.empty(n)
        k = 0
        while k < n:
            steps = max(1, round(hold.draw(self.random) / self.control_timestep))
            out[k:k + steps] = value.draw(self.random)
            k += steps
        return out

    # --- actions -----------------------------------------------------------------------
    def _action_size(self) -> int:
        return 4 if self.action == "fins" else 3

    def action_spec(self, physics: RigPhysics) -> specs.BoundedArray:
        lim = physics.deflection_range
        n = self._action_size()
        names = ("delta1..delta4 [rad]" if self.action == "fins"
                 else "U_theta, U_psi, U_phi [rad]")
        return specs.BoundedArray((n,), _F64, -lim, lim, name=f"{self.action}: {names}")

    def before_step(self, action, physics: RigPhysics) -> None:
        a = np.array(action, dtype=_F64)  # a copy: the caller may reuse its array
        if a.shape != self._x_action.shape:
            raise ActionError(f"action has shape {a.shape}; the '{self.action}' action is "
                              f"{self._x_action.shape} [rad]")
        lim = self._lim
        mag = np.abs(a, out=self._x_action)
        clipped = 0
        if not mag.max() <= lim:  # the common in-bounds case skips the rest (NaN fails)
            if not np.isfinite(a).all():
                raise ActionError(f"action {a.tolist()} is not finite (NaN or inf); send "
                                  "finite fin commands in radians")
            if self.out_of_bounds == "raise":
                raise ActionError(f"action {a.tolist()} leaves the bounds +-{lim:.6g} rad; "
                                  "clip it or load the task with out_of_bounds='clip'")
            clipped = int(np.count_nonzero(mag > lim))
            np.clip(a, -lim, lim, out=a)
            np.abs(a, out=mag)
        fins = a
        if self.action == "channels":
            mixed = mixing.mix(a) + 0.0  # a zero fin command is +0, whatever zeros' signs
            fins = np.clip(mixed, -lim, lim)
            clipped += int(np.count_nonzero(fins != mixed))
        if self._wind_varies:
            physics.set_air_velocity(self._air[self._k])
        physics.command(fins)
        self._target = self._refs[self._k]
        self._k += 1
        self._prev_action = a
        self._clipped = float(clipped)
        self.episode_clips += clipped

    # --- observations ------------------------------------------------------------------
    def observation_spec(self, physics: RigPhysics) -> collections.OrderedDict:
        shapes = (("attitude", (6,)), ("body_rates", (3,)), ("fin_angles", (4,)),
                  ("reference", self.REFERENCE_SHAPE),
                  ("previous_action", (self._action_size(),)), ("action_clipped", (1,)))
        return collections.OrderedDict(
            (name, specs.Array(shape, _F64, name=name)) for name, shape in shapes)

    def get_observation(self, physics: RigPhysics) -> collections.OrderedDict:
        v = self.variant
        quat = physics.imu_quaternion()
        gyro = physics.imu_gyro()
        if self._noisy:
            noise = self.random.standard_normal(6)
            # the attitude noise is a small rotation of the true attitude, in body axes
            mujoco.mju_quatIntegrate(quat, v.attitude_noise * noise[:3], 1.0)
            gyro += v.gyro_noise * noise[3:]
        if self._gyro_range is not None:
            np.minimum(np.maximum(gyro, -self._gyro_range, out=gyro), self._gyro_range,
                       out=gyro)
        obs = collections.OrderedDict()
        obs["attitude"] = _axes6(quat)
        obs["body_rates"] = gyro
        obs["fin_angles"] = physics.fin_angles()
        obs["reference"] = self._observed_reference(self._k)
        obs["previous_action"] = self._prev_action  # a new array every step, never mutated
        obs["action_clipped"] = np.array([self._clipped])
        return obs

    def _observed_reference(self, k: int) -> np.ndarray:
        """The reference of control step k as observed (default: the value itself)."""
        return self._refs[k:k + 1].copy()

    # --- rewards -----------------------------------------------------------------------
    def _tolerances(self, *values: float) -> tuple[list[float], float]:
        """(tracking terms, small_control): ``rewards.tolerance``'s Gaussian, in closed form.

        values: one per `TRACKING_TERMS` entry; a term is 1 for |value| <= its tolerance
        and falls as a Gaussian to 0.1 at its margin beyond it, exactly what
        ``tolerance(value, bounds=(-tolerance, tolerance), margin=margin,
        value_at_margin=0.1)`` gives. small_control is the mean over the action of the
        same Gaussian of |action| / deflection range (1 at zero, 0.1 at the bound). The
        Gaussian is written out (`_gaussian`, dm_control's own formula) on plain floats:
        ``tolerance`` spends about 15 us of numpy dispatch on these few numbers, a
        quarter of the environment's cost per control step.
        """
        terms = [_gaussian(max(abs(value) - tol, 0.0) / margin)
                 for value, (tol, margin) in zip(values, self._terms, strict=True)]
        mags = self._x_action.tolist()
        inv = 1.0 / self._lim
        return terms, sum([_gaussian(m * inv) for m in mags]) / len(mags)

    def _with_control(self, tracking: float, small_control: float) -> float:
        """tracking * ((1 - w) + w * small_control), w = reward.control_weight."""
        w = self._rw["control_weight"]
        return tracking * ((1.0 - w) + w * small_control)


class PitchTrack(RigTask):
    """Follow random steps of the pitch reference theta_ref [rad].

    reward = tol(theta - theta_ref) * ((1 - w) + w * small_control), tol: 1 within
    +-reward.tolerance, a Gaussian falling to 0.1 at reward.margin beyond it.
    """

    REFERENCE_KEYS = {"pitch": "angle", "hold": "time"}
    REWARD_KEYS = {"tolerance": "angle", "margin": "angle", "control_weight": "scale"}

    def _references(self, n: int) -> np.ndarray:
        r = self.spec.reference
        return self._held_steps(n, r["hold"], r["pitch"])

    def get_reward(self, physics: RigPhysics) -> float:
        (track,), small = self._tolerances(physics.euler()[1] - self._target)
        return self._with_control(track, small)


class RollRateTrack(RigTask):
    """Follow random steps of the body roll-rate reference p_ref [rad/s] against the
    bearing friction.

    reward = tol(p - p_ref) * ((1 - w) + w * small_control), p the true body roll rate.
    """

    REFERENCE_KEYS = {"roll_rate": "rate", "hold": "time"}
    REWARD_KEYS = {"tolerance": "rate", "margin": "rate", "control_weight": "scale"}

    def _references(self, n: int) -> np.ndarray:
        r = self.spec.reference
        return self._held_steps(n, r["hold"], r["roll_rate"])

    def get_reward(self, physics: RigPhysics) -> float:
        (track,), small = self._tolerances(physics.body_rates()[0] - self._target)
        return self._with_control(track, small)


class AttitudeHold(RigTask):
    """Hold a target attitude from a random initial attitude and rates, through gusts.

    reward = tol_angle(angle to the target) * (1 + tol_rate(|body rates|)) / 2
    * ((1 - w) + w * small_control); the angle is the rotation angle between the true and
    the target attitude. The reference observation is the target as (body x, body z) in
    tunnel axes, the representation of the attitude observation.
    """

    REFERENCE_KEYS = {"roll": "angle", "pitch": "angle", "yaw": "angle"}
    REWARD_KEYS = {"angle_tolerance": "angle", "angle_margin": "angle",
                   "rate_tolerance": "rate", "rate_margin": "rate", "control_weight": "scale"}
    REFERENCE_SHAPE = (6,)
    TRACKING_TERMS = (("angle_tolerance", "angle_margin"), ("rate_tolerance", "rate_margin"))

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._rel, self._inv = np.zeros(4), np.zeros(4)

    def _references(self, n: int) -> np.ndarray:
        r = self.spec.reference
        q = _euler_quat(r["roll"].draw(self.random), r["pitch"].draw(self.random),
                        r["yaw"].draw(self.random))
        return np.tile(q, (n, 1))  # the target quaternion, held for the episode

    def _observed_reference(self, k: int) -> np.ndarray:
        return _axes6(self._refs[k])

    def get_reward(self, physics: RigPhysics) -> float:
        rel, inv = self._rel, self._inv  # buffers: the reward runs every control step
        mujoco.mju_negQuat(inv, self._target)
        mujoco.mju_mulQuat(rel, inv, physics.imu_quaternion())
        w, x, y, z = rel.tolist()
        angle = 2.0 * math.atan2(math.sqrt(x * x + y * y + z * z), abs(w))
        p, q, r = physics.body_rates().tolist()
        (hold, calm), small = self._tolerances(angle, math.sqrt(p * p + q * q + r * r))
        return self._with_control(hold * (1.0 + calm) / 2.0, small)
