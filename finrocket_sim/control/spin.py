"""Pitch/yaw margins of a controller about a steady spin (docs/spin.md).

While the rocket spins at roll rate p, three things change the pitch/yaw loops of a
controller that resolves its commands by the measured roll angle (``resolve_roll``):

- the gyroscopic coupling, thetaddot ~ -(J_xx p / J_yy) psidot and back
  (`finrocket_sim.control.design.plant_model` with ``roll_rate``);
- the fins, the servos and the zero-order hold live in the body, which turns under the
  gimbal axes the controller works in;
- the resolver rotates by the roll angle measured at sample k, but the command acts
  ``delay`` samples later and is held for a sample while the body keeps turning: seen at
  the next sample after it acts, it has arrived rotated by p x lag, lag = (delay + 1) dt.

Frame. In gimbal angles the plant's input matrix turns with the roll angle, so the loop
is periodic. Two steps make it time-invariant, exactly for a rocket that is the same
about every roll angle (pitch and yaw alike, four alike fins and servos):

1. body axes, x_b = T(phi) x: the attitude pairs (theta, psi), (thetadot, psidot)
   rotated by the roll angle (the fin states are already in the body). Over a sample the
   body-axis plant is constant: A_b = A + p dT/dphi (the turning axes add p x the
   rotation generator), and a held fin command is a zero-order hold there (exact);
2. the roll-resolved (gimbal) frame at the samples, z[k] = T(-phi_k) x_b[k]: the
   controller's own frame. With the plant unchanged by a rotation,
   z[k+1] = T(-p dt) A_bd z[k] + T(-p dt) B_bd R(p dt) R(-p lag) U[k - delay],
   y[k] = C z[k], the same at every k. R(a) is the resolver's rotation of the channel
   commands (`mixing.resolve`), T(a) the same rotation applied to the plant's states
   (the fin states through the mixing patterns).

The zero-lag loop (a resolver that knew the roll angle at the instant the command acts)
is this loop without the factor R(-p lag): what the resolver's lead (``resolver_lead``,
resolve by phi + phidot lag) gives about a steady spin, where phidot = p exactly.

The linearization is taken at roll angle 0; what the rocket or the rig has that is not
the same at every roll angle (the gimbal's rings give pitch and yaw different inertias)
is left out of this frame's model and
reported as ``asymmetry``: the relative change of the attitude rows of A_b under a
90 deg roll (0 for a symmetric rocket).
"""

from __future__ import annotations

import math

import control
import numpy as np

from finrocket_sim.control import design, mixing
from finrocket_sim.control.interface import Controller, ControllerError
from finrocket_sim.core.names import FIN_NAMES
from finrocket_sim.linear.discrete import zoh
from finrocket_sim.params.schema import Params

#: the state pairs that turn with the roll angle: (pitch component, yaw component)
ATTITUDE_PAIRS = (("theta", "psi"), ("thetadot", "psidot"))
#: the channels broken together for the pitch/yaw disk margin
PITCH_YAW = (0, 1)


def channel_rotation(angle: float) -> np.ndarray:
    """(3, 3) R(angle): channel commands about the gimbal axes -> body axes at roll angle
    [rad], the resolver's rotation (`mixing.resolve`) as a matrix; roll unchanged."""
    # resolve() turns row vectors: the rows of resolve(I) are R's columns
    return mixing.resolve(np.eye(3), angle).T


def _pair_blocks(names, block: np.ndarray, fin_block: np.ndarray | None) -> np.ndarray:
    """(n, n) with `block` (2 x 2) on each attitude pair and `fin_block` (4 x 4, None:
    zero) on the fin angles and on the fin rates; zero elsewhere."""
    names = list(names)
    n = len(names)
    out = np.zeros((n, n))
    for pair in ATTITUDE_PAIRS:
        if all(s in names for s in pair):
            idx = [names.index(s) for s in pair]
            out[np.ix_(idx, idx)] = block
    if fin_block is not None:
        for suffix in ("", "dot"):
            fins = [f"{f}{suffix}" for f in FIN_NAMES]
            if all(f in names for f in fins):
                idx = [names.index(f) for f in fins]
                out[np.ix_(idx, idx)] = fin_block
    return out


def state_rotation(names, angle: float) -> np.ndarray:
    """(n, n) T(angle): the plant's states in gimbal axes -> body axes at roll angle
    [rad]; the same rotation as `channel_rotation` on each attitude pair and, through the
    mixing patterns, on the fin angles and rates (the fourth, axis-free pattern kept)."""
    r = channel_rotation(angle)
    fin = mixing.MIX @ r @ mixing.UNMIX + (np.eye(4) - mixing.MIX @ mixing.UNMIX)
    t = _pair_blocks(names, r[:2, :2], fin)
    turned = np.any(t != 0.0, axis=1)
    t[~turned, ~turned] = 1.0  # every other state (roll, servo-free ones) unchanged
    return t


def body_axis_plant(a: np.ndarray, names, roll_rate: float) -> np.ndarray:
    """A_b of the attitude in body axes at roll rate [rad/s]: A + p dT/dphi on the
    attitude pairs (the fin states of A are body states already)."""
    generator = _pair_blocks(names, channel_rotation(math.pi / 2)[:2, :2], None)
    # d/dphi of [[cos, sin], [-sin, cos]] at 0 is [[0, 1], [-1, 0]] = R(pi/2)'s block
    return a + roll_rate * generator


def resolver_lag(controller: Controller) -> float:
    """[s] from the roll angle the resolver uses to the sample after the command has been
    held: (delay + 1) controller periods (module docstring)."""
    return (controller.law.delay + 1) * controller.law.dt


def remaining_lag(controller: Controller, lead: bool) -> float:
    """[s] the lag left in the loop: the resolver's, less its lead (0 with the lead: it
    predicts exactly (delay + 1) periods ahead)."""
    return 0.0 if lead else resolver_lag(controller)


def spin_plant(a, b, c, names, dt: float, roll_rate: float, lag: float) -> control.StateSpace:
    """The sampled plant in the roll-resolved frame about a spin (module docstring):
    input the channel commands the controller applies, output the gimbal attitude.
    lag [s]: the resolver's (0: the zero-lag loop)."""
    ad, bd = zoh(body_axis_plant(a, names, roll_rate), b, dt)
    turn_back = state_rotation(names, -roll_rate * dt)
    a_z = turn_back @ ad
    b_z = turn_back @ bd @ channel_rotation(roll_rate * dt) @ channel_rotation(
        -roll_rate * lag)
    return control.ss(a_z, b_z, c, np.zeros((c.shape[0], 3)), dt)


def asymmetry(a: np.ndarray, names, roll_rate: float) -> float:
    """Relative change of the attitude rows of A_b under a 90 deg roll (0: the plant is
    the same at every roll angle and the frame's model exact)."""
    a_b = body_axis_plant(a, names, roll_rate)
    t = state_rotation(names, math.pi / 2)
    turned = t @ a_b @ t.T - a_b  # T is orthogonal on the pairs; on the fins too (90 deg)
    rows = [list(names).index(s) for pair in ATTITUDE_PAIRS for s in pair if s in names]
    return float(np.max(np.abs(turned[rows])) / np.max(np.abs(a_b[rows])))


def gyroscopic_terms(a: np.ndarray, names) -> dict:
    """The pitch/yaw rate cross terms of A in gimbal angles [1/s]."""
    names = list(names)
    th, ps = names.index("thetadot"), names.index("psidot")
    return {"thetaddot_per_psidot": float(a[th, ps]), "psiddot_per_thetadot": float(a[ps, th])}


def analyse_spin(controller: Controller, p: Params, plant: str, roll_rates) -> dict:
    """The pitch/yaw loops of a controller about each steady roll rate [rad/s] on one
    plant, JSON-ready: per rate the loops broken one at a time (the others closed), the
    pitch/yaw disk margin (both broken, roll closed) with that loop dumped, the
    three-channel disk margin of `design.analyse`, closed-loop poles and stability."""
    design.check_analysable(controller)
    law = controller.law
    if not controller.resolve_roll and any(r != 0.0 for r in roll_rates):
        raise ControllerError(
            f"controller '{controller.name}' does not resolve its commands by the roll "
            "angle (resolve_roll: false): about a spin its pitch/yaw loop turns with the "
            "roll and has no time-invariant frame; set resolve_roll: true")
    dt, lag = law.dt, remaining_lag(controller, controller.resolver_lead)
    k = law.lti()
    w = design.frequency_grid(dt)
    j = p.inertia
    rates = []
    for rate in roll_rates:
        a, b, c, names = design.plant_model(p, plant, roll_mode=law.roll_mode, roll_rate=rate)
        pd = spin_plant(a, b, c, names, dt, rate, lag)
        entry = {"roll_rate_deg_s": math.degrees(rate),
                 "gyroscopic_preset": j[0, 0] * rate / j[1, 1],
                 "gyroscopic_plant": gyroscopic_terms(a, names),
                 "resolver_rotation_deg": math.degrees(rate * lag),
                 "asymmetry": asymmetry(a, names, rate),
                 **design.loop_margins(pd, k, w)}
        l_py = design.broken_loop(pd, k, PITCH_YAW)
        entry["disk_pitch_yaw"] = design.disk_margin(l_py, w)
        entry["L_pitch_yaw"] = design.ss_dict(l_py)
        rates.append(entry)
    return {"controller": design.controller_summary(controller),
            "plant": {"name": plant, "preset": p.name, "air_speed_m_s": p.air.speed,
                      "states": list(names),
                      "frame": "roll-resolved (gimbal axes at the samples, the "
                               "controller's own); body axes within a sample",
                      "discretisation": f"zero-order hold at {dt:g} s in body axes"},
            "resolver_lag_s": lag,  # the lag left (0 with the controller's own lead)
            "rates": rates}


# ---------------------------------------------------------------------------------------
#: the margins of a loop, as `design.siso_margins` names them
LOOP_KEYS = ("pm_deg", "wc_rad_s", "gm_db", "wpc_rad_s", "dm_ms")
#: bound of a roll rate [rad/s]: 100 turns a second (36000 deg/s). At the shipped 100 Hz
#: that is a full turn per controller sample, where a sampled resolver means nothing, and
#: 30 times the fastest spin the project checks (1200 deg/s)
MAX_ROLL_RATE = math.radians(36000.0)


def eigen_loops(l2: control.StateSpace, w: np.ndarray) -> np.ndarray:
    """(n_w, 2) the eigenvalues of the 2 x 2 loop's frequency response, the larger in
    modulus first. For a rocket the same about every roll angle L = a I + b J (J the
    quarter-turn), whose eigenvalues a -+ j b are the complex pitch/yaw loop and its
    mirror: a rotation R(-theta) at the plant input turns them by -+ theta."""
    resp = design.frequency_response(l2, w)
    tr = resp[:, 0, 0] + resp[:, 1, 1]
    det = resp[:, 0, 0] * resp[:, 1, 1] - resp[:, 0, 1] * resp[:, 1, 0]
    root = np.sqrt(tr * tr / 4 - det)
    lam = np.stack([tr / 2 + root, tr / 2 - root], axis=1)
    order = np.argsort(-np.abs(lam), axis=1)
    return np.take_along_axis(lam, order, axis=1)


def common_delay_margin(l2: control.StateSpace, w: np.ndarray) -> dict:
    """The least delay [ms] on the pitch and the yaw input together (roll closed) that
    brings the loop onto instability, and the crossover [rad/s] it acts at.

    det(I + L e^{-j w tau}) = prod_i (1 + lambda_i e^{-j w tau}) = 0 needs an eigenvalue on
    the unit circle: at each crossing |lambda_i(w)| = 1 (linear interpolation between the
    grid's points) tau = mod(arg lambda_i + pi, 2 pi) / w, `design.siso_margins`' PM / w_c
    of a SISO loop."""
    lam = eigen_loops(l2, w)
    best = {"dm_ms": None, "wc_rad_s": None}
    for i in range(2):
        g = np.log(np.abs(lam[:, i]))
        for j in np.flatnonzero(np.signbit(g[:-1]) != np.signbit(g[1:])):
            f = g[j] / (g[j] - g[j + 1])
            wc = w[j] + f * (w[j + 1] - w[j])
            lc = lam[j, i] + f * (lam[j + 1, i] - lam[j, i])
            tau = float(np.mod(np.angle(lc) + math.pi, 2 * math.pi) / wc)
            if best["dm_ms"] is None or tau * 1e3 < best["dm_ms"]:
                best = {"dm_ms": tau * 1e3, "wc_rad_s": float(wc)}
    return best


def _entry(pd: control.StateSpace, k: control.StateSpace, w, *, rate: float,
           lead: bool, rotation: float, done=None) -> dict:
    """One plain per-rate entry (docs/spin.md: the keys design.json's "spin" holds);
    done: called with no argument for each of its pitch and yaw loops once it is made
    (`spin_margins`)."""
    cl = design.closed_loop(pd, k)
    poles = np.linalg.eigvals(np.asarray(cl.A))
    poles = poles[np.argsort(-np.abs(poles))]
    zmax = float(np.max(np.abs(poles)))
    stable = zmax < 1.0
    l_py = design.broken_loop(pd, k, PITCH_YAW)
    entry = {"roll_rate_deg_s": math.degrees(rate), "resolver_lead": bool(lead),
             "resolver_rotation_deg": math.degrees(rotation),
             "stable": bool(stable), "max_pole_magnitude": zmax,
             "poles": {"re": poles.real.tolist(), "im": poles.imag.tolist()}}
    if stable:
        disk = design.disk_margin(l_py, w)
        entry["disk"] = {key: disk[key] for key in ("alpha", "gm_db", "pm_deg", "w_rad_s")}
        entry["loops"] = {axis: {key: m[key] for key in LOOP_KEYS} for axis, m in
                          ((axis, design.siso_margins(design.broken_loop(pd, k, ch), w))
                           for ch, axis in zip(PITCH_YAW, ("pitch", "yaw"), strict=True))}
        entry["common_delay"] = common_delay_margin(l_py, w)
    else:  # an unstable closed loop has no margins
        entry["disk"] = dict.fromkeys(("alpha", "gm_db", "pm_deg", "w_rad_s"))
        entry["loops"] = {axis: dict.fromkeys(LOOP_KEYS) for axis in ("pitch", "yaw")}
        entry["common_delay"] = {"dm_ms": None, "wc_rad_s": None}
    entry["L_pitch_yaw"] = design.ss_dict(l_py)
    for _ in PITCH_YAW:  # also when unstable (no margins): a count of loops stays whole
        if done is not None:
            done()
    return entry


def spin_margins(controller: Controller, p: Params, plant: str, roll_rates, *,
                 leads=(False, True), w=None, done=None) -> list[dict]:
    """Per roll rate [rad/s] and per resolver (without, with the lead): the pitch/yaw
    loops in the roll-resolved frame (module docstring), JSON-ready and plain: the 2 x 2
    disk margin at the plant input (pitch and yaw broken together, roll closed), the
    loop-at-a-time margins of pitch and yaw (the others closed), the delay margin of
    pitch and yaw delayed together (`common_delay_margin`), the closed-loop poles,
    the asymmetry and the broken 2 x 2 loop as `design.ss_dict`. w: the frequency grid
    [rad/s] (default `design.frequency_grid`). done: called with no argument twice per
    entry, for its pitch and yaw loops (a command's progress: the loops are most of the
    work)."""
    design.check_analysable(controller)
    if not controller.resolve_roll and any(r != 0.0 for r in roll_rates):
        raise ControllerError(
            f"controller '{controller.name}' does not resolve its commands by the roll "
            "angle (resolve_roll: false): about a spin its pitch/yaw loop turns with the "
            "roll and has no time-invariant frame; set resolve_roll: true")
    law = controller.law
    k = law.lti()
    w = design.frequency_grid(law.dt) if w is None else w
    out = []
    for rate in roll_rates:
        a, b, c, names = design.plant_model(p, plant, roll_mode=law.roll_mode, roll_rate=rate)
        asym = asymmetry(a, names, rate)
        gyro = gyroscopic_terms(a, names)
        for lead in leads:
            lag = remaining_lag(controller, lead)
            pd = spin_plant(a, b, c, names, law.dt, rate, lag)
            entry = _entry(pd, k, w, rate=rate, lead=lead, rotation=rate * lag, done=done)
            entry["asymmetry"] = asym
            entry["gyroscopic_plant"] = gyro
            out.append(entry)
    return out
