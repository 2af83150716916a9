"""The paper's analytic linear model: A (12x12) and B (12x4) of Eq. (42).

Rebuilt from Eqs. (36)-(41) with the corrections of docs/model.md (section 3):

- fin angles of attack (Eq. 35, with the rate terms divided by v_c)::

    a1 =  theta + ( zd - Lx thd + Ly phd)/v + d1     a2 =  psi + (-yd - Lx psd + Ly phd)/v + d2
    a3 = -theta + (-zd + Lx thd + Ly phd)/v + d3     a4 = -psi + ( yd + Lx psd + Ly phd)/v + d4

- F_f = S q C_la,f [0, a2 - a4, a3 - a1]
- M_f = S q C_la,f [-Ly sum(a), Lx (a1 - a3), Lx (a2 - a4)]
- F_b = q C_la,b [0, A_b (psi - yd/v) - L1 psd/v, -A_b (theta + zd/v) + L1 thd/v]
- M_b = q C_la,b [0, L1 (theta + zd/v) - L2 thd/v, L1 (psi - yd/v) - L2 psd/v]
- rdd = (F_b + F_f)/m, Phidd = J^-1 (M_b + M_f), and the rd-columns of the acceleration
  rows (A22, A42 of Eq. 44) are zero because the gimbal holds the CM still.

States are addressed by name, never by the paper's indices (its Eq. 46 contradicts Eq. 3).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from finrocket_sim.core.names import CHANNELS, INPUT_NAMES, STATE_NAMES, STATE_UNITS
from finrocket_sim.linear.discrete import zoh
from finrocket_sim.params.schema import Params

if TYPE_CHECKING:
    import control

__all__ = ["CHANNELS", "INPUT_NAMES", "STATE_NAMES", "STATE_UNITS", "LinearModel",
           "SisoChannel", "linear_model"]


S_ = {n: i for i, n in enumerate(STATE_NAMES)}


def body_area_moments(p: Params, n_strips: int | None = None) -> tuple[float, float, float]:
    """Planform area A_b [m^2], first and second area moments L1 [m^3], L2 [m^4] of the body.

    n_strips None: the paper's closed forms (Eqs. 28-29, 73-74) times L_wb, i.e. the limit
    of infinitely many strips. An integer: the midpoint sums over that many strips, exactly
    what the nonlinear plugin integrates (L1 is exact either way; L2 differs by
    L_wb L_hb dx^2 / 12, a 1/N^2 gap).
    """
    b = p.body
    if n_strips is None:
        ab = b.length * b.width
        l1 = b.width * 0.5 * b.length * (2 * b.x_nose - b.length)
        l2 = b.width * b.length * (b.length**2 - 3 * b.length * b.x_nose + 3 * b.x_nose**2) / 3
        return ab, l1, l2
    dx = b.length / n_strips
    xj = b.x_nose - (np.arange(n_strips) + 0.5) * dx
    aj = b.width * dx
    return float(aj * n_strips), float(np.sum(xj) * aj), float(np.sum(xj**2) * aj)


@dataclass(frozen=True, eq=False)  # arrays: equality would be ambiguous
class SisoChannel:
    """One input, one output: x' = A x + B u, y = C x + D u (dt None), or the same as a
    difference equation with sample time dt [s]. Plain numpy, so that margins, poles and
    step information need not import python-control (1.2 s of start-up, docs/performance.md).
    """

    A: np.ndarray  # (n, n)
    B: np.ndarray  # (n, 1)
    C: np.ndarray  # (1, n)
    D: np.ndarray  # (1, 1)
    dt: float | None = None
    input_name: str = "u"
    output_name: str = "y"
    state_names: tuple = ()
    name: str = "channel"

    def ss(self) -> control.StateSpace:
        """The same channel as a python-control StateSpace."""
        import control  # heavy (scipy.signal, matplotlib): only callers that want it pay

        return control.ss(self.A, self.B, self.C, self.D, 0 if self.dt is None else self.dt,
                          inputs=[self.input_name], outputs=[self.output_name],
                          states=list(self.state_names) or None, name=self.name)


@dataclass(frozen=True)
class LinearModel:
    """A continuous-time linear model in the paper's 12-state order.

    A: (12, 12) [1/s, 1/s^2]; B: (12, 4) [per rad of fin deflection].
    """

    A: np.ndarray
    B: np.ndarray
    speed: float
    state_names: tuple = STATE_NAMES
    input_names: tuple = INPUT_NAMES

    def ss(self) -> control.StateSpace:
        """The full model as a python-control StateSpace with named states and inputs."""
        import control  # heavy (scipy.signal, matplotlib): the analysis does without it

        return control.ss(self.A, self.B, np.eye(len(self.state_names)),
                          np.zeros((len(self.state_names), self.B.shape[1])),
                          states=list(self.state_names), inputs=list(self.input_names),
                          outputs=list(self.state_names), name="finrocket_linear")

    def siso_channel(self, axis: str, *, output: str = "angle") -> SisoChannel:
        """SISO channel of the paper's analysis: input u with delta = U_axis u, output the angle.

        The channel is reduced to the states the input reaches (the axis's angle and rate):
        on the full 12-state model python-control misses the DC phase crossover and its
        dcgain/step_info return NaN because of the uncontrollable translational states.
        output: ``angle`` or ``rate``.
        """
        pattern, angle, rate = CHANNELS[axis]
        if output not in ("angle", "rate"):
            raise ValueError(f"output must be 'angle' or 'rate', got {output!r}")
        keep = [S_[angle], S_[rate]]
        c = np.array([[1.0, 0.0]]) if output == "angle" else np.array([[0.0, 1.0]])
        name_out = angle if output == "angle" else rate
        if output == "rate" and not np.any(self.A[S_[rate], S_[angle]]):
            # roll: the angle does not feed back, the rate alone is the minimal channel
            keep, c = [S_[rate]], np.array([[1.0]])
        a = self.A[np.ix_(keep, keep)]
        b = (self.B @ pattern)[keep].reshape(-1, 1)
        _check_reduction(self.A, keep)
        return SisoChannel(A=a, B=b, C=c, D=np.zeros((1, 1)), input_name=f"U_{axis}",
                           output_name=name_out, state_names=tuple(STATE_NAMES[k] for k in keep),
                           name=f"{axis}_{output}")

    def channel(self, axis: str, *, output: str = "angle") -> control.StateSpace:
        """`siso_channel` as a python-control StateSpace named ``<axis>_<output>``."""
        return self.siso_channel(axis, output=output).ss()

    def discrete(self, dt: float) -> control.StateSpace:
        """Zero-order-hold discretisation with sample time dt [s]."""
        import control  # heavy (scipy.signal, matplotlib): the analysis does without it

        sys = self.ss()
        ad, bd = zoh(self.A, self.B, dt)
        return control.ss(ad, bd, sys.C, sys.D, dt, states=sys.state_labels,
                          inputs=sys.input_labels, outputs=sys.output_labels)


def _check_reduction(a: np.ndarray, keep: list[int]) -> None:
    """The kept states' dynamics must not depend on the dropped ones (exact reduction)."""
    others = [i for i in range(a.shape[0]) if i not in keep]
    if np.any(a[np.ix_(keep, others)] != 0.0):
        raise ValueError("this channel couples to dropped states; it cannot be reduced exactly")


def linear_model(p: Params, *, speed: float | None = None,
                 n_strips: int | None = None) -> LinearModel:
    """The analytic A, B of the paper for parameters p.

    speed: air speed [m/s] to linearise at (default p.air.speed).
    n_strips: body integration, see `body_area_moments`.
    """
    v = p.air.speed if speed is None else float(speed)
    if v <= 0:
        raise ValueError(f"air speed must be > 0 m/s, got {v}")
    q = 0.5 * p.air.density * v**2
    f = p.fins
    lx, ly = f.x_cp, f.r_cp
    kf = f.area * q * f.lift_slope  # fin lift per rad of local angle of attack [N/rad]
    kb = q * p.body.lift_slope
    ab, l1, l2 = body_area_moments(p, n_strips)
    m = p.mass
    j_inv = np.linalg.inv(p.inertia)

    n = len(STATE_NAMES)
    # force and moment Jacobians with respect to states (3 x 12) and inputs (3 x 4)
    df_dx = np.zeros((3, n))
    dm_dx = np.zeros((3, n))
    df_du = np.zeros((3, 4))
    dm_du = np.zeros((3, 4))
    th, ps = S_["theta"], S_["psi"]
    thd, psd, phd = S_["thetadot"], S_["psidot"], S_["phidot"]
    yd, zd = S_["ydot"], S_["zdot"]

    # lateral force F_y: fins (a2 - a4) and body
    df_dx[1, ps] = 2 * kf + kb * ab
    df_dx[1, psd] = -2 * kf * lx / v - kb * l1 / v
    df_dx[1, yd] = -2 * kf / v - kb * ab / v
    df_du[1] = [0.0, kf, 0.0, -kf]
    # normal force F_z: fins (a3 - a1) and body
    df_dx[2, th] = -2 * kf - kb * ab
    df_dx[2, thd] = 2 * kf * lx / v + kb * l1 / v
    df_dx[2, zd] = -2 * kf / v - kb * ab / v
    df_du[2] = [-kf, 0.0, kf, 0.0]
    # roll moment: -Ly kf sum(a) = -Ly kf (4 Ly phd / v + sum(d))
    dm_dx[0, phd] = -4 * ly**2 * kf / v
    dm_du[0] = [-ly * kf] * 4
    # pitch moment: Lx kf (a1 - a3) + body
    dm_dx[1, th] = 2 * lx * kf + kb * l1
    dm_dx[1, thd] = -2 * lx**2 * kf / v - kb * l2 / v
    dm_dx[1, zd] = 2 * lx * kf / v + kb * l1 / v
    dm_du[1] = [lx * kf, 0.0, -lx * kf, 0.0]
    # yaw moment: Lx kf (a2 - a4) + body
    dm_dx[2, ps] = 2 * lx * kf + kb * l1
    dm_dx[2, psd] = -2 * lx**2 * kf / v - kb * l2 / v
    dm_dx[2, yd] = -2 * lx * kf / v - kb * l1 / v
    dm_du[2] = [0.0, lx * kf, 0.0, -lx * kf]

    # Eq. (44): the gimbal holds the CM, so the rd columns of the acceleration rows vanish
    for k in (S_["xdot"], yd, zd):
        df_dx[:, k] = 0.0
        dm_dx[:, k] = 0.0

    a = np.zeros((n, n))
    b = np.zeros((n, 4))
    for pos, vel in (("x", "xdot"), ("y", "ydot"), ("z", "zdot"),
                     ("phi", "phidot"), ("theta", "thetadot"), ("psi", "psidot")):
        a[S_[pos], S_[vel]] = 1.0
    acc_r = [S_["xdot"], yd, zd]
    acc_phi = [phd, thd, psd]
    a[acc_r] = df_dx / m
    b[acc_r] = df_du / m
    a[acc_phi] = j_inv @ dm_dx
    b[acc_phi] = j_inv @ dm_du
    return LinearModel(A=a, B=b, speed=v)
