"""The controller interface: one object that steps unchanged on every plant.

A `Controller` runs at its own rate (period `dt`, a whole multiple of the plant's physics
step) and is called once per sample::

    fins = controller.update(measurement, {"theta": 0.17})   # -> (4,) fin commands [rad]

measurement: what the rig gives, ``MEASUREMENT_NAMES`` = IMU attitude (phi, theta, psi)
[rad] as 3-2-1 angles and IMU body rates (p, q, r) [rad/s]; extra columns (measured fin
angles) are accepted and ignored by the shipped laws. References are named
(``REFERENCE_NAMES``: theta, psi, and phi or phidot, whichever the controller tracks);
a reference left out is 0.

Batched: a (N, nmeas) measurement and references of shape (N,) (or scalars) step N
independent loops at once and return (N, 4); `reset(batch=N)` (or the first update)
fixes N.

What the wrapper does, once for every law, in this order:

1. measurement conditioning: roll unwrapped across samples (the IMU wraps it to +-pi);
   body rates to Euler rates with the exact 3-2-1 kinematics, giving the attitude state
   y = (phi, theta, psi, phidot, thetadot, psidot) the laws see;
2. the law (a `LinearLaw`) computes channel commands U = (U_theta, U_psi, U_phi) about
   the gimbal axes from y, the references and the commands still in the delay line;
3. saturation: U clipped per channel (``channel_limits``), rotated into body axes by the
   measured roll (``resolve_roll``, `finrocket_sim.control.mixing.resolve`), mixed to fins
   and clipped per fin (``fin_limit``);
4. anti-windup by clamping: an integrator state keeps its value for this sample when its
   increment would drive a saturated channel or fin further past its limit;
5. computation delay: the fin command computed now is applied ``delay`` samples later
   (default one sample: what a loop that reads, computes and writes at the next tick
   gives). The law is told the commands in the delay line, so an LQR can be designed
   with the delay in its model. On a real rig whose own loop already adds the delay,
   use ``delay: 0``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import control
import numpy as np

from finrocket_sim.control import mixing
from finrocket_sim.core.errors import UserError
from finrocket_sim.core.key_reader import KeyReader
from finrocket_sim.core.linalg import rows_times

#: columns of a measurement row (extra columns after these are allowed)
MEASUREMENT_NAMES = ("phi", "theta", "psi", "p", "q", "r")
#: the attitude state every law sees
ATTITUDE_NAMES = ("phi", "theta", "psi", "phidot", "thetadot", "psidot")
#: names a reference may have
REFERENCE_NAMES = ("theta", "psi", "phi", "phidot")
#: roll modes: what the roll channel tracks
ROLL_MODES = {"rate": "phidot", "angle": "phi"}


class ControllerError(UserError, ValueError):
    """A controller that cannot be built or run as asked; the message says the fix."""


# ---------------------------------------------------------------------------------------
def euler_rates_from_body(euler: np.ndarray, body_rates: np.ndarray) -> np.ndarray:
    """(..., 3) Euler rates (phidot, thetadot, psidot) of 3-2-1 angles from body rates (p, q, r).

    phidot = p + (q sin phi + r cos phi) tan theta, thetadot = q cos phi - r sin phi,
    psidot = (q sin phi + r cos phi) / cos theta.
    """
    phi, theta = euler[..., 0], euler[..., 1]
    p, q, r = body_rates[..., 0], body_rates[..., 1], body_rates[..., 2]
    s, c = np.sin(phi), np.cos(phi)
    qr = q * s + r * c
    return np.stack([p + qr * np.tan(theta), q * c - r * s, qr / np.cos(theta)], axis=-1)


def body_rates_from_euler(euler: np.ndarray, euler_rates: np.ndarray) -> np.ndarray:
    """(..., 3) body rates (p, q, r) of 3-2-1 Euler angles and their rates (the inverse)."""
    phi, theta = euler[..., 0], euler[..., 1]
    dphi, dtheta, dpsi = euler_rates[..., 0], euler_rates[..., 1], euler_rates[..., 2]
    s, c = np.sin(phi), np.cos(phi)
    ct, st = np.cos(theta), np.sin(theta)
    return np.stack([dphi - dpsi * st, dtheta * c + dpsi * ct * s,
                     -dtheta * s + dpsi * ct * c], axis=-1)


def _wrap(a: np.ndarray) -> np.ndarray:
    return (a + np.pi) % (2 * np.pi) - np.pi


# ---------------------------------------------------------------------------------------
@dataclass(frozen=True)
class LinearLaw:
    """A discrete linear control law, as every shipped controller reduces to.

    x[k+1] = A x[k] + B v[k],  U[k] = C x[k] + D v[k],  v = (y (6), r (3), pending (3 d))

    y: the attitude state (ATTITUDE_NAMES); r: (r_theta, r_psi, r_roll), r_roll being phi
    or phidot by ``roll_mode``; pending: the channel commands computed in the last d
    samples and not yet applied, oldest first (pending[0] is being applied now).
    integrators: indices of the states that integrate a tracking error (anti-windup
    clamps these). dt [s]; delay d [samples].
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    dt: float
    delay: int
    roll_mode: str
    integrators: tuple = ()
    state_names: tuple = ()
    kind: str = "linear"

    def __post_init__(self):
        nx = self.A.shape[0]
        nv = 6 + 3 + 3 * self.delay
        shapes = {"A": (nx, nx), "B": (nx, nv), "C": (3, nx), "D": (3, nv)}
        for name, shape in shapes.items():
            got = np.shape(getattr(self, name))
            if got != shape:
                raise ValueError(f"LinearLaw.{name} has shape {got}, expected {shape}")
        if self.roll_mode not in ROLL_MODES:
            raise ValueError(f"roll_mode must be one of {', '.join(ROLL_MODES)}")

    @property
    def nx(self) -> int:
        return self.A.shape[0]

    @cached_property
    def step_matrix(self) -> np.ndarray:
        """(3 + nx, nx + nv) [[C, D], [A, B]]: (U, x[k+1]) = step_matrix (x[k], v[k])."""
        return np.block([[self.C, self.D], [self.A, self.B]])

    @property
    def reference_names(self) -> tuple:
        return ("theta", "psi", ROLL_MODES[self.roll_mode])

    def lti(self) -> control.StateSpace:
        """The controller with its delay line as one discrete system: inputs (y, r), output
        the channel command applied now. States: the law's, then the delay line."""
        d, nx = self.delay, self.nx
        by, br, bp = self.B[:, :6], self.B[:, 6:9], self.B[:, 9:]
        dy, dr, dp = self.D[:, :6], self.D[:, 6:9], self.D[:, 9:]
        if d == 0:
            a, b = self.A, np.hstack([by, br])
            c, dd = self.C, np.hstack([dy, dr])
        else:
            npd = 3 * d
            shift = np.eye(npd, k=3)  # pending[i] <- pending[i + 1]
            push = np.zeros((npd, 3))
            push[-3:] = np.eye(3)  # the new command enters last
            a = np.block([[self.A, bp], [push @ self.C, shift + push @ dp]])
            b = np.vstack([np.hstack([by, br]), push @ np.hstack([dy, dr])])
            c = np.hstack([np.zeros((3, nx)), np.eye(3, npd)])
            dd = np.zeros((3, 9))
        names = list(self.state_names) or [f"x{i}" for i in range(nx)]
        names += [f"pending{i}_{n}" for i in range(d) for n in mixing.COMMAND_NAMES]
        return control.ss(a, b, c, dd, self.dt, states=names,
                          inputs=[*ATTITUDE_NAMES, *(f"ref_{n}" for n in self.reference_names)],
                          outputs=list(mixing.COMMAND_NAMES), name=self.kind)


# ---------------------------------------------------------------------------------------
class Controller:
    """A `LinearLaw` behind the measurement, saturation, anti-windup and delay steps.

    The rig's closed loops step it inside the engine (`engine_side`: the same steps in C,
    src/plugins/controller.c, `finrocket_sim.runs.engine_loop`), other plants sample by
    sample through `update`.

    fin_limit: per-fin command limit [rad] (None: none); channel_limits: (3,) limits of
    U_theta, U_psi, U_phi [rad] (None entries: none); resolve_roll: rotate the pitch and
    yaw commands into body axes by the measured roll (needed once the rocket rolls);
    resolver_lead: resolve by the roll angle predicted for when the command has acted,
    phi + phidot lag with lag = (delay + 1) dt (`resolver_lead_s`, docs/spin.md).
    """

    def __init__(self, law: LinearLaw, *, fin_limit: float | None = None,
                 channel_limits=None, resolve_roll: bool = False,
                 resolver_lead: bool = False, name: str = ""):
        self.law = law
        self.name = name or law.kind
        self.fin_limit = math.inf if fin_limit is None else float(fin_limit)
        lim = (None, None, None) if channel_limits is None else tuple(channel_limits)
        self.channel_limits = np.array([math.inf if v is None else float(v) for v in lim])
        self.resolve_roll = bool(resolve_roll)
        if resolver_lead and not self.resolve_roll:
            raise ControllerError(f"controller '{self.name}': resolver_lead needs "
                                  "resolve_roll: true (it leads the roll resolution)")
        self.resolver_lead = bool(resolver_lead)
        self.reset()

    @property
    def resolver_lead_s(self) -> float:
        """[s] how far ahead the resolver predicts the roll angle: (delay + 1) periods
        with ``resolver_lead`` (from the sample's measurement to the end of the sample in
        which its command has acted), else 0."""
        return (self.law.delay + 1) * self.law.dt if self.resolver_lead else 0.0

    #: the engine-side loop steps this law (a subclass that changes `update` must say False)
    engine_side = True

    # --- timing ------------------------------------------------------------------------
    @property
    def dt(self) -> float:
        """Controller period [s]."""
        return self.law.dt

    @property
    def rate_hz(self) -> float:
        return 1.0 / self.law.dt

    @property
    def delay(self) -> int:
        return self.law.delay

    def steps_per_sample(self, physics_step: float) -> int:
        """Physics steps per controller sample; ControllerError unless a whole number."""
        return KeyReader(None, ControllerError).whole_steps(
            self.dt, physics_step, key=f"controller '{self.name}'", rate=True, unit="ms")

    # --- state -------------------------------------------------------------------------
    def reset(self, batch: int | None = None) -> None:
        """Clear the law's states, the delay line (zeros) and the roll unwrapping.

        batch: number of loops stepped at once (None: a single loop, or fixed by the first
        update's measurement shape)."""
        self._batch = batch
        self._x = None
        if batch is not None:
            self._allocate(batch)

    def _allocate(self, n: int) -> None:
        d = self.law.delay
        self._batch = n
        self._x = np.zeros((n, self.law.nx))
        self._pending = np.zeros((n, d, 3))
        self._pending_fins = np.zeros((n, d, 4))
        self._phi = None
        self.last = {}

    # --- stepping ----------------------------------------------------------------------
    @property
    def reference_names(self) -> tuple:
        """The references the controller tracks, in the order its law reads them."""
        return self.law.reference_names

    def check_references(self, refs) -> None:
        """ControllerError unless every named reference is one the controller tracks."""
        names = self.reference_names
        bad = [k for k in refs if k not in names]
        if bad:
            raise ControllerError(
                f"controller '{self.name}' tracks {', '.join(names)}; it has no reference "
                f"{', '.join(bad)} (roll mode '{self.law.roll_mode}')")

    def _references(self, refs: dict | None, n: int) -> np.ndarray:
        names = self.law.reference_names
        refs = {} if refs is None else refs
        self.check_references(refs)
        r = np.zeros((n, 3))
        for i, k in enumerate(names):
            if k in refs:
                r[:, i] = np.broadcast_to(np.asarray(refs[k], dtype=float), (n,))
        return r

    def attitude(self, meas: np.ndarray) -> np.ndarray:
        """(N, 6) attitude state of a (N, nmeas) measurement; advances the roll unwrapping."""
        euler = meas[:, 0:3].copy()
        if self._phi is not None:
            euler[:, 0] = self._phi + _wrap(euler[:, 0] - self._phi)
        self._phi = euler[:, 0].copy()
        return np.hstack([euler, euler_rates_from_body(euler, meas[:, 3:6])])

    def update(self, measurement, references: dict | None = None) -> np.ndarray:
        """One controller sample: the fin commands (4,) or (N, 4) [rad] to hold until the next.

        Diagnostics of the sample are left in ``self.last``: ``U`` the channel commands
        computed now (before saturation), ``U_applied`` the (saturated) ones being applied
        now, ``y`` the attitude state, ``r`` the references, ``frozen`` the clamped
        integrators, ``roll`` the angle the commands computed now were resolved by.
        """
        meas = np.asarray(measurement, dtype=float)
        single = meas.ndim == 1
        meas = np.atleast_2d(meas)
        if meas.shape[1] < len(MEASUREMENT_NAMES):
            raise ValueError(f"a measurement row has {meas.shape[1]} columns; it needs at least "
                             f"{', '.join(MEASUREMENT_NAMES)}")
        n = meas.shape[0]
        if self._x is None:
            self._allocate(n)
        elif n != self._batch:
            raise ValueError(f"measurement batch {n} differs from the controller's "
                             f"{self._batch}; call reset(batch={n}) first")
        law = self.law
        y = self.attitude(meas)
        r = self._references(references, n)
        v = np.hstack([y, r, self._pending.reshape(n, -1)])
        x = self._x
        # the law's outputs and next states in one product, the same bits at any batch size
        out = rows_times(np.hstack([x, v]), law.step_matrix)
        u, x_next = out[:, :3], out[:, 3:]

        # saturation: channels, roll resolution, fins
        u_ch = np.clip(u, -self.channel_limits, self.channel_limits)
        phi = y[:, 0] if self.resolve_roll else np.zeros(n)
        if self.resolver_lead:  # the roll angle predicted for when the command has acted
            phi = y[:, 0] + y[:, 3] * self.resolver_lead_s
        fins_raw = mixing.mix(mixing.resolve(u_ch, phi))
        fins = np.clip(fins_raw, -self.fin_limit, self.fin_limit)
        u_sat = mixing.resolve(mixing.unmix(fins), -phi)

        # anti-windup: clamp integrators that would push a saturated output further
        x_new = x_next
        frozen = np.zeros((n, len(law.integrators)), dtype=bool)
        if law.integrators:  # all integrators at once: (N, integrator, channel or fin)
            ints = list(law.integrators)
            du = (x_new[:, ints] - x[:, ints])[:, :, None] * law.C[:, ints].T[None]
            dfin = mixing.mix(mixing.resolve(du, phi[:, None]))
            frozen = (np.any(du * np.sign(u - u_ch)[:, None, :] > 0, axis=2)
                      | np.any(dfin * np.sign(fins_raw - fins)[:, None, :] > 0, axis=2))
            x_new[:, ints] = np.where(frozen, x[:, ints], x_new[:, ints])
        self._x = x_new

        # delay line
        if law.delay == 0:
            applied, u_applied = fins, u_sat
        else:
            applied = self._pending_fins[:, 0].copy()
            u_applied = self._pending[:, 0].copy()
            self._pending = np.concatenate([self._pending[:, 1:], u_sat[:, None]], axis=1)
            self._pending_fins = np.concatenate([self._pending_fins[:, 1:], fins[:, None]],
                                                axis=1)
        self.last = {"U": u, "U_applied": u_applied, "y": y, "r": r, "frozen": frozen,
                     "roll": phi}
        return applied[0] if single else applied

    @property
    def state(self) -> np.ndarray | None:
        """(N, nx) the law's states now (None before the first update)."""
        return None if self._x is None else self._x.copy()
