"""Domain randomisation: one rig variant per episode, drawn from the task's random state.

Where the engine keeps per-simulation state, the variant goes there (the aerodynamics
plugin's coefficient scales and wind in ``plugin_state``); otherwise into model fields
(bearing friction and damping, servo gains), which `RigPhysics` rewrites from their
nominal values every episode, so that no episode inherits another's rig. The IMU noise
is the task's own (it draws the noise from the same random state).

The wind over an episode is a `finrocket_sim.runs.scenario.Wind` (mean speed, 1-cosine
gusts, first-order turbulence), the same model the scenario files use.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from finrocket_sim.envs.config import Range, TaskFileError
from finrocket_sim.envs.physics import RigPhysics, min_friction_scale
from finrocket_sim.params.schema import Params
from finrocket_sim.runs.scenario import Gust, Turbulence, Wind

__all__ = ["RigVariant", "check_ranges", "draw_variant", "nominal_variant"]


@dataclass(frozen=True)
class RigVariant:
    """The rig of one episode (SI units; scales are 1 for the preset's value)."""

    fin_lift_scale: float
    body_lift_scale: float
    drag_scale: float
    friction_scale: float  # bearings' static friction (the Stribeck drop stays the preset's)
    damping_scale: float  # bearings' viscous damping
    servo_bandwidth_scale: float  # servo natural frequency (kp * s^2, kv * s)
    gyro_noise: float  # [rad/s] standard deviation per axis
    attitude_noise: float  # [rad] standard deviation of the rotation-vector noise per axis
    wind: Wind  # mean speed [m/s], gusts, turbulence

    def apply(self, physics: RigPhysics) -> None:
        """Write the variant into the physics (after its state was reset)."""
        physics.set_aero_scales(fin_lift=self.fin_lift_scale, body_lift=self.body_lift_scale,
                                drag=self.drag_scale)
        physics.set_bearing_friction(static_scale=self.friction_scale,
                                     damping_scale=self.damping_scale)
        physics.set_servo_bandwidth(self.servo_bandwidth_scale)

    def as_dict(self) -> dict:
        """The variant as plain numbers (for reports and tests)."""
        w = self.wind
        return {
            "fin_lift_scale": self.fin_lift_scale, "body_lift_scale": self.body_lift_scale,
            "drag_scale": self.drag_scale, "friction_scale": self.friction_scale,
            "damping_scale": self.damping_scale,
            "servo_bandwidth_scale": self.servo_bandwidth_scale,
            "gyro_noise_rad_s": self.gyro_noise, "attitude_noise_rad": self.attitude_noise,
            "air_speed_m_s": w.speed,
            "gusts": [{"start_s": g.start, "duration_s": g.duration, "peak_m_s": list(g.peak)}
                      for g in w.gusts],
            "turbulence_m_s": (None if w.turbulence is None
                               else float(w.turbulence.intensity[0])),
        }


def _imu_noise(params: Params, config: str, scale: float) -> tuple[float, float]:
    # the ideal configuration has a perfect IMU, as the simulator's
    if config != "rig":
        return 0.0, 0.0
    return params.imu.gyro_noise * scale, params.imu.attitude_noise * scale


def nominal_variant(params: Params, config: str) -> RigVariant:
    """The preset's rig, still tunnel air: what ``randomise=False`` gives every episode."""
    gyro, att = _imu_noise(params, config, 1.0)
    return RigVariant(1.0, 1.0, 1.0, 1.0, 1.0, 1.0, gyro, att, Wind(speed=params.air.speed))


def check_ranges(ranges: dict[str, Range], params: Params, config: str, source: str) -> None:
    """Refuse ranges that would build a non-physical rig (TaskFileError naming the key)."""
    low = ranges["friction_scale"].low
    need = min_friction_scale(params)
    if config == "rig" and low < need:
        raise TaskFileError(
            f"{source}: 'randomise.friction_scale' low {low:g} would make a bearing's "
            f"sliding friction negative (the preset's Stribeck drop needs >= {need:.4g}); "
            "raise the low end")
    if ranges["air_speed_scale"].low <= 0:
        raise TaskFileError(f"{source}: 'randomise.air_speed_scale' must be > 0")
    if ranges["gust_count"].high > 0 and ranges["gust_duration"].low <= 0:
        raise TaskFileError(f"{source}: 'randomise.gust_duration' must be > 0 when gusts "
                            "are drawn")
    if ranges["turbulence_intensity"].high > 0 and ranges["turbulence_length_scale"].low <= 0:
        raise TaskFileError(f"{source}: 'randomise.turbulence_length_scale' must be > 0 "
                            "when turbulence is drawn")


def draw_variant(ranges: dict[str, Range], params: Params, config: str, duration: float,
                 random: np.random.RandomState) -> RigVariant:
    """One variant; duration [s] of the episode places the gusts inside it."""
    r = {k: ranges[k].draw(random) for k in (
        "fin_lift_scale", "body_lift_scale", "drag_scale", "air_speed_scale",
        "friction_scale", "damping_scale", "servo_bandwidth_scale", "imu_noise_scale",
        "turbulence_intensity", "turbulence_length_scale")}
    gusts = []
    for _ in range(ranges["gust_count"].draw_int(random)):
        length = min(ranges["gust_duration"].draw(random), duration)
        start = float(random.uniform(0.0, duration - length))
        peak = ranges["gust_peak"].draw(random)
        direction = float(random.uniform(0.0, 2 * math.pi))  # across the flow (v, w)
        gusts.append(Gust(start=start, duration=length,
                          peak=(0.0, peak * math.cos(direction), peak * math.sin(direction))))
    turb = None
    if r["turbulence_intensity"] > 0:
        turb = Turbulence(intensity=(r["turbulence_intensity"],) * 3,
                          length_scale=r["turbulence_length_scale"])
    gyro, att = _imu_noise(params, config, r["imu_noise_scale"])
    wind = Wind(speed=params.air.speed * r["air_speed_scale"], gusts=tuple(gusts),
                turbulence=turb)
    return RigVariant(r["fin_lift_scale"], r["body_lift_scale"], r["drag_scale"],
                      r["friction_scale"], r["damping_scale"], r["servo_bandwidth_scale"],
                      gyro, att, wind)
