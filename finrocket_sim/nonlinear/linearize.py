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

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import mujoco
import numpy as np

from finrocket_sim.core.key_reader import shortest_text
from finrocket_sim.linear.discrete import zoh
from finrocket_sim.linear.model import CHANNELS, STATE_NAMES, SisoChannel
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


#: largest |theta| of an operating point [rad]: the 3-2-1 Euler kinematics are singular at
#: theta = +-90 deg (gimbal lock: the roll and yaw axes align, tan and 1/cos theta blow
#: up); a degree short of it the finite differences (a step of at most 0.01 rad, 0.57 deg)
#: stay clear of the lock, where 1/cos theta is at most 134
THETA_LIMIT = np.radians(89.0)


def operating_point_problem(p: Params, config: str, euler, command) -> tuple[str, str] | None:
    """What is wrong with an operating point, as (``euler`` or ``command``, the problem
    with the allowed range in degrees), or None: theta short of the gimbal lock
    (`THETA_LIMIT`), the fin commands within the servo's range and, in ``rig``, pitch and
    yaw within the gimbal's travel (the joints' limits there)."""
    euler = np.asarray(euler, dtype=float)
    command = np.asarray(command, dtype=float)
    if euler.shape != (3,) or command.shape != (4,):
        return ("euler" if euler.shape != (3,) else "command",
                "must be 3 angles (phi, theta, psi) and 4 fin commands")
    if not (np.all(np.isfinite(euler)) and np.all(np.isfinite(command))):
        return ("euler" if not np.all(np.isfinite(euler)) else "command",
                "must be finite numbers")
    theta = float(euler[1])
    if abs(theta) > THETA_LIMIT:
        return ("euler", f"theta {np.degrees(theta):g} deg is at or next to the 3-2-1 gimbal "
                         "lock (+-90 deg, where roll and yaw align); allowed: theta from "
                         f"{_degrees_range(THETA_LIMIT)}")
    lim = p.servo.deflection_range
    for i, c in enumerate(command, start=1):
        if abs(c) > lim:
            return ("command", f"fin {i} at {np.degrees(c):g} deg is beyond the servo range of "
                               f"preset {p.name}; allowed: {_degrees_range(lim)}")
    if config == "rig":
        g = p.gimbal
        for idx, travel, axis in ((1, g.pitch_limit, "pitch"), (2, g.yaw_limit, "yaw")):
            if abs(euler[idx]) > travel:
                return ("euler", f"{axis} {np.degrees(euler[idx]):g} deg is beyond the rig's "
                                 f"{axis} travel of preset {p.name}; allowed: "
                                 f"{_degrees_range(travel)}")
    return None


def _degrees_range(limit: float) -> str:
    """``-L to L deg`` of a symmetric limit [rad], L written so that it passes when typed
    back in degrees."""
    shown = shortest_text(math.degrees(limit), lambda v: math.radians(v) <= limit)
    return f"-{shown} to {shown} deg"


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
    ValueError for a point outside `operating_point_problem`'s ranges.
    """
    problem = operating_point_problem(p, config, euler, command)
    if problem is not None:
        raise ValueError(f"operating point: {problem[0]}: {problem[1]}")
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
