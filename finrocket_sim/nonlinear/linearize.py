"""Finite-difference linearization of the MuJoCo rig, mapped to the paper's 12 states.

Continuous time: x = [qpos; qvel] (all joints are hinges or slides, so the tangent space
is qpos itself) and xdot = [qvel; qacc]; A and B come from central differences of qacc
computed by mj_forward (docs/model.md section 7: this agreed to 2e-10 across step sizes, while
(A_d - I)/dt from mjd_transitionFD was 19 % off, and that function refuses RK4).

The paper's rdd rows are force over mass: the model is built with ``free_cm`` (slide
joints along the body axes x, y, z, gravity off), so qacc of the slides *is* the net
aerodynamic force, in body axes as the paper writes it, over the rocket's mass (what
would accelerate the CM if the gimbal let go).
The rd-columns (Eq. 44's A22, A42) are measured too and reported, but zeroed in the
comparison, as the paper zeroes them.

``rig`` is linearized without dry friction (frictionloss and the Stribeck drop): at
rest a friction constraint is a soft, non-smooth constraint and finite differences would
measure solver settings, not physics. The servo slew-rate limit is inactive for small
signals and is not part of the linear model. Servo states (fin angle and rate) are extra
states, and B is taken with respect to the servo command; in ``ideal`` B is with respect
to the fin angle, which equals the command.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import mujoco
import numpy as np

from finrocket_sim.linear.analysis import margins
from finrocket_sim.linear.discrete import zoh
from finrocket_sim.linear.model import CHANNELS, STATE_NAMES, SisoChannel, linear_model
from finrocket_sim.nonlinear.layout import RigLayout
from finrocket_sim.nonlinear.model import FIN_NAMES, build_model
from finrocket_sim.nonlinear.plugins import AERO_STATE, aero_state_slice
from finrocket_sim.params.schema import Params

if TYPE_CHECKING:
    import control


@dataclass(frozen=True)
class FDLinearization:
    """A finite-difference linear model in the paper's order plus any servo states.

    A: (n, n); B: (n, 4); state_names: the paper's 12, then ``fin{i}``, ``fin{i}dot`` in
    ``rig``. input_meaning: what B differentiates with respect to.
    """

    A: np.ndarray
    B: np.ndarray
    state_names: tuple
    config: str
    input_meaning: str
    rdot_columns: np.ndarray = field(repr=False)  # the measured rd columns (n, 3) of A

    @property
    def A12(self) -> np.ndarray:
        """The paper's 12 x 12 block."""
        return self.A[:12, :12]

    @property
    def B12(self) -> np.ndarray:
        return self.B[:12]

    def ss(self) -> control.StateSpace:
        import control  # heavy (scipy.signal, matplotlib): the audit does without it

        n = len(self.state_names)
        return control.ss(self.A, self.B, np.eye(n), np.zeros((n, 4)),
                          states=list(self.state_names),
                          inputs=["delta1", "delta2", "delta3", "delta4"],
                          outputs=list(self.state_names))

    def discrete(self, dt: float) -> control.StateSpace:
        """Zero-order-hold discretisation with sample time dt [s]."""
        import control  # heavy (scipy.signal, matplotlib): the audit does without it

        sys = self.ss()
        ad, bd = zoh(self.A, self.B, dt)
        return control.ss(ad, bd, sys.C, sys.D, dt, states=sys.state_labels,
                          inputs=sys.input_labels, outputs=sys.output_labels)

    def channel(self, axis: str, *, tol: float = 1e-9) -> control.StateSpace:
        """`siso_channel` as a python-control StateSpace."""
        return self.siso_channel(axis, tol=tol).ss()

    def siso_channel(self, axis: str, *, tol: float = 1e-9) -> SisoChannel:
        """SISO channel (U_axis in, angle out) reduced to the states that connect input and
        output (entries below tol x max|A| count as zero: FD round-off of structural zeros).
        """
        pattern, angle, _ = CHANNELS[axis]
        b = self.B @ pattern
        out = self.state_names.index(angle)
        a_abs = np.abs(self.A)
        struct = a_abs > tol * a_abs.max()
        reach = set(np.nonzero(np.abs(b) > tol * np.abs(b).max())[0])
        grow = True
        while grow:
            new = {i for i in range(len(b)) for j in reach if struct[i, j]} - reach
            reach |= new
            grow = bool(new)
        seen = {out}
        grow = True
        while grow:
            new = {j for j in range(len(b)) for i in seen if struct[i, j]} - seen
            seen |= new
            grow = bool(new)
        keep = sorted(reach & seen)
        a = self.A[np.ix_(keep, keep)]
        c = np.zeros((1, len(keep)))
        c[0, keep.index(out)] = 1.0
        return SisoChannel(A=a, B=b[keep].reshape(-1, 1), C=c, D=np.zeros((1, 1)),
                           input_name=f"U_{axis}", output_name=angle,
                           state_names=tuple(self.state_names[k] for k in keep),
                           name=f"{axis}_{self.config}")


def fd_jacobians(model: mujoco.MjModel, data: mujoco.MjData, *, eps: float = 1e-6):
    """Central differences of qacc: (dqacc/dqpos, dqacc/dqvel, dqacc/dctrl) at data's state.

    data is left as it was (state restored, mj_forward re-run).
    """
    qpos0, qvel0, ctrl0 = data.qpos.copy(), data.qvel.copy(), data.ctrl.copy()
    nv, nu = model.nv, model.nu

    def qacc():
        mujoco.mj_forward(model, data)
        return data.qacc.copy()

    def diff(vec, k):
        vec[k] += eps
        plus = qacc()
        vec[k] -= 2 * eps
        minus = qacc()
        vec[k] += eps
        return (plus - minus) / (2 * eps)

    dq = np.column_stack([diff(data.qpos, k) for k in range(model.nq)])
    dv = np.column_stack([diff(data.qvel, k) for k in range(nv)])
    du = np.column_stack([diff(data.ctrl, k) for k in range(nu)])
    data.qpos[:], data.qvel[:], data.ctrl[:] = qpos0, qvel0, ctrl0
    mujoco.mj_forward(model, data)
    return dq, dv, du


def linearization_model(p: Params, config: str) -> mujoco.MjModel:
    """The rig with free CM, dry friction off in ``rig`` (see module docstring)."""
    return build_model(p, config, free_cm=True, dry_friction=False)


def linearize(p: Params, config: str = "ideal", *, euler=(0.0, 0.0, 0.0),
              euler_rates=(0.0, 0.0, 0.0), command=(0.0, 0.0, 0.0, 0.0),
              eps: float = 1e-6, model: mujoco.MjModel | None = None,
              drag_scale: float | None = None) -> FDLinearization:
    """Finite-difference A, B of the rig at an operating point.

    euler: (phi, theta, psi) [rad]; euler_rates [rad/s]; command: fin command [rad] (also
    the fin angles in ``rig``). model: a linearization model to reuse (e.g. with edited
    inertias); drag_scale: override the plugin's drag scale (0 removes drag terms).
    """
    m = linearization_model(p, config) if model is None else model
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    if drag_scale is not None:
        d.plugin_state[aero_state_slice(m, "aero")][AERO_STATE.index("drag_scale")] = drag_scale
    lay = RigLayout.of(m)
    d.qpos[lay.hinge_qpos] = euler
    d.qvel[lay.hinge_dof] = euler_rates
    command = np.asarray(command, dtype=float)
    d.ctrl[:] = command
    if config == "rig":
        d.qpos[lay.fin_qpos] = command
    dq, dv, du = fd_jacobians(m, d, eps=eps)

    # states: the paper's 12 (translations, then roll, pitch, yaw), then fin angle/rate
    # pairs in rig
    qadr = [*lay.translation_qpos, *lay.hinge_qpos]
    vadr = [*lay.translation_dof, *lay.hinge_dof]
    names = list(STATE_NAMES)
    if config == "rig":
        qadr += list(lay.fin_qpos)
        vadr += list(lay.fin_dof)
    npos = len(qadr)
    n = 2 * npos
    a = np.zeros((n, n))
    b = np.zeros((n, m.nu))
    # position/velocity ordering: paper order is 6 positions then 6 rates for r and Phi,
    # i.e. [x y z xd yd zd phi theta psi phid thd psd]
    pos_rows = [0, 1, 2, 6, 7, 8]
    vel_rows = [3, 4, 5, 9, 10, 11]
    if config == "rig":
        for k, name in enumerate(FIN_NAMES):
            names += [name, f"{name}dot"]
            pos_rows.append(12 + 2 * k)
            vel_rows.append(13 + 2 * k)
    for i in range(npos):
        a[pos_rows[i], vel_rows[i]] = 1.0
        for j in range(npos):
            a[vel_rows[i], pos_rows[j]] = dq[vadr[i], qadr[j]]
            a[vel_rows[i], vel_rows[j]] = dv[vadr[i], vadr[j]]
        b[vel_rows[i]] = du[vadr[i]]
    rdot = a[:, [3, 4, 5]].copy()
    # Eq. (44): the gimbal holds the CM (rd = 0), so the rd columns of every acceleration
    # row go, the servo rows' too (the fins' inertia feels the pitch acceleration that a
    # moving CM would cause: keeping it would leave a spurious near-integrator in the
    # channels)
    a[np.ix_(vel_rows, [3, 4, 5])] = 0.0
    meaning = ("fin angle [rad] (ideal: deflection = command)" if config == "ideal"
               else "servo command [rad] (fin angles are states)")
    return FDLinearization(A=a, B=b, state_names=tuple(names), config=config,
                           input_meaning=meaning, rdot_columns=rdot)


def trim_roll_rate(p: Params, config: str, roll_rate: float, *,
                   model: mujoco.MjModel | None = None) -> np.ndarray:
    """The common fin command [rad] (all four fins alike, the roll pattern) that holds a
    roll rate [rad/s] steady: zero roll acceleration at zero pitch and yaw.

    Solved on the linearization model (dry friction off, as in `linearize`), so the fins
    balance the aerodynamic roll damping and the viscous bearing friction. ValueError if
    no deflection within the servo range holds that rate.
    """
    m = linearization_model(p, config) if model is None else model
    d = mujoco.MjData(m)
    lay = RigLayout.of(m)
    roll = lay.hinge_dof[0]

    def roll_accel(delta: float) -> float:
        mujoco.mj_resetDataKeyframe(m, d, 0)
        d.qvel[roll] = roll_rate
        d.ctrl[:] = delta
        if config == "rig":
            d.qpos[lay.fin_qpos] = delta
        mujoco.mj_forward(m, d)
        return float(d.qacc[roll])

    lim = p.servo.deflection_range
    lo, hi = roll_accel(-lim), roll_accel(lim)
    if lo * hi > 0:
        raise ValueError(f"no common fin deflection within +-{np.degrees(lim):g} deg holds a "
                         f"roll rate of {np.degrees(roll_rate):g} deg/s")
    return np.full(4, _bracketed_root(roll_accel, -lim, lim, lo, hi, tol=1e-12))


def _bracketed_root(f, a: float, b: float, fa: float, fb: float, *, tol: float) -> float:
    """x in [a, b] with f(x) = 0 to tol (absolute and relative), fa = f(a), fb = f(b) of
    opposite signs: regula falsi, an end kept twice has its value halved (Illinois); as fast
    as brentq on a rig trim (7 calls, 8; roots 2e-13 apart) without scipy.optimize (0.2 s)."""
    if fa == 0.0 or fb == 0.0:
        return a if fa == 0.0 else b
    side = 0
    for _ in range(200):
        c = (fa * b - fb * a) / (fa - fb)
        fc = f(c)
        if fc == 0.0:
            return c
        if (fc > 0) == (fb > 0):
            b, fb = c, fc
            if side == -1:
                fa *= 0.5
            side = -1
        else:
            a, fa = c, fc
            if side == 1:
                fb *= 0.5
            side = 1
        if abs(b - a) <= tol * (1.0 + abs(c)):
            return c
    raise RuntimeError(f"no convergence in [{a}, {b}]")  # a bug: f must be continuous


# ---------------------------------------------------------------------------------------
# the audit
# ---------------------------------------------------------------------------------------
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
