"""Closed-loop runs: a `Controller` flying a plant, with reference signals.

Plants (``PLANTS``):

- ``linear``: the paper's analytic model (`finrocket_sim.linear.model.linear_model`) as a
  sampled-data system: the continuous plant holds each fin command over a controller
  period, which the zero-order hold (`finrocket_sim.linear.discrete.zoh`) makes exact at
  the samples. The controller is given the plant's Euler angles and the body rates the
  3-2-1 kinematics make of its Euler rates (the controller turns them back exactly).
- ``ideal`` and ``rig``: the MuJoCo rig (`finrocket_sim.nonlinear.simulator.RigSimulator`)
  in that configuration, stepped ``controller.steps_per_sample(timestep)`` physics steps
  per controller sample; the controller reads the IMU (attitude and gyro: noisy and
  saturating in ``rig``).

Timing, the same on every plant: at t_k = k dt the plant is measured, the controller is
updated, and the fin command it returns (computed ``delay`` samples earlier) is held
until t_{k+1}. Sample k of the trajectory is the state at t_k and the command held from
t_k.

Columns: ``t_s``; ``delta1_deg``..``delta4_deg`` (fin commands applied); the true
``phi_deg, theta_deg, psi_deg`` and ``phidot_deg_s, thetadot_deg_s, psidot_deg_s``;
``ref_<signal>`` and ``err_<signal>`` (reference minus true value) for every tracked signal
(``theta_deg``, ``psi_deg``, and ``phi_deg`` or ``phidot_deg_s``); the applied channel
commands ``U_theta_deg, U_psi_deg, U_phi_deg``. The rig plants add ``fin1_deg``..
``fin4_deg`` (actual), ``p_deg_s, q_deg_s, r_deg_s`` and the IMU's ``imu_*`` columns.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from finrocket_sim.control.interface import REFERENCE_NAMES, Controller, body_rates_from_euler
from finrocket_sim.control.mixing import COMMAND_NAMES
from finrocket_sim.core.names import STATE_NAMES
from finrocket_sim.core.trajectory import Trajectory
from finrocket_sim.linear.discrete import zoh
from finrocket_sim.linear.model import linear_model
from finrocket_sim.params.schema import Params

PLANTS = ("linear", "ideal", "rig")
REFERENCE_KINDS = ("step", "ramp", "doublet")
_S = {n: i for i, n in enumerate(STATE_NAMES)}
_UNIT = {"theta": "deg", "psi": "deg", "phi": "deg", "phidot": "deg_s"}


@dataclass(frozen=True)
class Reference:
    """One reference signal r(t) on a named tracked signal (SI: rad or rad/s, s).

    step: ``amplitude`` from ``start`` (until ``stop`` if given); ramp: 0 to
    ``amplitude`` over ``width`` from ``start``, then held; doublet: +amplitude for
    ``width``, -amplitude for ``width``, then 0. Terms on the same signal add.
    """

    signal: str
    kind: str
    amplitude: float
    start: float = 0.0
    width: float | None = None
    stop: float | None = None

    def __post_init__(self):
        if self.signal not in REFERENCE_NAMES:
            raise ValueError(f"reference signal must be one of {', '.join(REFERENCE_NAMES)}")
        if self.kind not in REFERENCE_KINDS:
            raise ValueError(f"reference kind must be one of {', '.join(REFERENCE_KINDS)}")
        if self.kind in ("ramp", "doublet") and not (self.width and self.width > 0):
            raise ValueError(f"a {self.kind} reference needs a width > 0 s")

    def values(self, t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        a, t0 = self.amplitude, self.start
        if self.kind == "step":
            on = t >= t0 if self.stop is None else (t >= t0) & (t < self.stop)
            return np.where(on, a, 0.0)
        if self.kind == "ramp":
            return a * np.clip((t - t0) / self.width, 0.0, 1.0)
        w = self.width
        return np.where((t >= t0) & (t < t0 + w), a,
                        np.where((t >= t0 + w) & (t < t0 + 2 * w), -a, 0.0))


def reference_table(controller: Controller, references, t: np.ndarray) -> dict:
    """name -> (n,) values [rad or rad/s] of every signal the controller tracks."""
    names = controller.law.reference_names
    out = {n: np.zeros(t.size) for n in names}
    for ref in references:
        if ref.signal not in out:
            raise ValueError(f"controller '{controller.name}' tracks {', '.join(names)}, "
                             f"not {ref.signal} (its roll mode is '{controller.law.roll_mode}')")
        out[ref.signal] += ref.values(t)
    return out


def run_closed_loop(controller: Controller, params: Params, plant: str = "linear",
                    references=(), duration: float = 5.0, *, seed: int = 0,
                    euler=(0.0, 0.0, 0.0)) -> Trajectory:
    """Fly `controller` on `plant` for `duration` [s] (module docstring); euler: initial
    gimbal angles (phi, theta, psi) [rad]."""
    if plant not in PLANTS:
        raise ValueError(f"plant must be one of {', '.join(PLANTS)}, got {plant!r}")
    dt = controller.dt
    n = int(round(duration / dt)) + 1
    t = np.arange(n) * dt
    refs = reference_table(controller, references, t)
    controller.reset()
    run = _run_linear if plant == "linear" else _run_rig
    cols, meta = run(controller, params, plant, refs, n, seed=seed, euler=euler)
    out = {"t_s": t, **cols}
    for name, r in refs.items():
        unit = _UNIT[name]
        true = out[f"{name}_{unit}"]
        out[f"ref_{name}_{unit}"] = np.degrees(r)
        out[f"err_{name}_{unit}"] = np.degrees(r) - true
    meta.update({"controller": controller.name, "controller_rate_hz": 1.0 / dt,
                 "delay_samples": controller.delay, "plant": plant})
    return Trajectory(backend=f"closed_loop_{plant}", scenario=controller.name, columns=out,
                      meta=meta)


def _record(rec: dict, **values) -> None:
    for key, v in values.items():
        rec.setdefault(key, []).append(np.asarray(v, dtype=float).copy())


def _columns(rec: dict, rig: bool) -> dict:
    deg = np.degrees
    e, er = np.array(rec["euler"]), np.array(rec["euler_rates"])
    fins, u = np.array(rec["fins"]), np.array(rec["U"])
    cols = {f"delta{i + 1}_deg": deg(fins[:, i]) for i in range(4)}
    for i, s in enumerate(("phi", "theta", "psi")):
        cols[f"{s}_deg"] = deg(e[:, i])
        cols[f"{s}dot_deg_s"] = deg(er[:, i])
    for i, name in enumerate(COMMAND_NAMES):
        cols[f"{name}_deg"] = deg(u[:, i])
    if rig:
        fa, br = np.array(rec["fin_angles"]), np.array(rec["body_rates"])
        gy, att = np.array(rec["imu_gyro"]), np.array(rec["imu_euler"])
        for i in range(4):
            cols[f"fin{i + 1}_deg"] = deg(fa[:, i])
        for i, s in enumerate("pqr"):
            cols[f"{s}_deg_s"] = deg(br[:, i])
            cols[f"imu_{s}_deg_s"] = deg(gy[:, i])
        for i, s in enumerate(("phi", "theta", "psi")):
            cols[f"imu_{s}_deg"] = deg(att[:, i])
    return cols


def _refs_at(refs: dict, k: int) -> dict:
    return {name: float(v[k]) for name, v in refs.items()}


def _run_linear(controller, params, plant, refs, n, *, seed, euler):
    model = linear_model(params)
    ad, bd = zoh(model.A, model.B, controller.dt)
    x = np.zeros(len(STATE_NAMES))
    ang = [_S["phi"], _S["theta"], _S["psi"]]
    rates = [_S["phidot"], _S["thetadot"], _S["psidot"]]
    x[ang] = euler
    rec: dict = {}
    for k in range(n):
        e, er = x[ang], x[rates]
        meas = np.concatenate([e, body_rates_from_euler(e, er)])
        fins = controller.update(meas, _refs_at(refs, k))
        _record(rec, euler=e, euler_rates=er, fins=fins,
                U=controller.last["U_applied"][0])
        x = ad @ x + bd @ fins
    meta = {"air_speed_m_s": model.speed,
            "discretisation": f"zero-order hold at {controller.dt:g} s"}
    return _columns(rec, rig=False), meta


def _run_rig(controller, params, plant, refs, n, *, seed, euler):
    # heavy (MuJoCo): only for the rig plants
    from finrocket_sim.nonlinear.simulator import RigSimulator

    sim = RigSimulator(params, plant, seed=seed)
    sim.reset(euler=euler)
    per = controller.steps_per_sample(params.simulation.timestep)
    rec: dict = {}
    for k in range(n):
        o = sim.outputs()
        fins = controller.update(np.concatenate([o.imu_euler, o.imu_gyro, o.fin_angles]),
                                 _refs_at(refs, k))
        _record(rec, euler=o.euler, euler_rates=o.euler_rates, fins=fins,
                U=controller.last["U_applied"][0], fin_angles=o.fin_angles,
                body_rates=o.body_rates, imu_gyro=o.imu_gyro, imu_euler=o.imu_euler)
        if k < n - 1:
            sim.step(fins, per)
    notes_meta = {"config": plant, "timestep_s": params.simulation.timestep,
                  "steps_per_sample": per}
    if plant == "rig":
        gy = np.array(rec["imu_gyro"])
        notes_meta["gyro_saturated_pct"] = float(
            100 * np.mean(np.any(np.abs(gy) >= params.imu.gyro_range * (1 - 1e-9), axis=1)))
    return _columns(rec, rig=True), notes_meta
