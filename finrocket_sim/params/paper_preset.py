"""Identify what the paper's text lacks from its published numbers, and write the preset.

The nomenclature (S, L_hb, L_wb, L_xm, m, J, air speed) is missing from the text. The
margins fix the channels whatever the geometry (docs/model.md, "What the published numbers
force"); this module solves for the values step by step:

1. pitch: a second-order channel K/(s^2 + 2 zeta wn s + wn^2) (inverted) with
   DC gain 10^(-GM/20) and PM 16.9 deg at 3.87 rad/s -> (wn, zeta, K);
2. roll: K_r/(s (s + p)) (inverted) with PM 2.21 deg at 4.63 rad/s -> (p, K_r);
3. the steady roll rate per unit input is K_r/p = v/L_y, so the air speed is
   v = L_y K_r / p (about 1200 deg/s at 10 deg follows, as the paper says);
4. K = 2 |L_x| S q C_la,f / J_yy and p = 4 L_y^2 S q C_la,f / (v J_xx) give S q / J_yy and
   S q / J_xx; wn^2 and 2 zeta wn then give the body's area moments L1/S and L2/S;
5. geometry (assumed rules, a real cylinder with real fins): a body of assumed width
   L_wb; rectangular fins whose root sits on the body, whose centre of pressure is at
   mid-span (span = 2 (L_y - L_wb/2)) and at quarter chord, and whose trailing edge is
   flush with the tail (L_xm - L_hb = L_x - 3/4 c). With L1, L2 from step 4 that fixes
   chord c (hence S), L_hb and L_xm;
6. q from the assumed air density, then J_yy, J_xx; the parts that turn with the rocket
   (fins, servos: assumed masses) leave a roll inertia far too small (J_xx/J_yy ~ 0.12
   is forced), so the rotating race of the oversized roll bearing supplies it: its
   mass is solved together with the tube mass and a nose ballast (assumed position)
   so that J_xx, J_yy match and the CM sits on the pivot;
7. the roll bearing's friction is fitted to the rig observations: static friction to
   "roll stopped below 15 deg average deflection", sliding friction to the peak rate
   1483 deg/s at 20 deg (viscous part and Stribeck velocity assumed), both with the
   plugin's fin model in closed form (local speed and inflow angle of the spinning fins,
   fin drag), so that the nonlinear rig meets them.

`finrocket-sim params --regenerate-paper` regenerates presets/paper.yaml; a test
re-runs the identification and compares it with the shipped file.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml
from scipy.optimize import fsolve

from finrocket_sim.params import paper
from finrocket_sim.params.mass import rocket_parts
from finrocket_sim.params.presets import params_from_dict, preset_path

# --- assumptions: values the paper does not give, with the reason for each -------------
ASSUMED = {
    "air.density": (1.204, "kg/m^3", "dry air at 20 C and 101.325 kPa; the paper gives no rho"),
    "body.width": (0.08, "m", "an 80 mm tube: the fin CP at 0.11 m must lie outside it and "
                              "leave a real fin span"),
    "parts.ballast_behind_nose": (0.05, "m", "nose ballast inside the nose cone"),
    "fins.mass": (0.02, "kg", "3 mm plywood plate with its steel shaft"),
    "parts.servo_mass": (0.045, "kg", "micro servo with its fin mount"),
    "parts.servo_r": (0.025, "m", "servos inside the tube, near the wall"),
    "parts.servo_ahead_of_tail": (0.06, "m", "servos sit just ahead of the fins"),
    "parts.race_radius": (0.12, "m", "the roll bearing is larger than the rocket (Sec. V-A)"),
}


@dataclass(frozen=True)
class Identified:
    """Everything solved in steps 1-7 (SI units)."""

    wn: float
    zeta: float
    k_pitch: float
    p_roll: float
    k_roll: float
    speed: float
    qs_over_jyy: float
    qs_over_jxx: float
    chord: float
    span: float
    area: float
    length: float
    x_nose: float
    j_yy: float
    j_xx: float
    race_mass: float
    ballast_mass: float
    tube_mass: float
    roll_static: float
    roll_coulomb: float


def _solve(fun, x0, what: str) -> np.ndarray:
    """fsolve, accepted on the residual (|r| < 1e-11) rather than on its step-size flag."""
    x = fsolve(fun, x0, xtol=1e-13)
    res = np.max(np.abs(fun(x)))
    if not res < 1e-11:
        raise RuntimeError(f"{what} identification did not converge (residual {res:.3g})")
    return x


def solve_pitch(pm_deg: float, wc: float, gm_db: float) -> tuple[float, float, float]:
    """(wn [rad/s], zeta, K [1/s^2]) of the inverted pitch channel from PM, w_c and GM."""
    dc = 10 ** (-gm_db / 20)
    pm = math.radians(pm_deg)

    def eqs(x):
        wn, z = x
        resp = dc * wn**2 / (wn**2 - wc**2 + 2j * z * wn * wc)
        return [abs(resp) - 1.0, np.angle(resp) + math.pi - pm]

    wn, z = _solve(eqs, [2.8, 0.1], "pitch")
    return float(wn), float(z), float(dc * wn**2)


def solve_roll(pm_deg: float, wc: float) -> tuple[float, float]:
    """(p [1/s], K_r [1/s^2]) of the inverted roll channel K_r/(s (s + p)) from PM and w_c."""
    p = wc * math.tan(math.radians(pm_deg))
    return p, wc * math.hypot(wc, p)


def identify() -> Identified:
    """Run steps 1-7 of the module docstring."""
    mp, mr = paper.MARGINS["pitch"], paper.MARGINS["roll"]
    clf, clb = paper.FIN_LIFT_SLOPE_PER_RAD, paper.BODY_LIFT_SLOPE_PER_RAD
    lx, ly = paper.FIN_X_CP_M, paper.FIN_R_CP_M
    wn, zeta, k = solve_pitch(mp["pm_deg"], mp["wc_rad_s"], mp["gm_db"])
    p, kr = solve_roll(mr["pm_deg"], mr["wc_rad_s"])
    v = ly * kr / p
    qs_jyy = k / (2 * abs(lx) * clf)
    qs_jxx = p * v / (4 * ly**2 * clf)
    l1_s = (2 * clf * abs(lx) - wn**2 / qs_jyy) / clb
    l2_s = (2 * zeta * wn * v / qs_jyy - 2 * clf * lx**2) / clb

    lwb = ASSUMED["body.width"][0]
    span = 2 * (ly - lwb / 2)

    def geom(x):
        c, lhb, lxm = x
        s = span * c
        l1 = lwb * 0.5 * lhb * (2 * lxm - lhb)
        l2 = lwb * lhb * (lhb**2 - 3 * lhb * lxm + 3 * lxm**2) / 3
        return [l1 / s - l1_s, l2 / s - l2_s, (lxm - lhb) - (lx - 0.75 * c)]

    chord, length, x_nose = _solve(geom, [0.05, 1.2, 0.55], "geometry")
    if chord <= 0 or length <= 0:
        raise RuntimeError(f"geometry identification gave chord {chord}, length {length}")
    area = span * chord
    rho = ASSUMED["air.density"][0]
    q = 0.5 * rho * v**2
    j_yy, j_xx = q * area / qs_jyy, q * area / qs_jxx

    race, tube, ballast = _solve_parts(chord, span, length, x_nose, j_xx, j_yy)
    static, coulomb = _fit_roll_friction(area, q, v)
    return Identified(wn=wn, zeta=zeta, k_pitch=k, p_roll=p, k_roll=kr, speed=v,
                      qs_over_jyy=qs_jyy, qs_over_jxx=qs_jxx, chord=float(chord),
                      span=span, area=float(area), length=float(length),
                      x_nose=float(x_nose), j_yy=j_yy, j_xx=j_xx, race_mass=race,
                      ballast_mass=ballast, tube_mass=tube, roll_static=static,
                      roll_coulomb=coulomb)


# rig assumptions used by the friction fit (the same values go into the preset)
ROLL_DAMPING = 2.0e-4  # N m s/rad, greased bearing: assumed
ROLL_STRIBECK_VELOCITY = 2.0  # rad/s: assumed
FIN_CD0 = 0.02  # thin flat plate at Re ~ 5e4: assumed
FIN_K = 0.12  # 1/(pi e AR), AR ~ 2 x span/chord with the body as reflection plane: assumed


def fin_roll_moment(omega: float, delta: float, *, area: float, q: float, v: float) -> float:
    """Roll moment [N m] of the four fins at roll rate omega [rad/s], all deflected by delta
    [rad], at zero attitude: the plugin's quasi-steady fin model in closed form.

    Each fin's centre of pressure moves at omega L_y across the wind, so it sees the speed
    s = sqrt(v^2 + (omega L_y)^2) at the inflow angle gamma = atan(omega L_y / v), and the
    angle of attack alpha = gamma + delta; lift is normal to that flow, drag along it.
    """
    ly = paper.FIN_R_CP_M
    w_t = omega * ly
    s2 = v**2 + w_t**2
    alpha = math.atan2(w_t, v) + delta
    cl = paper.FIN_LIFT_SLOPE_PER_RAD * alpha  # within the table's linear range here
    cd = FIN_CD0 + FIN_K * cl**2
    qs = q * s2 / v**2  # local dynamic pressure
    # F_z of fin 1 = -(L v + D omega L_y)/s; roll moment L_y F_z; four fins alike
    return -4 * ly * qs * area * (cl * v + cd * w_t) / math.sqrt(s2)


def _fit_roll_friction(area: float, q: float, v: float) -> tuple[float, float]:
    """Static friction = the fins' roll moment at rest with 15 deg average deflection (the
    breakaway the paper saw); sliding friction such that, with 20 deg, the fins' roll
    moment at 1483 deg/s balances the bearing (the paper's peak rate): the rig's steady
    roll at 20 deg is then 1483 deg/s by construction of the same fin model the plugin uses.
    """
    static = fin_roll_moment(0.0, -math.radians(paper.ROLL_STICTION_AVG_DEFLECTION_DEG),
                             area=area, q=q, v=v)
    w = math.radians(paper.EXPERIMENT["roll"]["y_p"])
    drive = fin_roll_moment(w, math.radians(paper.EXPERIMENT_INPUTS_DEG["roll"][0]),
                            area=area, q=q, v=v)
    stribeck = math.exp(-((w / ROLL_STRIBECK_VELOCITY) ** 2))
    # drive = coulomb + (static - coulomb) e + damping w
    coulomb = (drive - ROLL_DAMPING * w - static * stribeck) / (1 - stribeck)
    if not 0 < coulomb < static:
        raise RuntimeError(f"roll friction fit gives coulomb {coulomb} outside (0, {static})")
    return static, coulomb


def _solve_parts(chord, span, length, x_nose, j_xx, j_yy):
    """Race mass, tube mass and ballast mass that give J_xx, J_yy and the CM on the pivot.

    The ballast sits in the nose (assumed position); all three unknowns enter the first
    moment and the inertias linearly, so this is a 3 x 3 linear solve: each unknown part's
    contribution per kilogram is measured by building the rocket with 1 kg of it alone.
    """
    def contributions(race, tube, ballast):
        doc = preset_document(_fake(chord, span, length, x_nose, race, ballast, tube))
        p = params_from_dict(doc, source="<identify>", check=False)
        parts = rocket_parts(p)
        m1 = sum(m * c[0] for _, m, c, _ in parts)
        jxx = sum(j[0, 0] + m * (c[1] ** 2 + c[2] ** 2) for _, m, c, j in parts)
        jyy = sum(j[1, 1] + m * (c[0] ** 2 + c[2] ** 2) for _, m, c, j in parts)
        return np.array([m1, jxx, jyy])

    tiny = 1e-9  # the loader rejects zero masses; the offset is removed below
    base = contributions(tiny, tiny, tiny)
    cols = [(contributions(*(1.0 + tiny if i == k else tiny for i in range(3))) - base)
            for k in range(3)]
    target = np.array([0.0, j_xx, j_yy]) - (base - tiny * sum(cols))
    race, tube, ballast = np.linalg.solve(np.column_stack(cols), target)
    if min(race, tube, ballast) <= 0:
        raise RuntimeError(
            f"no positive part masses give J_xx {j_xx:.4g}, J_yy {j_yy:.4g} kg m^2 with the "
            f"CM on the pivot (race {race:.3g}, tube {tube:.3g}, ballast {ballast:.3g} kg): "
            "revise ASSUMED")
    return float(race), float(tube), float(ballast)


def _fake(chord, span, length, x_nose, race, ballast, tube) -> Identified:
    """A partial Identified used while solving the parts (aero fields unused)."""
    nan = float("nan")
    return Identified(wn=nan, zeta=nan, k_pitch=nan, p_roll=nan, k_roll=nan, speed=10.0,
                      qs_over_jyy=nan, qs_over_jxx=nan, chord=chord, span=span,
                      area=span * chord, length=length, x_nose=x_nose, j_yy=nan, j_xx=nan,
                      race_mass=race, ballast_mass=ballast, tube_mass=tube, roll_static=0.1,
                      roll_coulomb=0.05)


#: significant digits an identified value is written with: the solver's last bits differ
#: between machines (libm, numpy) by ~1e-15 relative, so full digits would make every
#: regeneration elsewhere rewrite the shipped file; 12 digits are far below any use
IDENTIFIED_DIGITS = 12


def _q(value, unit, source, note=None):
    value = [float(v) for v in value] if isinstance(value, list) else float(value)
    if source == "identified":
        value = ([float(f"{v:.{IDENTIFIED_DIGITS}g}") for v in value]
                 if isinstance(value, list) else float(f"{value:.{IDENTIFIED_DIGITS}g}"))
    d = {"value": value, "unit": unit, "source": source}
    if note:
        d["note"] = note
    return d


def _assumed(key):
    v, u, note = ASSUMED[key]
    return _q(v, u, "assumed", note)


def lift_table_deg() -> tuple[list[float], list[float]]:
    """Assumed fin lift curve beyond the linear range: (alpha [deg], C_L).

    Linear (3.261 /rad) to 20 deg, a soft stall peaking at 25 deg, then the flat-plate
    post-stall law C_L = sin(2 alpha) to 180 deg (C_L(180 deg) = 0 for reversed flow).
    """
    clf = paper.FIN_LIFT_SLOPE_PER_RAD
    alpha = [20.0, 25.0, 30.0] + [float(a) for a in range(40, 181, 10)]
    cl = [clf * math.radians(20.0), 1.20, 1.05]
    cl += [round(math.sin(math.radians(2 * a)), 6) + 0.0 for a in alpha[3:]]
    return alpha, cl


def preset_document(idf: Identified) -> dict:
    """The `paper` preset as a YAML-ready mapping, every value with unit and source."""
    ly = paper.FIN_R_CP_M
    alpha, cl = lift_table_deg()
    tail = idf.x_nose - idf.length
    ident = "identified"
    return {
        "name": "paper",
        "description": "The rig of the paper, its missing nomenclature identified from the "
                       "published margins by finrocket_sim.params.paper_preset (regenerate with "
                       "`finrocket-sim params --regenerate-paper`).",
        "air": {
            "density": _assumed("air.density"),
            "speed": _q(idf.speed, "m/s", ident,
                        "v = L_y K_r/p from the roll margins (steady roll rate per unit "
                        "input is v/L_y)"),
        },
        "fins": {
            "x_cp": _q(paper.FIN_X_CP_M, "m", "paper", "Eq. (13)"),
            "r_cp": _q(ly, "m", "paper", "Eq. (13)"),
            "area": _q(idf.area, "m^2", ident, "S = span x chord of the rectangular fin"),
            "chord": _q(idf.chord, "m", ident,
                        "CP at quarter chord, trailing edge flush with the tail"),
            "span": _q(idf.span, "m", ident, "root on the body, CP at mid-span"),
            "lift_slope": _q(paper.FIN_LIFT_SLOPE_PER_RAD, "1/rad", "paper", "Sec. III"),
            "drag_cd0": _q(FIN_CD0, "-", "assumed", "thin flat plate at Re ~ 5e4; ideal config "
                                                 "switches fin drag off"),
            "induced_drag_k": _q(FIN_K, "-", "assumed", "1/(pi e AR), AR ~ 2 x span/chord "
                                                       "with the body as reflection plane"),
            "mass": _assumed("fins.mass"),
            "stall_alpha": _q(alpha, "deg", "assumed",
                              "the paper's linear range is 0-30 deg; stall assumed to "
                              "begin past 20 deg (rig config only)"),
            "stall_cl": _q(cl, "-", "assumed",
                           "linear to 20 deg, soft stall, flat-plate sin(2 alpha) beyond"),
        },
        "body": {
            "x_nose": _q(idf.x_nose, "m", ident, "L_xm, from L1 and L2"),
            "length": _q(idf.length, "m", ident, "L_hb, from L1 and L2"),
            "width": _assumed("body.width"),
            "lift_slope": _q(paper.BODY_LIFT_SLOPE_PER_RAD, "1/rad", "paper", "Sec. III"),
            "axial_cd0": _q(paper.BODY_AXIAL_CD0, "-", "paper", "Sec. III"),
            "axial_area": _q(math.pi * ASSUMED["body.width"][0] ** 2 / 8, "m^2", "paper",
                             "Eq. (27): pi L_wb^2/8, half the frontal area; kept because "
                             "C_d0 = 0.5 was identified with it"),
            "crossflow_cdc": _q(0.0, "-", "assumed",
                                "0: the paper's body slope, identified over its 0-30 deg "
                                "linear range, already holds the viscous cross-flow "
                                "(docs/fidelity.md); 1.2 (Allen-Perkins, circular cylinder, "
                                "sub-critical Re) adds it on top; rig config only"),
            "n_strips": 16,
            "tube_mass": _q(idf.tube_mass, "kg", ident,
                            "solved with the race and ballast masses: J_yy and the CM "
                            "(about 0.9 kg/m: a 1.5 mm aluminium tube)"),
        },
        "parts": {
            "servo_mass": _assumed("parts.servo_mass"),
            "servo_x": _q(tail + ASSUMED["parts.servo_ahead_of_tail"][0], "m", "assumed",
                          "0.06 m ahead of the tail, next to the fin shafts"),
            "servo_r": _assumed("parts.servo_r"),
            "race_mass": _q(idf.race_mass, "kg", ident,
                            "solved so that J_xx matches the roll margins"),
            "race_radius": _assumed("parts.race_radius"),
            "ballast_mass": _q(idf.ballast_mass, "kg", ident,
                               "solved with the tube and race masses: CM on the pivot"),
            "ballast_x": _q(idf.x_nose - ASSUMED["parts.ballast_behind_nose"][0], "m",
                            "assumed", "in the nose cone, 0.05 m behind the nose"),
        },
        "gimbal": {
            "euler_order": "zyx",
            "yaw_ring_mass": _q(0.5, "kg", "assumed", "aluminium ring, 10 x 10 mm section"),
            "yaw_ring_radius": _q(0.20, "m", "assumed", "outer ring"),
            "pitch_ring_mass": _q(0.35, "kg", "assumed", "aluminium ring"),
            "pitch_ring_radius": _q(0.16, "m", "assumed", "inner ring"),
            "pitch_limit": _q(30.0, "deg", "assumed", "nacelle stop; the paper chose inputs "
                                                      "whose peaks stay inside it"),
            "yaw_limit": _q(30.0, "deg", "assumed", "nacelle stop"),
            "roll": {
                "static": _q(idf.roll_static, "N m", ident,
                             "fitted: roll stops below 15 deg average deflection (Sec. V-A)"),
                "coulomb": _q(idf.roll_coulomb, "N m", ident,
                              "fitted: 1483 deg/s peak rate at 20 deg (Sec. V-B)"),
                "stribeck_velocity": _q(ROLL_STRIBECK_VELOCITY, "rad/s", "assumed",
                                        "typical greased ball bearing"),
                "damping": _q(ROLL_DAMPING, "N m s/rad", "assumed", "grease"),
            },
            "pitch": {
                "static": _q(0.004, "N m", "assumed", "small bearings (Sec. V-A)"),
                "coulomb": _q(0.003, "N m", "assumed", "small bearings"),
                "stribeck_velocity": _q(0.5, "rad/s", "assumed", "typical"),
                "damping": _q(1.0e-4, "N m s/rad", "assumed", "grease"),
            },
            "yaw": {
                "static": _q(0.004, "N m", "assumed", "small bearings (Sec. V-A)"),
                "coulomb": _q(0.003, "N m", "assumed", "small bearings"),
                "stribeck_velocity": _q(0.5, "rad/s", "assumed", "typical"),
                "damping": _q(1.0e-4, "N m s/rad", "assumed", "grease"),
            },
        },
        "servo": {
            "kp": _q(0.6, "N m/rad", "assumed", "hobby servo, ~11 Hz bandwidth on its "
                                                "armature"),
            "kv": _q(0.012, "N m s/rad", "assumed", "about 0.7 of critical damping"),
            "deflection_range": _q(35.0, "deg", "assumed", "beyond the 30 deg linear range"),
            "rate_limit": _q(600.0, "deg/s", "assumed", "0.1 s/60 deg, a common servo rating"),
            "armature": _q(1.2e-4, "kg m^2", "assumed", "rotor inertia through the gearbox"),
            "frame_period": _q(0.0, "ms", "assumed",
                               "0: a new command every physics step, as the paper's model; "
                               "a digital servo's 3.3 ms frame in docs/fidelity.md"),
            "deadband": _q(0.0, "deg", "assumed",
                           "0: none, as the paper's model; a typical 0.1 deg in "
                           "docs/fidelity.md"),
        },
        "imu": {
            "gyro_range": _q(paper.IMU_GYRO_RANGE_DEG_S, "deg/s", "paper", "Sec. V-A"),
            "gyro_noise": _q(0.1, "deg/s", "assumed", "MEMS gyro at ~200 Hz"),
            "attitude_noise": _q(0.05, "deg", "assumed", "attitude filter output"),
            "filter_delay": _q(0.0, "ms", "assumed",
                               "0: none, as the paper's model; a 1-2 ms filter delay in "
                               "docs/fidelity.md"),
            "gyro_bias": _q([0.0, 0.0, 0.0], "deg/s", "assumed",
                            "0: a calibrated gyro, as the paper's model; a MEMS gyro's "
                            "uncalibrated bias in docs/fidelity.md"),
        },
        "simulation": {
            "timestep": _q(1.0, "ms", "assumed", "RK4 at 1 ms: accurate default"),
            "integrator": "RK4",
        },
    }


def paper_preset_yaml() -> str:
    """The text of presets/paper.yaml, regenerated from the published numbers."""
    doc = preset_document(identify())
    header = ("# finrocket-sim preset 'paper'. GENERATED by `finrocket-sim params "
              "--regenerate-paper`:\n# edit "
              "finrocket_sim/params/paper_preset.py, not this file. Every value has "
              "its unit and source.\n")
    return header + yaml.safe_dump(doc, sort_keys=False, width=100)


def write_paper_preset() -> Path:
    """Rewrite the shipped presets/paper.yaml from the published numbers; its path."""
    path = Path(preset_path("paper"))
    path.write_text(paper_preset_yaml())
    return path
