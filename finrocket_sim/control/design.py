"""Design analysis of a controller on a linear plant: margins at the plant input.

The plant is sampled at the controller period with a zero-order hold; the controller is
its `LinearLaw` with the delay line (`LinearLaw.lti`); saturation is not part of a linear
analysis. Plants (`plant_model`):

- ``analytic``: the paper's model (`finrocket_sim.linear.model.linear_model`), attitude
  states only (the translation states feed nothing back);
- ``rig``: the finite-difference model of the MuJoCo rig in ``rig``
  (`finrocket_sim.nonlinear.linearize.linearize`): servo states included, input the servo
  command, dry friction off (it has no small-signal linearization).

Loop-at-a-time margins: channel c is broken at the plant input with the other two loops
closed; L_c is minus the transfer from the plant input c to the controller's output c, so
that the closed loop is L/(1 + L) (python-control's convention). PM, GM and crossovers are
`control.stability_margins` of L_c's frequency response on `frequency_grid` (the
PM of the crossover nearest -1, the GM nearest 0 dB over all phase crossovers),
the delay margin is PM / w_c.

Disk margins at the plant input (balanced, skew 0): alpha = 1 / max_w mu(S - I/2), S the
input sensitivity (I + L_in)^-1, for simultaneous independent perturbations of the three
channels. python-control's `disk_margins` needs slycot for MIMO loops; here mu is the
D-scaled upper bound min_D sigma_max(D M D^-1), which equals mu for three scalar complex
blocks. Per loop, `control.disk_margins` of L_c is reported too.
"""

from __future__ import annotations

import math
import warnings

import control
import numpy as np
from scipy.optimize import minimize

from finrocket_sim.control import mixing
from finrocket_sim.control.interface import ATTITUDE_NAMES, Controller, ControllerError
from finrocket_sim.core.names import STATE_NAMES
from finrocket_sim.core.step_figures import step_figures
from finrocket_sim.linear.discrete import zoh
from finrocket_sim.linear.model import linear_model
from finrocket_sim.params.schema import Params

PLANTS = ("analytic", "rig")


# ---------------------------------------------------------------------------------------
def plant_model(p: Params, plant: str, *, roll_mode: str = "rate", roll_rate: float = 0.0):
    """(A, B, C, state_names) of a continuous plant: input U (3), output the attitude y (6).

    The roll angle is kept only when the roll loop tracks it (it feeds nothing back).
    roll_rate [rad/s]: the plant about a steady spin at that rate, linearized at roll
    angle 0 (`finrocket_sim.control.spin` says what the spin adds and in which frame the
    sampled loop is then time-invariant). ``analytic``: the paper's model with the
    gyroscopic coupling of the preset's inertia added, thetaddot += -(J_xx p / J_yy)
    psidot, psiddot += (J_xx p / J_zz) thetadot (Euler's equations in gimbal angles at
    roll angle 0); ``rig``: linearized at that roll rate with the fins at the common
    deflection that holds it (`trim_roll_rate`).
    """
    if plant == "analytic":
        model = linear_model(p)
        a_full, b_full, names = model.A.copy(), model.B, STATE_NAMES
        if roll_rate != 0.0:
            j = p.inertia
            th, ps = STATE_NAMES.index("thetadot"), STATE_NAMES.index("psidot")
            a_full[th, ps] -= j[0, 0] * roll_rate / j[1, 1]
            a_full[ps, th] += j[0, 0] * roll_rate / j[2, 2]
    elif plant == "rig":
        # heavy (builds the MuJoCo model): only when the rig plant is asked for
        from finrocket_sim.nonlinear.linearize import linearize, trim_roll_rate
        if roll_rate == 0.0:
            lin = linearize(p, "rig")
        else:
            lin = linearize(p, "rig", euler_rates=(roll_rate, 0.0, 0.0),
                            command=trim_roll_rate(p, "rig", roll_rate))
        a_full, b_full, names = lin.A, lin.B, lin.state_names
    else:
        raise ValueError(f"plant must be one of {', '.join(PLANTS)}, got {plant!r}")
    drop = {"x", "y", "z", "xdot", "ydot", "zdot"}
    if roll_mode != "angle":
        drop.add("phi")
    keep = [i for i, n in enumerate(names) if n not in drop]
    # the gimbal holds the CM (rd = 0 from rest): the positions stay 0 whatever their
    # columns say (about a spin, the centrifugal couple of an off-centre CM)
    others = [i for i in range(len(names)) if i not in keep and names[i] not in "xyz"]
    # finite differences leave round-off where the analytic model has structural zeros
    scale = np.abs(a_full[np.ix_(keep, keep)]).max()
    if others and np.abs(a_full[np.ix_(keep, others)]).max() > 1e-9 * scale:
        raise ValueError(f"{plant} plant: the attitude states depend on dropped states")
    a = a_full[np.ix_(keep, keep)]
    b = b_full[keep] @ mixing.MIX
    kept = [names[i] for i in keep]
    c = np.zeros((6, len(keep)))
    for i, n in enumerate(ATTITUDE_NAMES):
        if n in kept:
            c[i, kept.index(n)] = 1.0
    return a, b, c, tuple(kept)


def _loops(pd: control.StateSpace, k: control.StateSpace):
    """(M, Bbig, Cw, Br): X = (plant, controller) with the plant input u_in free:
    X+ = M X + Bbig u_in (+ Br r), controller output w = Cw X (+ Dr r)."""
    ap, bp, cp = (np.asarray(m) for m in (pd.A, pd.B, pd.C))
    ak, bk, ck, dk = (np.asarray(m) for m in (k.A, k.B, k.C, k.D))
    bky, bkr, dky, dkr = bk[:, :6], bk[:, 6:], dk[:, :6], dk[:, 6:]
    npl, nk = ap.shape[0], ak.shape[0]
    m = np.block([[ap, np.zeros((npl, nk))], [bky @ cp, ak]])
    bbig = np.vstack([bp, np.zeros((nk, 3))])
    cw = np.hstack([dky @ cp, ck])
    br = np.vstack([np.zeros((npl, 3)), bkr])
    return m, bbig, cw, br, dkr


def broken_loop(pd: control.StateSpace, k: control.StateSpace, channel):
    """L_c: loop c broken at the plant input, the others closed (module docstring).

    channel: one channel index, or a sequence of them: then L (len x len) has those
    loops broken together and the rest closed."""
    m, bbig, cw, _, _ = _loops(pd, k)
    e = np.eye(3)[:, np.atleast_1d(channel)]
    others = np.eye(3) - e @ e.T
    return control.ss(m + bbig @ others @ cw, bbig @ e, -e.T @ cw,
                      np.zeros((e.shape[1], e.shape[1])), pd.dt)


def input_loop(pd: control.StateSpace, k: control.StateSpace) -> control.StateSpace:
    """L_in (3 x 3): all loops broken at the plant input."""
    m, bbig, cw, _, _ = _loops(pd, k)
    return control.ss(m, bbig, -cw, np.zeros((3, 3)), pd.dt)


def closed_loop(pd: control.StateSpace, k: control.StateSpace) -> control.StateSpace:
    """The closed loop: input the references (3), outputs the attitude y (6) and U (3)."""
    m, bbig, cw, br, dkr = _loops(pd, k)
    a = m + bbig @ cw
    b = br + bbig @ dkr
    npl = pd.A.shape[0]
    cy = np.hstack([np.asarray(pd.C), np.zeros((6, a.shape[0] - npl))])
    return control.ss(a, b, np.vstack([cy, cw]), np.vstack([np.zeros((6, 3)), dkr]), pd.dt,
                      inputs=list(k.input_labels[6:]),
                      outputs=[*ATTITUDE_NAMES, *mixing.COMMAND_NAMES])


# ---------------------------------------------------------------------------------------
def frequency_grid(dt: float, n: int = 6000) -> np.ndarray:
    """The frequency grid [rad/s] of every margin: log-spaced from 1e-3 rad/s to just
    below the Nyquist frequency pi/dt."""
    return np.logspace(-3, math.log10(0.999 * math.pi / dt), n)


def siso_margins(loop: control.StateSpace, w: np.ndarray | None = None) -> dict:
    """PM [deg], GM [dB], delay margin [ms], crossovers [rad/s] of a discrete SISO L.

    `control.stability_margins` of L's frequency response on `frequency_grid` (an FRD):
    its polynomial method loses every digit on these 20-40 state loops (it reports PMs
    near +-180 deg at dozens of spurious crossovers). Reported: the PM of the gain crossover
    nearest -1 (smallest |PM|), the delay margin (the least delay that puts any crossover
    on -1) and the GM nearest 0 dB (above or below) over all phase crossovers.
    """
    w = frequency_grid(loop.dt) if w is None else w
    frd = control.frd(frequency_response(loop, w)[:, 0, 0], w)
    gm, pm, _, wpc, wgc, _ = control.stability_margins(frd, returnall=True)
    gm, pm, wpc, wgc = (np.atleast_1d(np.asarray(v, dtype=float)) for v in (gm, pm, wpc, wgc))
    out = {"pm_deg": None, "wc_rad_s": None, "dm_ms": None, "gm_db": None, "wpc_rad_s": None}
    keep = np.isfinite(pm) & (wgc > 0)
    pm, wgc = pm[keep], wgc[keep]
    if pm.size:
        # python-control wraps PM into (-180, 180]: a crossover at -328 deg of phase reads
        # -148 deg and is 148 deg from -1; the one nearest -1 is the critical one
        i = int(np.argmin(np.abs(pm)))
        out["pm_deg"], out["wc_rad_s"] = float(pm[i]), float(wgc[i])
        # delay margin: the least delay whose phase lag w tau brings a crossover onto -1
        lag = np.radians(np.mod(pm, 360.0))
        out["dm_ms"] = float(np.min(lag / wgc) * 1e3)
    ok = np.isfinite(gm) & (gm > 0)
    if ok.any():
        db = 20 * np.log10(gm[ok])
        i = int(np.argmin(np.abs(db)))
        out["gm_db"], out["wpc_rad_s"] = float(db[i]), float(wpc[ok][i])
    return out


def frequency_response(sys: control.StateSpace, w: np.ndarray) -> np.ndarray:
    """(n_w, ny, nu) frequency response of a discrete system at z = e^{j w dt}."""
    a, b, c, d = (np.asarray(m) for m in (sys.A, sys.B, sys.C, sys.D))
    z = np.exp(1j * w * sys.dt)
    zia = z[:, None, None] * np.eye(a.shape[0])[None] - a[None]
    return c[None] @ np.linalg.solve(zia, np.broadcast_to(b, (w.size, *b.shape))) + d[None]


def mu_upper(m: np.ndarray) -> float:
    """D-scaled upper bound of the structured singular value for diagonal complex scalars."""
    n = m.shape[0]
    base = float(np.linalg.svd(m, compute_uv=False)[0])
    if n == 1 or base == 0.0:
        return base

    def cost(logd):
        dd = np.exp(np.concatenate([[0.0], logd]))
        return float(np.linalg.svd(dd[:, None] * m / dd[None, :], compute_uv=False)[0])

    res = minimize(cost, np.zeros(n - 1), method="Nelder-Mead",
                   options={"xatol": 1e-7, "fatol": 1e-10, "maxiter": 2000})
    return min(base, float(res.fun))


def disk_from_alpha(alpha: float) -> dict:
    """Balanced disk margin alpha -> disk-based gain [dB] and phase [deg] margins."""
    if alpha >= 2.0:
        return {"alpha": alpha, "gm_db": None, "pm_deg": 90.0}
    return {"alpha": alpha, "gm_db": 20 * math.log10((1 + alpha / 2) / (1 - alpha / 2)),
            "pm_deg": math.degrees(2 * math.atan(alpha / 2))}


def disk_margin(l_in: control.StateSpace, w: np.ndarray) -> dict:
    """MIMO balanced disk margin at the plant input (module docstring).

    mu <= sigma_max, so the D-scaled bound is only refined at the frequencies whose
    sigma_max still exceeds the largest mu found so far (largest sigma_max first).
    """
    resp = frequency_response(l_in, w)
    eye = np.eye(resp.shape[1])
    m = np.linalg.inv(eye[None] + resp) - eye[None] / 2
    sig = np.linalg.svd(m, compute_uv=False)[:, 0]
    best, k_best = 0.0, int(np.argmax(sig))
    for k in np.argsort(-sig):
        if sig[k] <= best:
            break
        mu = mu_upper(m[k])
        if mu > best:
            best, k_best = mu, int(k)
    out = disk_from_alpha(1.0 / best)
    out["w_rad_s"] = float(w[k_best])
    out["method"] = "balanced (skew 0), mu by its D-scaled upper bound"
    return out


# ---------------------------------------------------------------------------------------
def step_metrics(cl: control.StateSpace, *, t_end: float = 8.0) -> dict:
    """Unit reference steps on each tracked signal, their figures by python-control's
    conventions (`finrocket_sim.core.step_figures`) per axis."""
    t = np.arange(0.0, t_end + cl.dt / 2, cl.dt)
    out = {}
    tracked_out = {0: "theta", 1: "psi"}
    roll_ref = cl.input_labels[2].removeprefix("ref_")
    tracked_out[2] = roll_ref
    for ch, axis in enumerate(mixing.CHANNEL_ORDER):
        yi = ATTITUDE_NAMES.index(tracked_out[ch])
        y = np.asarray(control.forced_response(cl[yi, ch], T=t, U=np.ones_like(t)).outputs)
        u = np.asarray(control.forced_response(cl[6 + ch, ch], T=t, U=np.ones_like(t)).outputs)
        y = y.ravel()
        entry = {"signal": tracked_out[ch], "final": float(y[-1]),
                 "steady_state_error": float(1.0 - y[-1]),
                 "peak_command": float(np.max(np.abs(u)))}
        if np.max(np.abs(y)) > 1e-9:  # a channel without control has no step figures
            # python-control's conventions (last sample, first-sample crossings, 2 % band)
            f = step_figures(t, y, final="last", crossing="first_sample")
            entry.update(overshoot_pct=_finite(f.overshoot_pct),
                         rise_time_s=_finite(f.rise_time_s),
                         settling_time_s=_finite(f.settling_time_s))
        else:
            entry.update(overshoot_pct=None, rise_time_s=None, settling_time_s=None)
        out[axis] = entry
    return out


def _finite(x) -> float | None:
    x = float(x)
    return x if math.isfinite(x) else None


def ss_dict(sys: control.StateSpace) -> dict:
    return {"A": np.asarray(sys.A).tolist(), "B": np.asarray(sys.B).tolist(),
            "C": np.asarray(sys.C).tolist(), "D": np.asarray(sys.D).tolist(),
            "dt": float(sys.dt)}


def ss_from_dict(d: dict) -> control.StateSpace:
    """A discrete state space back from its JSON form {A, B, C, D, dt}."""
    return control.ss(np.array(d["A"], dtype=float), np.array(d["B"], dtype=float),
                      np.array(d["C"], dtype=float), np.array(d["D"], dtype=float), d["dt"])


def check_analysable(controller: Controller) -> None:
    """ControllerError for a law the design analysis cannot know."""
    if controller.law.kind == "sil":
        raise ControllerError(f"controller '{controller.name}' is compiled flight code "
                              "(type: sil): its law is not known to the design analysis; "
                              "analyse the YAML law it was written from")


def discrete_plant(a, b, c, dt: float) -> control.StateSpace:
    """The plant (A, B, C) sampled with a zero-order hold at the controller period dt [s]."""
    ad, bd = zoh(a, b, dt)
    return control.ss(ad, bd, c, np.zeros((6, 3)), dt)


def loop_margins(pd: control.StateSpace, k: control.StateSpace, w: np.ndarray, *,
                 done=None) -> dict:
    """Margins of the sampled loop of plant pd and controller k (module docstring):
    loops (per channel), disk, peak_input_sensitivity, closed-loop poles and stability.
    done: called with no argument as each broken loop is analysed (a command's progress:
    the loops are most of the work)."""
    loops = {}
    for ch, axis in enumerate(mixing.CHANNEL_ORDER):
        lc = broken_loop(pd, k, ch)
        entry = siso_margins(lc, w)
        resp = frequency_response(lc, w)[:, 0, 0]
        entry["peak_sensitivity"] = float(np.max(np.abs(1.0 / (1.0 + resp))))
        with warnings.catch_warnings():
            # its SISO path goes through a transfer function, which scipy finds badly
            # conditioned at this order; the value agrees with the MIMO bound (tested)
            warnings.simplefilter("ignore")
            entry["disk_alpha"] = float(control.disk_margins(lc, w)[0])
        entry["L"] = ss_dict(lc)
        loops[axis] = entry
        if done is not None:
            done()
    l_in = input_loop(pd, k)
    s_in = np.linalg.inv(np.eye(3)[None] + frequency_response(l_in, w))
    s_peak = float(np.max(np.linalg.svd(s_in, compute_uv=False)[:, 0]))
    cl = closed_loop(pd, k)
    poles = np.linalg.eigvals(np.asarray(cl.A))
    poles = poles[np.argsort(-np.abs(poles))]
    return {
        "loops": loops,
        "disk": disk_margin(l_in, w),
        "peak_input_sensitivity": s_peak,
        "closed_loop_poles": [[float(z.real), float(z.imag)] for z in poles],
        "max_pole_magnitude": float(np.max(np.abs(poles))),
        "stable": bool(np.max(np.abs(poles)) < 1.0),
    }


def controller_summary(controller: Controller) -> dict:
    law = controller.law
    return {"name": controller.name, "kind": law.kind, "rate_hz": 1.0 / law.dt,
            "dt_s": law.dt, "delay_samples": law.delay, "roll_mode": law.roll_mode}


def analyse(controller: Controller, p: Params, plant: str = "analytic", *,
            done=None) -> dict:
    """The design report of a controller on one plant, JSON-ready (module docstring);
    done: as `loop_margins` takes it."""
    check_analysable(controller)
    law = controller.law
    dt = law.dt
    a, b, c, names = plant_model(p, plant, roll_mode=law.roll_mode)
    pd = discrete_plant(a, b, c, dt)
    k = law.lti()
    report = {
        "controller": controller_summary(controller),
        "plant": {"name": plant, "preset": p.name, "air_speed_m_s": p.air.speed,
                  "states": list(names), "input": "channel commands " +
                  ", ".join(mixing.COMMAND_NAMES) + (" to the servos" if plant == "rig"
                                                     else " as fin deflections"),
                  "discretisation": f"zero-order hold at {dt:g} s"},
        **loop_margins(pd, k, frequency_grid(dt), done=done),
    }
    report["step"] = step_metrics(closed_loop(pd, k))
    return report
