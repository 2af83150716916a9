"""The finite-difference linearization held against the paper's analytic model.

`audit` compares the rig's A and B (`finrocket_sim.nonlinear.linearize`) with the paper's
linear model entry by entry, with their eigenvalues, mode shapes and margins;
`rig_effects` says which physical effect of the ``rig`` configuration (ring inertia,
viscous friction, drag, gyroscopic coupling while spinning, the servos) moves which entry
and by how much. `finrocket-sim linearize` writes both.
"""

from __future__ import annotations

import numpy as np

from finrocket_sim.linear.analysis import margins
from finrocket_sim.linear.discrete import zoh
from finrocket_sim.linear.model import CHANNELS, STATE_NAMES, linear_model
from finrocket_sim.nonlinear.layout import RigLayout
from finrocket_sim.nonlinear.linearize import (
    FDLinearization,
    linearization_model,
    linearize,
    trim_roll_rate,
)
from finrocket_sim.nonlinear.model import FIN_NAMES
from finrocket_sim.params.schema import Params

__all__ = ["audit", "entry_table", "fin_angle_input", "max_rel_diff", "mode_shapes",
           "rig_effects"]

_TERM = {  # the physical term each non-zero analytic entry stands for
    ("ydot", "psi"): "side force per yaw angle (fins + body), /m",
    ("ydot", "psidot"): "side force per yaw rate (fin and body damping forces), /m",
    ("zdot", "theta"): "normal force per pitch angle, /m",
    ("zdot", "thetadot"): "normal force per pitch rate, /m",
    ("phidot", "phidot"): "roll damping -4 Ly^2 S q Cla_f/(v J_xx)",
    ("thetadot", "theta"): "pitch stiffness (2 Lx S q Cla_f + q Cla_b L1)/J_yy",
    ("thetadot", "thetadot"): "pitch damping -(2 Lx^2 S q Cla_f + q Cla_b L2)/(v J_yy)",
    ("psidot", "psi"): "yaw stiffness (2 Lx S q Cla_f + q Cla_b L1)/J_zz",
    ("psidot", "psidot"): "yaw damping -(2 Lx^2 S q Cla_f + q Cla_b L2)/(v J_zz)",
}


def entry_table(a_fd, a_an, rows, cols, *, floor: float = 1e-9):
    """Entry-by-entry comparison: list of dicts for every entry non-zero in either matrix."""
    out = []
    for i, r in enumerate(rows):
        for j, c in enumerate(cols):
            x, y = a_fd[i, j], a_an[i, j]
            if max(abs(x), abs(y)) <= floor:
                continue
            out.append({"row": r, "col": c, "fd": float(x), "analytic": float(y),
                        "abs_diff": float(abs(x - y)),
                        "rel_diff": float(abs(x - y) / max(abs(x), abs(y))),
                        "term": _TERM.get((r, c), "fin/body force or moment per input"
                                          if c.startswith("delta") else "kinematic")})
    return out


def max_rel_diff(x: np.ndarray, y: np.ndarray, *, floor: float = 1e-9) -> float:
    """Largest |x - y| / max(|x|, |y|) over entries whose magnitude exceeds floor in either."""
    mask = np.maximum(np.abs(x), np.abs(y)) > floor
    if not mask.any():
        return 0.0
    return float(np.max(np.abs(x - y)[mask] / np.maximum(np.abs(x), np.abs(y))[mask]))


def audit(p: Params, config: str = "ideal", *, eps: float = 1e-6,
          dt: float | None = None, euler=(0.0, 0.0, 0.0), euler_rates=(0.0, 0.0, 0.0),
          command=(0.0, 0.0, 0.0, 0.0)) -> dict:
    """Finite-difference vs analytic A, B; eigenvalues; margins; JSON-ready dict.

    The analytic model integrates the body with the plugin's own strips
    (n_strips = p.body.n_strips): its closed forms are the limit of infinitely many strips,
    a gap of L_wb L_hb^3 / (12 N^2) in L2 reported separately as ``strip_gap``. The
    finite differences are taken at the operating point (euler [rad], euler_rates [rad/s],
    command [rad]); the analytic model is the paper's, at trim, whatever the point.
    """
    fd = linearize(p, config, eps=eps, euler=euler, euler_rates=euler_rates,
                   command=command)
    an = linear_model(p, n_strips=p.body.n_strips)
    closed = linear_model(p)
    inputs = ["delta1", "delta2", "delta3", "delta4"]
    a12, b12 = fd.A12, fd.B12
    report = {
        "config": config,
        "preset": p.name,
        "input_meaning": fd.input_meaning,
        "state_names": list(STATE_NAMES),
        "extra_states": list(fd.state_names[12:]),
        "A_fd": a12.tolist(), "B_fd": b12.tolist(),
        "A_fd_full": fd.A.tolist(), "B_fd_full": fd.B.tolist(),
        "A_analytic": an.A.tolist(), "B_analytic": an.B.tolist(),
        "max_rel_diff_A": max_rel_diff(a12, an.A),
        "max_rel_diff_B": max_rel_diff(b12, an.B) if config == "ideal" else None,
        "max_abs_structural_zero_A": float(np.max(np.abs(a12[np.abs(an.A) <= 1e-9]))),
        "entries_A": entry_table(a12, an.A, STATE_NAMES, STATE_NAMES),
        "entries_B": entry_table(b12, an.B, STATE_NAMES, inputs),
        "rdot_columns_measured": fd.rdot_columns[:12].tolist(),
        "strip_gap": {"max_rel_diff_A_closed_form": max_rel_diff(an.A, closed.A),
                      "n_strips": p.body.n_strips},
        "eigenvalues_fd": _eig(fd.A), "eigenvalues_analytic": _eig(an.A),
        "modes_fd": mode_shapes(fd.A, fd.state_names),
        "modes_analytic": mode_shapes(an.A, STATE_NAMES),
        "margins": {},
        "conventions": [
            "angles in rad, rates in rad/s on both sides (degrees only in printed tables)",
            "fin deflection: right-hand rotation about the fin's outward span axis, "
            "leading edge up for fin 1, on both sides",
            "body axes x fwd, y right, z down; the gimbal angles are the 3-2-1 Euler "
            "angles, equal to body angles to first order at trim",
            "rdd rows: net aerodynamic force over the rocket's mass (free_cm model)",
            "rd columns (A22, A42) zeroed on both sides as Eq. (44); measured ones reported",
            "body strips: the analytic side uses the plugin's midpoint strips",
        ],
    }
    spinning = abs(float(euler_rates[0])) > 0.0
    report["operating_point"] = {
        "euler_deg": np.degrees(euler).tolist(), "euler_rates_deg_s": np.degrees(
            euler_rates).tolist(), "command_deg": np.degrees(command).tolist(),
        "note": ("a spinning point: the system is periodic, B turns with the roll angle, so "
                 "A, B and the margins hold for this roll angle only" if spinning else
                 "the analytic model is the paper's, at trim")}
    if dt is not None:
        ad, bd = zoh(fd.A, fd.B, dt)  # what fd.discrete(dt) holds, without python-control
        report["discrete"] = {"dt_s": dt, "method": "zero-order hold",
                              "Ad_fd": ad.tolist(), "Bd_fd": bd.tolist(),
                              "state_names": list(fd.state_names)}
    for axis in CHANNELS:
        m_fd = margins(fd.siso_channel(axis))
        m_an = margins(an.siso_channel(axis))
        report["margins"][axis] = {"fd": m_fd.as_dict(), "analytic": m_an.as_dict()}
    if config == "rig":
        report["effects"] = rig_effects(p, eps=eps)
    return report


def mode_shapes(a: np.ndarray, names, *, floor: float = 1e-9) -> list[dict]:
    """The attitude modes of A: eigenvalue, frequency, damping and the normalised
    eigenvector's dominant states (|component| > 1 % of the largest), rigid-body and
    servo states only (the translational states have no dynamics of their own).
    """
    keep = [i for i, n in enumerate(names) if n not in STATE_NAMES[:6]]
    sub = a[np.ix_(keep, keep)]
    ev, vec = np.linalg.eig(sub)
    out = []
    for k in np.argsort(ev.real + 1e-9 * ev.imag):
        lam = ev[k]
        if lam.imag < -floor:
            continue  # one of each conjugate pair
        v = vec[:, k] / vec[np.argmax(np.abs(vec[:, k])), k]
        wn = abs(lam)
        out.append({
            "eigenvalue": [float(lam.real), float(lam.imag)],
            "wn_rad_s": float(wn),
            "zeta": float(-lam.real / wn) if wn > floor else None,
            "shape": {names[keep[i]]: [float(v[i].real), float(v[i].imag)]
                      for i in np.nonzero(np.abs(v) > 0.01)[0]},
        })
    return out


def _eig(a: np.ndarray) -> list:
    ev = np.linalg.eigvals(a)
    ev = ev[np.argsort(ev.real + 1e-9 * ev.imag)]
    return [[float(z.real), float(z.imag)] for z in ev]


def fin_angle_input(lin: FDLinearization) -> FDLinearization:
    """The ``rig`` linearization with the fin angles as inputs instead of the servo commands.

    d(acc)/d(fin angle) in A holds the aerodynamics *and* the reaction of the servo torque
    kp (u - delta) on the rocket; adding B's d(acc)/du cancels the latter, leaving what an
    ideal servo (delta = u) would feed the rigid body.
    """
    names = list(lin.state_names)
    fin_cols = [names.index(n) for n in FIN_NAMES]
    return FDLinearization(A=lin.A[:12, :12], B=lin.A[:12, fin_cols] + lin.B[:12],
                           state_names=tuple(names[:12]), config=lin.config,
                           input_meaning="fin angle [rad]", rdot_columns=lin.rdot_columns[:12])


def rig_effects(p: Params, *, eps: float = 1e-6) -> list[dict]:
    """Which physical effect of ``rig`` moves which entry of A, and by how much.

    Starting from ``rig`` with every extra effect removed (ring inertia ~0, no viscous
    friction, no drag), add one at a time and report the entries that change most.
    Gyroscopic coupling needs a spinning operating point: it is measured at a roll rate
    of 1200 deg/s (the paper's steady roll at 10 deg), trimmed: the fins hold that rate
    (`trim_roll_rate`), so the roll is steady and the change is the rotation's, not that of
    fins at 0 deg decelerating the roll. At a spinning point the system is periodic: B
    turns with the roll angle, so A, B hold for the roll angle they were taken at (0 here).
    """
    base_model = linearization_model(p, "rig")
    rings = [base_model.body(n).id for n in ("outer_ring", "inner_ring")]
    hinge_dofs = list(RigLayout.of(base_model).hinge_dof)

    def model_with(ring_inertia: bool, damping: bool):
        m = linearization_model(p, "rig")
        if not ring_inertia:
            for b in rings:
                m.body_inertia[b] = 1e-12
        if not damping:
            m.dof_damping[hinge_dofs] = 0.0
        return m

    base = linearize(p, "rig", model=model_with(False, False), drag_scale=0.0, eps=eps)
    spin = (np.radians(1200.0), 0.0, 0.0)
    steps = [
        ("ring inertia (yaw carries both rings, pitch the inner one)",
         dict(model=model_with(True, False), drag_scale=0.0)),
        ("viscous bearing friction", dict(model=model_with(False, True), drag_scale=0.0)),
        ("fin drag and drag along the local flow", dict(model=model_with(False, False),
                                                        drag_scale=1.0)),
        ("gyroscopic coupling at 1200 deg/s roll rate, trimmed (fins holding the rate)",
         dict(model=model_with(False, False), drag_scale=0.0, euler_rates=spin,
              command=trim_roll_rate(p, "rig", spin[0], model=model_with(False, False)))),
    ]
    out = []
    names = base.state_names
    for label, kw in steps:
        lin = linearize(p, "rig", eps=eps, **kw)
        # rank the attitude rows (the rigid-body dynamics): with body-axis slides, a
        # spinning operating point also shows centripetal terms of the translation states,
        # and the servo rows change by the fins' own inertial coupling
        diff = lin.A - base.A
        diff[:9, :] = 0.0
        diff[12:, :] = 0.0
        diff[:, :6] = 0.0
        order = np.argsort(-np.abs(diff).ravel())[:4]
        entries = []
        for k in order:
            i, j = np.unravel_index(k, diff.shape)
            if abs(diff[i, j]) <= 1e-9:
                continue
            entries.append({"row": names[i], "col": names[j], "without": float(base.A[i, j]),
                            "with": float(lin.A[i, j]), "change": float(diff[i, j])})
        out.append({"effect": label, "entries": entries})
    no_servo = fin_angle_input(base)
    servo_margins = {}
    for axis in CHANNELS:
        with_s = margins(base.siso_channel(axis))
        without_s = margins(no_servo.siso_channel(axis))
        servo_margins[axis] = {"pm_deg_with_servo": with_s.pm_deg,
                               "pm_deg_fin_angle_input": without_s.pm_deg,
                               "dm_ms_with_servo": with_s.dm_ms,
                               "dm_ms_fin_angle_input": without_s.dm_ms}
    out.append({"effect": "servo dynamics (fin angle and rate states between the command "
                          "and the aerodynamics)", "entries": [],
                "margins": servo_margins})
    return out
