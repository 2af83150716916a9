"""Discrete LQR with integral action, designed at the controller rate on the paper's model.

Design model (all in channel coordinates U = (U_theta, U_psi, U_phi), mixed by
`finrocket_sim.control.mixing`):

- the plant: the attitude states of `finrocket_sim.linear.model.linear_model` (theta,
  psi, phidot, their rates; phi too when roll tracks the angle; the translation states
  feed nothing back and are dropped exactly), its B times the mixing matrix;
- optionally the servo between command and fin, identical on every fin so that it
  commutes with the mixing: ``first_order`` (time constant tau) or ``params`` (the
  preset's position servo: J delta'' = kp (u - delta) - kv delta', J = armature plus the
  fin plate's inertia about its hinge);
- zero-order hold at the controller period (`finrocket_sim.linear.discrete.zoh`);
- the computation delay: d samples of delay line, the command being applied now
  (pending[0]) is an input state of the plant;
- integrators z[k+1] = z[k] + dt (y_t[k] - r[k]) of the tracked outputs y_t = (theta,
  psi, phi or phidot).

K = control.dlqr(A_aug, B_aug, Q, R) on X = (plant, servo, pending, z). Weights follow
Bryson's rule: Q_ii = 1 / (largest acceptable value of state i)^2 for the states named,
0 for the others; R_jj = 1 / (largest acceptable U_j)^2.

The law: servo states are not measured, the controller runs the servo model on its own
commands; with feedforward the steady state (x_s, u_s) of a reference is solved from the
continuous design model and U = u_s - K (X - X_s), so that the integrators only correct
the model's errors.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import control
import numpy as np

from finrocket_sim.control import mixing
from finrocket_sim.control.interface import ATTITUDE_NAMES, ROLL_MODES, ControllerError, LinearLaw
from finrocket_sim.core.names import STATE_NAMES
from finrocket_sim.linear.discrete import zoh
from finrocket_sim.linear.model import linear_model
from finrocket_sim.params.schema import Params

SERVO_MODELS = ("none", "first_order", "params")
_S = {n: i for i, n in enumerate(STATE_NAMES)}


@dataclass(frozen=True)
class LQRSpec:
    """What an LQR design needs besides the preset (SI units).

    max_state: state name -> largest acceptable value (plant states by ATTITUDE_NAMES,
    integrators ``int_theta``, ``int_psi``, ``int_phi`` or ``int_phidot``); max_input:
    ``U_theta``, ``U_psi``, ``U_phi`` -> largest acceptable command [rad].
    """

    dt: float
    delay: int = 1
    roll_mode: str = "rate"
    servo: str = "none"
    servo_time_constant: float | None = None
    feedforward: bool = True
    max_state: dict = field(default_factory=dict)
    max_input: dict = field(default_factory=dict)


def plant_states(roll_mode: str) -> tuple:
    """The attitude states the design keeps (phi only when the roll angle is tracked)."""
    if roll_mode == "angle":
        return ATTITUDE_NAMES
    return tuple(n for n in ATTITUDE_NAMES if n != "phi")


def tracked_states(roll_mode: str) -> tuple:
    return ("theta", "psi", ROLL_MODES[roll_mode])


def servo_model(p: Params, spec: LQRSpec) -> tuple[np.ndarray, np.ndarray, np.ndarray, tuple]:
    """(A_s, B_s, C_s, names) of the channel servo: 3 identical servos, fin angle = C_s x_s."""
    if spec.servo == "none":
        return np.zeros((0, 0)), np.zeros((0, 3)), np.zeros((3, 0)), ()
    if spec.servo == "first_order":
        tau = spec.servo_time_constant
        if tau is None or tau <= 0:
            raise ControllerError("servo 'first_order' needs a servo_time_constant > 0")
        a1, b1, c1 = np.array([[-1 / tau]]), np.array([[1 / tau]]), np.array([[1.0]])
        names1 = ("delta",)
    elif spec.servo == "params":
        s, f = p.servo, p.fins
        j = s.armature + f.mass * f.chord**2 / 12
        a1 = np.array([[0.0, 1.0], [-s.kp / j, -s.kv / j]])
        b1, c1 = np.array([[0.0], [s.kp / j]]), np.array([[1.0, 0.0]])
        names1 = ("delta", "deltadot")
    else:
        raise ControllerError(f"servo must be one of {', '.join(SERVO_MODELS)}, "
                              f"got {spec.servo!r}")
    eye = np.eye(3)
    names = tuple(f"servo_{n}_{c}" for c in mixing.COMMAND_NAMES for n in names1)
    return np.kron(eye, a1), np.kron(eye, b1), np.kron(eye, c1), names


@dataclass(frozen=True)
class LQRDesign:
    """The design: continuous model, augmented discrete model, weights, gain, law."""

    state_names: tuple  # of the continuous design model: plant then servo
    A_c: np.ndarray
    B_c: np.ndarray
    A_aug: np.ndarray
    B_aug: np.ndarray
    Q: np.ndarray
    R: np.ndarray
    K: np.ndarray
    aug_names: tuple
    law: LinearLaw


def continuous_model(p: Params, spec: LQRSpec):
    """(A_c, B_c, names, n_plant): the continuous design model, input the servo command."""
    model = linear_model(p)
    keep = [_S[n] for n in plant_states(spec.roll_mode)]
    others = [i for i in range(len(STATE_NAMES)) if i not in keep]
    if np.any(model.A[np.ix_(keep, others)] != 0.0):
        raise ControllerError("the attitude states couple to the dropped translation states: "
                              "this preset cannot be reduced for the LQR design")
    a_p = model.A[np.ix_(keep, keep)]
    b_p = model.B[keep] @ mixing.MIX
    a_s, b_s, c_s, s_names = servo_model(p, spec)
    n_p, n_s = len(keep), a_s.shape[0]
    if n_s == 0:
        return a_p, b_p, plant_states(spec.roll_mode), n_p
    a = np.block([[a_p, b_p @ c_s], [np.zeros((n_s, n_p)), a_s]])
    b = np.vstack([np.zeros((n_p, 3)), b_s])
    return a, b, plant_states(spec.roll_mode) + s_names, n_p


def augmented_model(a_c, b_c, names, spec: LQRSpec):
    """(A_aug, B_aug, aug_names) of X = (design states, pending (3 d), z (3)), input U."""
    dt, d = spec.dt, spec.delay
    ad, bd = zoh(a_c, b_c, dt)
    n = a_c.shape[0]
    ct = np.zeros((3, n))
    for i, t in enumerate(tracked_states(spec.roll_mode)):
        ct[i, names.index(t)] = 1.0
    npd = 3 * d
    na = n + npd + 3
    a = np.zeros((na, na))
    b = np.zeros((na, 3))
    a[:n, :n] = ad
    if d == 0:
        b[:n] = bd
    else:
        a[:n, n:n + 3] = bd  # pending[0] is applied now
        a[n:n + npd, n:n + npd] = np.eye(npd, k=3)
        b[n + npd - 3:n + npd] = np.eye(3)
    a[n + npd:, :n] = dt * ct
    a[n + npd:, n + npd:] = np.eye(3)
    aug = (*names, *(f"pending{i}_{c}" for i in range(d) for c in mixing.COMMAND_NAMES),
           *(f"int_{t}" for t in tracked_states(spec.roll_mode)))
    return a, b, aug, ct


def weights(aug_names, spec: LQRSpec) -> tuple[np.ndarray, np.ndarray]:
    """Bryson's-rule Q and R (see module docstring); ControllerError for unknown names."""
    q = np.zeros(len(aug_names))
    for name, vmax in spec.max_state.items():
        if name not in aug_names:
            raise ControllerError(f"no LQR state '{name}' to weight; the states are "
                                  f"{', '.join(n for n in aug_names if not n.startswith('p'))}")
        q[aug_names.index(name)] = 1.0 / vmax**2
    missing = [c for c in mixing.COMMAND_NAMES if c not in spec.max_input]
    if missing:
        raise ControllerError(f"LQR max_input needs {', '.join(missing)}")
    unknown = [c for c in spec.max_input if c not in mixing.COMMAND_NAMES]
    if unknown:
        raise ControllerError(f"no LQR input {', '.join(unknown)}; the inputs are "
                              f"{', '.join(mixing.COMMAND_NAMES)}")
    r = np.array([1.0 / spec.max_input[c]**2 for c in mixing.COMMAND_NAMES])
    return np.diag(q), np.diag(r)


def steady_state(a_c, b_c, ct) -> tuple[np.ndarray, np.ndarray]:
    """(N_x, N_u): the continuous equilibrium x_s = N_x r, u_s = N_u r with C_t x_s = r."""
    n = a_c.shape[0]
    big = np.block([[a_c, b_c], [ct, np.zeros((3, 3))]])
    rhs = np.vstack([np.zeros((n, 3)), np.eye(3)])
    sol = np.linalg.solve(big, rhs)
    return sol[:n], sol[n:]


def design_lqr(p: Params, spec: LQRSpec) -> LQRDesign:
    """The LQR gain and its law (module docstring)."""
    if spec.roll_mode not in ROLL_MODES:
        raise ControllerError(f"roll must be one of {', '.join(ROLL_MODES)}")
    a_c, b_c, names, n_p = continuous_model(p, spec)
    a_aug, b_aug, aug_names, ct = augmented_model(a_c, b_c, names, spec)
    q, r = weights(aug_names, spec)
    try:
        k, _, _ = control.dlqr(a_aug, b_aug, q, r)
    except (ValueError, np.linalg.LinAlgError, control.ControlArgument) as exc:
        raise ControllerError(f"the LQR design failed ({exc}); weight every integrator "
                              "(int_*) and the unstable or marginal states") from None
    k = np.asarray(k)
    n, d = a_c.shape[0], spec.delay
    kx, kp, kz = k[:, :n], k[:, n:n + 3 * d], k[:, n + 3 * d:]
    if spec.feedforward:
        nx, nu = steady_state(a_c, b_c, ct)
    else:
        nx, nu = ct.T.copy(), np.zeros((3, 3))
    law = _law(a_c, b_c, names, n_p, spec, kx, kp, kz, nx, nu, ct)
    return LQRDesign(state_names=names, A_c=a_c, B_c=b_c, A_aug=a_aug, B_aug=b_aug, Q=q, R=r,
                     K=k, aug_names=aug_names, law=law)


def _law(a_c, b_c, names, n_p, spec, kx, kp, kz, nx, nu, ct) -> LinearLaw:
    """The law U = u_s - K (X - X_s) as a LinearLaw with states (servo model, z)."""
    dt, d = spec.dt, spec.delay
    n = a_c.shape[0]
    n_s = n - n_p
    sel = np.zeros((n_p, 6))  # measured plant states from the attitude state y
    for i, name in enumerate(names[:n_p]):
        sel[i, ATTITUDE_NAMES.index(name)] = 1.0
    kxm, kxs = kx[:, :n_p], kx[:, n_p:]
    nu_rep = np.tile(nu, (d, 1))
    # output U = C x + D (y, r, pending), law state x = (servo, z)
    c = np.hstack([-kxs, -kz])
    d_y = -kxm @ sel
    d_r = nu + kx @ nx + kp @ nu_rep
    d_p = -kp
    dmat = np.hstack([d_y, d_r, d_p])
    nv = dmat.shape[1]
    a = np.zeros((n_s + 3, n_s + 3))
    b = np.zeros((n_s + 3, nv))
    if n_s:
        asd, bsd = zoh(a_c[n_p:, n_p:], b_c[n_p:], dt)
        a[:n_s, :n_s] = asd
        if d == 0:  # the servo model is driven by the command computed now
            a[:n_s] += bsd @ c
            b[:n_s] = bsd @ dmat
        else:  # ... or by the one being applied now, pending[0]
            b[:n_s, 9:12] = bsd
    # z[k+1] = z[k] + dt (y_t - r): the tracked states are measured plant states
    a[n_s:, n_s:] = np.eye(3)
    b[n_s:, :6] = dt * ct[:, :n_p] @ sel
    b[n_s:, 6:9] = -dt * np.eye(3)
    state_names = (*names[n_p:], *(f"int_{t}" for t in tracked_states(spec.roll_mode)))
    return LinearLaw(A=a, B=b, C=c, D=dmat, dt=dt, delay=d, roll_mode=spec.roll_mode,
                     integrators=tuple(range(n_s, n_s + 3)), state_names=state_names,
                     kind="lqr")
