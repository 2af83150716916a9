"""The paper's published rig observations as identification targets, and the physically
plausible range of every value the `paper` preset had to assume.

No time series of the paper is public: the targets are the scalars of its Sec. V-A/B
(`finrocket_sim.params.paper`), each with the tolerance it is read to (how precisely the
text states it). The hold-outs are published numbers the fit does not use: the peak and
RMS errors between the paper's linear model and its rig, which our linear model (it
reproduces the margins) turns into predictions about the rig's time series.
"""

from __future__ import annotations

from dataclasses import dataclass

from finrocket_sim.params import paper

__all__ = ["HOLDOUTS", "OBSERVATIONS", "PLAUSIBLE", "Observation", "Range"]


@dataclass(frozen=True)
class Observation:
    """One published observation: its value, unit, tolerance (one deviation) and wording."""

    name: str
    value: float
    unit: str
    tolerance: float
    text: str


#: the targets (tolerances: the last printed digit for the peaks, "about" for the rest)
OBSERVATIONS = (
    Observation("pitch_peak", paper.EXPERIMENT["pitch"]["y_p"], "deg", 0.25,
                "pitch peak 12.5 deg for U_theta = [8 0 -8 0] deg (Sec. V-B)"),
    Observation("yaw_peak", paper.EXPERIMENT["yaw"]["y_p"], "deg", 0.25,
                "yaw peak 9.8 deg for U_psi = [0 8 0 -8] deg (Sec. V-B)"),
    Observation("roll_breakaway", paper.ROLL_STICTION_AVG_DEFLECTION_DEG, "deg", 1.0,
                "roll did not start below about 15 deg average deflection (Sec. V-A)"),
    Observation("roll_peak_rate", paper.EXPERIMENT["roll"]["y_p"], "deg/s", 15.0,
                "peak roll rate 1483 deg/s for U_phi = -20 deg, 0-30 s (Sec. V-B)"),
    Observation("roll_half_turn", paper.ROLL_HALF_TURN_S, "s", 0.05,
                "the rig turned about 180 deg in 0.6 s (Sec. V-B)"),
)

#: published numbers kept out of the fit: (name, value, unit, wording)
HOLDOUTS = (
    ("pitch_e_p", paper.EXPERIMENT["pitch"]["e_p"], "deg",
     "peak |linear model - rig| of pitch, 4.9 deg"),
    ("pitch_e_m", paper.EXPERIMENT["pitch"]["e_m"], "deg",
     "RMS |linear model - rig| of pitch, 1.4 deg"),
    ("yaw_e_p", paper.EXPERIMENT["yaw"]["e_p"], "deg", "peak |linear model - rig| of yaw, 6.8 deg"),
    ("yaw_e_m", paper.EXPERIMENT["yaw"]["e_m"], "deg", "RMS |linear model - rig| of yaw, 1.8 deg"),
    ("roll_e_p", paper.EXPERIMENT["roll"]["e_p"], "deg/s",
     "peak |linear model - rig| of the roll rate, 1343.6 deg/s"),
    ("roll_angle_e_p_0_6", paper.ROLL_PEAK_ERROR_0_TO_0_6_S_DEG, "deg",
     "peak |linear model - rig| of the roll angle over 0-0.6 s, 37.7 deg"),
)


@dataclass(frozen=True)
class Range:
    """A plausible range (SI) of an assumed value, and why; ``role`` says how the
    consistency fit uses it: ``free`` (fitted), ``vary`` (its effect is measured),
    ``absorbed`` (re-solved quantities cancel it), ``fixed`` (no effect on the targets)."""

    low: float | None
    high: float | None
    role: str
    reason: str


#: every `source: assumed` value of the paper preset (SI units)
PLAUSIBLE = {
    "air.density": Range(1.14, 1.26, "absorbed",
                         "0-35 C, 95-103 kPa; the margins fix q S / J, so S and J are "
                         "re-solved with it and the channels do not change"),
    "fins.drag_cd0": Range(0.01, 0.05, "vary", "thin plate, laminar to turbulent at Re ~ 5e4"),
    "fins.induced_drag_k": Range(0.06, 0.25, "vary", "1/(pi e AR) for AR 1.5-4, e 0.7-0.95"),
    "fins.mass": Range(None, None, "absorbed",
                       "the part masses are re-solved to the J and CM the margins force"),
    "fins.stall_alpha": Range(None, None, "fixed",
                              "the targets stay below 20 deg of angle of attack"),
    "fins.stall_cl": Range(None, None, "fixed", "as fins.stall_alpha"),
    "body.width": Range(0.076, 0.084, "vary",
                        "the paper: width differs by up to 0.05 (read as 5 %) between planes"),
    "body.crossflow_cdc": Range(0.0, 1.2, "vary",
                                "0: the paper's body slope carries the cross flow (the default, "
                                "docs/fidelity.md); 1.2: Allen's sub-critical term on top"),
    "parts.servo_mass": Range(None, None, "absorbed", "as fins.mass"),
    "parts.servo_x": Range(None, None, "absorbed", "as fins.mass"),
    "parts.servo_r": Range(None, None, "absorbed", "as fins.mass"),
    "parts.race_radius": Range(None, None, "absorbed", "as fins.mass"),
    "parts.ballast_x": Range(None, None, "absorbed", "as fins.mass"),
    "gimbal.yaw_ring_mass": Range(0.25, 1.0, "vary",
                                  "aluminium or steel ring, 8-12 mm section, r 0.15-0.25 m"),
    "gimbal.yaw_ring_radius": Range(0.15, 0.25, "vary", "must clear the pitch ring"),
    "gimbal.pitch_ring_mass": Range(0.2, 0.8, "vary", "as the yaw ring, smaller"),
    "gimbal.pitch_ring_radius": Range(0.12, 0.2, "vary", "must clear the roll bearing (0.12 m)"),
    "gimbal.pitch_limit": Range(None, None, "fixed", "the peaks (12.5 deg) stay inside 30 deg"),
    "gimbal.yaw_limit": Range(None, None, "fixed", "as gimbal.pitch_limit"),
    "gimbal.roll.static": Range(0.02, 0.6, "free",
                                "an oversized (0.12 m) bearing: sealed ball bearing to bushing"),
    "gimbal.roll.coulomb": Range(0.01, 0.6, "free", "at most the static friction"),
    "gimbal.roll.stribeck_velocity": Range(0.5, 5.0, "vary", "greased ball bearings"),
    "gimbal.roll.damping": Range(0.0, 2e-3, "vary",
                                 "grease shear: at 26 rad/s at most 0.05 N m"),
    "gimbal.pitch.static": Range(0.0, 0.133, "free",
                                 "tied to 4/3 of the sliding friction; below the roll "
                                 "bearing's 0.24 N m (the paper: roll has the most friction)"),
    "gimbal.pitch.coulomb": Range(0.0, 0.1, "free",
                                  "mu F r with the ~55 N of rocket and rings on a 5-10 mm "
                                  "journal: 5e-4 (ball bearing, mu 0.002) to 0.1 N m (plain "
                                  "bushing, mu 0.2)"),
    "gimbal.pitch.stribeck_velocity": Range(0.1, 2.0, "vary", "typical"),
    "gimbal.pitch.damping": Range(0.0, 1e-2, "vary", "grease shear of a small bearing"),
    "gimbal.yaw.static": Range(0.0, 0.133, "free", "as the pitch bearing"),
    "gimbal.yaw.coulomb": Range(0.0, 0.1, "free",
                                "as the pitch bearing; the yaw axis is vertical, so its bearing "
                                "carries the weight as a thrust load"),
    "gimbal.yaw.stribeck_velocity": Range(0.1, 2.0, "vary", "typical"),
    "gimbal.yaw.damping": Range(0.0, 1e-2, "vary", "grease shear of a small bearing"),
    "servo.kp": Range(0.3, 1.2, "vary", "hobby servos, 6-16 Hz on their armature"),
    "servo.kv": Range(0.006, 0.024, "vary", "0.35-1.4 of critical damping"),
    "servo.deflection_range": Range(None, None, "fixed", "the inputs stay inside 35 deg"),
    "servo.rate_limit": Range(None, None, "fixed",
                              "300-900 deg/s slews 8-20 deg in 9-67 ms, against a 1.1 s pitch "
                              "peak; the batch applies it from the base preset only"),
    "servo.armature": Range(6e-5, 2.4e-4, "vary", "rotor inertia through a 200-300:1 gearbox"),
    "imu.gyro_noise": Range(None, None, "fixed", "noise does not move the peaks"),
    "imu.attitude_noise": Range(None, None, "fixed", "as imu.gyro_noise"),
    "simulation.timestep": Range(None, None, "fixed", "a numerical setting"),
}
