"""Which of the paper's rig observations the nonlinear `rig` model reproduces jointly.

1. `observe`: the five observations (`paper_targets.OBSERVATIONS`) of any number of rig
   variants at once: the paper's Eq. (47) steps on one `RigBatch` per axis (pitch and yaw
   3 s, long enough for the first peak, which is the largest; roll 30 s, as the paper
   reports it), and the roll breakaway deflection in closed form (at rest the fins' roll
   moment is 4 r_cp S q C_la delta, which the static friction must exceed).
2. `joint_fit`: the free assumed values (`paper_targets.PLAUSIBLE`, role ``free``) fitted
   to the observations by bounded least squares, each residual in units of its tolerance,
   with the batched forward-difference Jacobian of `fit`. The pitch and yaw bearings' static
   friction is tied to 4/3 of their sliding friction (the preset's ratio): one value per
   bearing, which a peak alone can fix.
3. `asymmetry`: which single effect moves the yaw peak from the pitch peak to 9.8 deg.
4. `holdouts`: the paper's linear-model-versus-rig errors, predicted with the best fit.
5. `half_turn_study`: the roll time to 180 deg without friction, and the roll inertia
   0.6 s would need.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from scipy.optimize import brentq, least_squares

from finrocket_sim.ident.logdata import LogData
from finrocket_sim.ident.paper_targets import HOLDOUTS, OBSERVATIONS, PLAUSIBLE
from finrocket_sim.ident.parameters import Case
from finrocket_sim.ident.simulate import simulate_log
from finrocket_sim.params import paper
from finrocket_sim.params.keys import with_value
from finrocket_sim.params.schema import Params

__all__ = ["FREE_KEYS", "asymmetry", "sensitivity", "breakaway_deg", "half_turn_study", "holdouts",
           "joint_fit", "observe", "paper_consistency", "rig_with"]

SAMPLE_S = 0.01  # 100 Hz, as the paper's scenarios sample
DURATION_S = {"pitch": 3.0, "yaw": 3.0, "roll": 30.0}
FREE_KEYS = ("gimbal.pitch.coulomb", "gimbal.yaw.coulomb", "gimbal.roll.static",
             "gimbal.roll.coulomb")
STATIC_PER_COULOMB = 4.0 / 3.0  # the preset's pitch/yaw ratio 0.004 / 0.003
_UNIT_SCALES = {"fin_lift": 1.0, "body_lift": 1.0, "drag": 1.0}


def rig_with(base: Params, values: dict[str, float]) -> Params:
    """The base rig with values (SI) set; pitch/yaw static friction follows 4/3 of the
    sliding friction, and a roll sliding friction above the static one is cut to it."""
    p = base
    for key, v in values.items():
        p = with_value(p, key, float(v))
        axis = key.split(".")[1] if key.startswith("gimbal.") else None
        if axis in ("pitch", "yaw") and key.endswith(".coulomb"):
            p = with_value(p, f"gimbal.{axis}.static", STATIC_PER_COULOMB * float(v))
    roll = p.gimbal.roll
    if roll.coulomb > roll.static:
        p = with_value(p, "gimbal.roll.coulomb", roll.static)
    return p


def breakaway_deg(p: Params) -> float:
    """Average deflection [deg] at which the fins' roll moment at rest equals the roll
    bearing's static friction (below it the rig does not roll)."""
    per_rad = 4 * p.fins.r_cp * p.fins.area * p.q * p.fins.lift_slope
    return math.degrees(p.gimbal.roll.static / per_rad)


def _step_log(axis: str, base: Params) -> LogData:
    t = np.arange(0.0, DURATION_S[axis] + 0.5 * SAMPLE_S, SAMPLE_S)
    u = np.radians(paper.EXPERIMENT_INPUTS_DEG[axis])
    return LogData(name=f"paper_{axis}", path="", t=t, commands=np.tile(u, (t.size, 1)),
                   outputs=np.zeros((t.size, 6)), fins0=np.zeros(4),
                   air_speed=base.air.speed, synthetic=True)


def _first_crossing(t: np.ndarray, y: np.ndarray, level: float) -> float:
    """First time |y| reaches level, linearly interpolated (smooth in the parameters)."""
    a = np.abs(y)
    k = np.flatnonzero(a >= level)
    if k.size == 0:
        return math.inf
    k = int(k[0])
    if k == 0:
        return float(t[0])
    return float(t[k - 1] + (level - a[k - 1]) / (a[k] - a[k - 1]) * (t[k] - t[k - 1]))


def observe(rigs: Sequence[Params], base: Params, *, nthread: int = 0) -> dict[str, np.ndarray]:
    """The observations (`OBSERVATIONS` names, their units) of each rig variant."""
    cases = [Case(params=p, scales=dict(_UNIT_SCALES), speed=p.air.speed) for p in rigs]
    out: dict[str, np.ndarray] = {}
    for axis, col, name in (("pitch", 1, "pitch_peak"), ("yaw", 2, "yaw_peak")):
        sim = simulate_log(_step_log(axis, base), cases, base, "rig", imu_lag_steps=0,
                           nthread=nthread)
        out[name] = np.degrees(np.max(np.abs(sim[:, :, col]), axis=1))
    log = _step_log("roll", base)
    sim = simulate_log(log, cases, base, "rig", imu_lag_steps=0, nthread=nthread)
    out["roll_peak_rate"] = np.degrees(np.max(np.abs(sim[:, :, 3]), axis=1))
    out["roll_half_turn"] = np.array([_first_crossing(log.t, sim[i, :, 0], math.pi)
                                      for i in range(len(rigs))])
    out["roll_breakaway"] = np.array([breakaway_deg(p) for p in rigs])
    return out


#: the most evaluations of the rigs a joint fit takes (each a batch of len(FREE_KEYS) + 1)
FIT_EVALUATIONS = 30


# ---------------------------------------------------------------------------------------
def joint_fit(base: Params, targets: Sequence[str], *, keys: Sequence[str] = FREE_KEYS,
              diff_step: float = 1e-3, max_nfev: int | None = None, evaluated=None) -> dict:
    """Fit the free values to the named observations (see the module docstring);
    ``evaluated(done, max_nfev)`` is called after each evaluation of the rigs."""
    max_nfev = FIT_EVALUATIONS if max_nfev is None else max_nfev
    obs = {o.name: o for o in OBSERVATIONS}
    lo = np.array([PLAUSIBLE[k].low for k in keys])
    hi = np.array([PLAUSIBLE[k].high for k in keys])
    x0 = np.clip(np.array([_get(base, k) for k in keys]), lo, hi)
    scale = np.abs(x0)
    cache: dict[bytes, tuple] = {}
    calls = [0]

    def evaluate(z):
        key = z.tobytes()
        if key not in cache:
            h = np.where(z + diff_step > hi / scale, -diff_step, diff_step)
            pts = np.vstack([z, z + np.diag(h)]) * scale
            rigs = [rig_with(base, dict(zip(keys, row, strict=True))) for row in pts]
            o = observe(rigs, base)
            r = np.array([[(o[t][i] - obs[t].value) / obs[t].tolerance for t in targets]
                          for i in range(len(rigs))])
            r = np.where(np.isfinite(r), r, 1e3)  # a roll that never turns 180 deg
            cache.clear()
            cache[key] = (r[0], ((r[1:] - r[0]) / h[:, None]).T)
            calls[0] += 1
            if evaluated is not None:
                evaluated(min(calls[0], max_nfev), max_nfev)
        return cache[key]

    sol = least_squares(lambda z: evaluate(z)[0], x0 / scale, jac=lambda z: evaluate(z)[1],
                        bounds=(lo / scale, hi / scale), method="trf", x_scale=1.0,
                        max_nfev=max_nfev)
    values = dict(zip(keys, sol.x * scale, strict=True))
    fitted = rig_with(base, values)
    return {"targets": list(targets), "values": values, "rig": fitted,
            "cost": float(sol.cost), "success": bool(sol.success),
            "at_bound": [k for k, v, a, b in zip(keys, sol.x * scale, lo, hi, strict=True)
                         if min(v - a, b - v) < 1e-6 * (b - a)]}


def _get(p: Params, key: str) -> float:
    node = p
    for part in key.split("."):
        node = getattr(node, part)
    return float(node)


# ---------------------------------------------------------------------------------------
def asymmetry(rig: Params) -> list[dict]:
    """Each single effect that could make the yaw peak 9.8 deg while pitch keeps its own:
    the value it needs (root of yaw_peak = 9.8 over a range up to 10x the plausible one),
    whether that is plausible, and the side effects measured."""
    target = next(o.value for o in OBSERVATIONS if o.name == "yaw_peak")
    # start symmetric: the yaw bearing as the pitch bearing, so each effect acts alone
    pb = rig.gimbal.pitch
    for name in ("static", "coulomb", "stribeck_velocity", "damping"):
        rig = with_value(rig, f"gimbal.yaw.{name}", getattr(pb, name))
    out = []
    for key, what in (("gimbal.yaw.coulomb", "yaw bearing friction (static 4/3 of it)"),
                      ("gimbal.yaw.damping", "viscous yaw damping (bearing or nacelle air)"),
                      ("gimbal.yaw_ring_mass", "yaw ring inertia")):
        r = PLAUSIBLE[key]
        lo, hi = (r.low, 10 * r.high)

        def peak(v, key=key):
            return float(observe([rig_with(rig, {key: v})], rig)["yaw_peak"][0])

        p_lo, p_hi = peak(lo), peak(hi)
        need = None
        if (p_lo - target) * (p_hi - target) < 0:
            need = brentq(lambda v, peak=peak: peak(v) - target, lo, hi, xtol=1e-6 * hi)
        out.append({"key": key, "effect": what, "yaw_peak_at_low": p_lo,
                    "yaw_peak_at_10x_high": p_hi, "needed": need,
                    "plausible_range": [r.low, r.high],
                    "plausible": need is not None and r.low <= need <= r.high})
    # body width: the model is axisymmetric; the width's effect on one plane's peak bounds
    # what a width difference between the planes can do
    w = rig.body.width
    peaks = observe([with_value(rig, "body.width", w * f) for f in (0.95, 1.0, 1.05)],
                    rig)["pitch_peak"]
    out.append({"key": "body.width", "effect": "body width 5 % narrower / wider in one plane",
                "peak_at_-5%": float(peaks[0]), "peak_nominal": float(peaks[1]),
                "peak_at_+5%": float(peaks[2]), "needed": None, "plausible": False})
    # the roll bearing: its friction acts about x only; at rest in roll it cannot couple
    rs = [with_value(with_value(rig, "gimbal.roll.coulomb", 0.0), "gimbal.roll.static", 0.0),
          rig]
    y = observe(rs, rig)["yaw_peak"]
    out.append({"key": "gimbal.roll.*", "effect": "roll bearing friction (none vs fitted)",
                "yaw_peak_without": float(y[0]), "yaw_peak_with": float(y[1]),
                "needed": None, "plausible": False})
    return out


def sensitivity(rig: Params) -> list[dict]:
    """Each ``vary`` value of `PLAUSIBLE` at the two ends of its range (the others as in
    `rig`), with the observations it gives: what the assumed values can move."""
    keys = [k for k, r in PLAUSIBLE.items() if r.role == "vary" and k != "body.width"]
    rigs, rows = [], []
    for k in keys:
        r = PLAUSIBLE[k]
        for end, v in (("low", r.low), ("high", r.high)):
            rigs.append(rig_with(rig, {k: v}))
            rows.append({"key": k, "end": end, "value": v})
    o = observe(rigs, rig)
    for i, row in enumerate(rows):
        row.update({name: float(o[name][i]) for name in o})
    return rows


# ---------------------------------------------------------------------------------------
def holdouts(rig: Params) -> dict[str, float]:
    """The paper's linear-model-versus-rig errors with `rig` as the rig: e = linear - rig on
    the paper's Eq. (47) runs (13, 13, 30 s) at 100 Hz, noise-free gimbal states."""
    from finrocket_sim.linear.discrete import zoh  # scipy: only this study needs it
    from finrocket_sim.linear.model import linear_model

    lin = linear_model(rig)
    dt = SAMPLE_S
    ad, bd = zoh(lin.A, lin.B, dt)
    names = list(lin.state_names)
    res = {}
    for axis, dur, ang, rate in (("pitch", 13.0, "theta", None), ("yaw", 13.0, "psi", None),
                                 ("roll", 30.0, "phi", "phidot")):
        t = np.arange(0.0, dur + 0.5 * dt, dt)
        u = np.radians(paper.EXPERIMENT_INPUTS_DEG[axis])
        x = np.zeros(lin.A.shape[0])
        xs = np.empty((t.size, x.size))
        for k in range(t.size):
            xs[k] = x
            x = ad @ x + bd @ u
        log = LogData(name=axis, path="", t=t, commands=np.tile(u, (t.size, 1)),
                      outputs=np.zeros((t.size, 6)), fins0=np.zeros(4),
                      air_speed=rig.air.speed, synthetic=True)
        case = Case(params=rig, scales=dict(_UNIT_SCALES), speed=rig.air.speed)
        sim = simulate_log(log, [case], rig, "rig", imu_lag_steps=0)[0]
        if rate is None:
            c = {"theta": 1, "psi": 2}[ang]
            y_lin, y_rig = np.degrees(xs[:, names.index(ang)]), np.degrees(sim[:, c])
            e = y_lin - y_rig
            res[f"{axis}_e_p"] = float(np.max(np.abs(e)))
            res[f"{axis}_e_m"] = float(np.sqrt(np.mean(e**2)))
            published = next(v for n, v, _, _ in HOLDOUTS if n == f"{axis}_e_p")
            res[f"{axis}_time_scale_for_e_p"] = _time_scale_for(t, y_lin, y_rig, published)
        else:
            e = np.degrees(xs[:, names.index(rate)] - sim[:, 3])
            res["roll_e_p"] = float(np.max(np.abs(e)))
            early = t <= 0.6 + 1e-9
            ea = np.degrees(xs[early, names.index(ang)] - sim[early, 0])
            res["roll_angle_e_p_0_6"] = float(np.max(np.abs(ea)))
            res["linear_roll_angle_at_0_6_deg"] = float(np.degrees(xs[early, names.index(ang)][-1]))
            res["rig_roll_angle_at_0_6_deg"] = float(np.degrees(sim[early, 0][-1]))
    return res


def _time_scale_for(t: np.ndarray, y_lin: np.ndarray, y_rig: np.ndarray, e_p: float):
    """The factor eps by which the rig's response, played (1 + eps) times faster, shows
    the published peak error against the linear one: how far apart the two oscillations'
    periods must be (None if no eps in [-0.4, 0.4] does it)."""
    def gap(eps):
        return float(np.max(np.abs(y_lin - np.interp(t * (1 + eps), t, y_rig)))) - e_p

    for lo, hi in ((0.0, 0.4), (0.0, -0.4)):
        if gap(lo) * gap(hi) < 0:
            return float(brentq(gap, lo, hi, xtol=1e-5))
    return None


def half_turn_study(rig: Params) -> dict:
    """The roll time to 180 deg at -20 deg without any roll friction, and the roll inertia
    (through the race mass) that 0.6 s needs with and without the fitted friction."""
    free = with_value(with_value(with_value(rig, "gimbal.roll.coulomb", 0.0),
                                 "gimbal.roll.static", 0.0), "gimbal.roll.damping", 0.0)
    o = observe([free, rig], rig)
    jxx, jyy = rig.inertia[0, 0], rig.inertia[1, 1]
    out = {"frictionless_half_turn_s": float(o["roll_half_turn"][0]),
           "fitted_half_turn_s": float(o["roll_half_turn"][1]),
           "j_xx": float(jxx), "j_yy": float(jyy), "j_ratio": float(jxx / jyy)}
    race = rig.parts.race_mass
    for label, p0 in (("frictionless", free), ("fitted", rig)):
        def t180(f, p0=p0):
            p = with_value(p0, "parts.race_mass", race * f)
            return float(observe([p], rig)["roll_half_turn"][0]) - paper.ROLL_HALF_TURN_S

        try:
            f = brentq(t180, 1e-3, 1.0, xtol=1e-4)
        except ValueError:  # no race mass >= 0 gets there: the rest of the rocket is too much
            out[f"{label}_j_ratio_for_0_6_s"] = None
            continue
        p = with_value(p0, "parts.race_mass", race * f)
        out[f"{label}_j_ratio_for_0_6_s"] = float(p.inertia[0, 0] / p.inertia[1, 1])
        out[f"{label}_roll_pm_deg_for_0_6_s"] = _roll_pm(p)
    out["roll_pm_deg_fitted"] = _roll_pm(rig)
    return out


def _roll_pm(p: Params) -> float:
    from finrocket_sim.linear.analysis import channel_margins  # the linear layer: this only
    from finrocket_sim.linear.model import linear_model

    return float(channel_margins(linear_model(p))["roll"].pm_deg)


# ---------------------------------------------------------------------------------------
#: the study's stages, in order, as `paper_consistency` names them to its ``stage`` callback
STAGES = ("fit to every observation", "fit without the held-out observation",
          "the observations of the preset and both fits", "asymmetry candidates",
          "sensitivities", "hold-out predictions", "the half turn")


def paper_consistency(base: Params, *, holdout: str = "roll_half_turn", stage=None,
                      evaluated=None) -> dict:
    """The whole study: preset and best-fit observations, the fit without the held-out
    observation, its prediction, the asymmetry candidates, the hold-outs, the half turn.
    ``stage(i, name)`` is called as each of `STAGES` starts; ``evaluated`` goes to the fits
    (`joint_fit`)."""
    names = [o.name for o in OBSERVATIONS]

    def starting(i: int) -> None:
        if stage is not None:
            stage(i, STAGES[i])

    starting(0)
    fit_all = joint_fit(base, names, evaluated=evaluated)
    starting(1)
    fit_out = joint_fit(base, [n for n in names if n != holdout], evaluated=evaluated)
    starting(2)
    obs = observe([base, fit_all["rig"], fit_out["rig"]], base)
    table = []
    for o in OBSERVATIONS:
        row = {"name": o.name, "unit": o.unit, "paper": o.value, "text": o.text,
               "preset": float(obs[o.name][0]), "fit_all": float(obs[o.name][1]),
               "fit_without_holdout": float(obs[o.name][2])}
        row["within_10pct"] = abs(row["fit_without_holdout"] - o.value) <= 0.1 * o.value
        table.append(row)
    rig = fit_out["rig"]
    starting(3)
    candidates = asymmetry(rig)
    starting(4)
    sensitivities = sensitivity(rig)
    starting(5)
    predictions = holdouts(rig)
    starting(6)
    return {
        "observations": table,
        "holdout": holdout,
        "fit_all": {k: v for k, v in fit_all.items() if k != "rig"},
        "fit_without_holdout": {k: v for k, v in fit_out.items() if k != "rig"},
        "asymmetry": candidates,
        "sensitivity": sensitivities,
        "published_holdouts": {name: {"paper": v, "unit": u, "text": txt}
                               for name, v, u, txt in HOLDOUTS},
        "holdout_predictions": predictions,
        "half_turn": half_turn_study(rig),
    }


def format_report(report: dict) -> str:
    """The consistency table as text."""
    lines = [f"{'observation':<16} {'paper':>9} {'preset':>9} {'fit all':>9} "
             f"{'fit w/o ' + report['holdout']:>22} unit"]
    for r in report["observations"]:
        lines.append(f"{r['name']:<16} {r['paper']:>9.4g} {r['preset']:>9.4g} "
                     f"{r['fit_all']:>9.4g} {r['fit_without_holdout']:>22.4g} {r['unit']}")
    for name, v in report["holdout_predictions"].items():
        pub = report["published_holdouts"].get(name)
        lines.append(f"hold-out {name:<28} predicted {v:9.4g}"
                     + (f"  paper {pub['paper']:g} {pub['unit']}" if pub else ""))
    return "\n".join(lines)
