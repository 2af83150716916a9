"""Floquet multipliers of the spinning closed loop on the nonlinear rig (docs/floquet.md).

Why periodic. `finrocket_sim.control.spin` makes the pitch/yaw loop about a steady spin
time-invariant in the roll-resolved frame, exactly for a rocket that is the same at every
roll angle. Whatever is fixed in the body and not the same at every roll angle breaks
that: a fin zero error (a bias at the servo), one servo slower than the others, a
stall that depends on where a fin is in the flow, and on the ``rig`` configuration the
gimbal's rings (pitch and yaw carry different inertias). The sampled loop is then
periodic with the roll period T = 2 pi / p, and the figure that says whether and how fast
a disturbance dies is the monodromy matrix of the sampled closed loop over one period,
Phi = d x[k0 + N] / d x[k0] along the periodic orbit, N = T / dt controller samples, and
its eigenvalues, the Floquet multipliers: a disturbance along an eigenvector is
multiplied by its multiplier once per roll period.

The state of the sampled closed loop, at a controller sample instant before the
controller's update (`closed_loop_states` names it):

- the gimbal: phi, theta, psi and their rates; on ``rig`` the fin angles and rates (the
  servos are second order, their time constant 14 ms beside the 10 ms sample: the fins are
  mid-way at a sample instant, real states);
- the controller: its law's states (the LQR's servo model, its integrators) and the
  commands in its delay line (each perturbed together with the fin command it stands for,
  turned by the roll angle it was resolved at).

Left out, and why they change no multiplier: the servo's slew-limiter reference (it
reaches the held command within one physics step while the command moves by less than
the limit per step, 0.6 deg for the paper preset, as it does on the orbit; its column of
Phi is exactly zero there), the roll unwrapping (a choice of branch, not a dynamic state),
the aerodynamics' plugin state (the wind and the coefficient scales, constant). The roll
angle is in: the roll-rate loop's integrator holds the orbit's phase against anything
that moves the roll rate, but nothing in the loop sees a jump of the roll angle alone, so
Phi has a multiplier at 1 whose eigenvector is the roll angle (``roll_phase`` of
`multipliers`); it is reported apart and is not the decay of anything.

Finite differences. Every state j is perturbed by +-h_j at sample k0 of the settled
orbit, each in its own simulation of one batch (all with the same IMU noise draws, so the
noise cancels in the differences), the loop flown one period on, and column j of Phi is
(x+ - x-) / (2 h_j) (central differences: error O(h^2) from the loop's curvature, where a
one-sided difference would leave O(h)). h_j = step x the state's scale (`_scale`: 1 rad
for angles, 10 rad/s for rates, 0.2 for integrators), so that every column's step moves
the loop about as much. The default step, 1e-4 (0.006 deg of pitch), is far inside the
stall's curvature and far above round-off (a relative 1e-16 / 1e-4 = 1e-12 per column).
`step_study` repeats the differences at half the step: on the smooth ``ideal`` rig the
multipliers move by 2e-9 (3/4 of the O(h^2) error); on ``rig`` the
bearings' dry friction switches twice a roll period along a coning orbit and makes the
map only piecewise smooth, and the multipliers move by about 1e-2 from one step to the
next without converging (docs/floquet.md): the figure to quote there is the spread.

Everything is flown through the one loop (`finrocket_sim.runs.loop.fly`) on the rig
(`RigPlant`): the perturbations are written into the engine's state between two engine
calls and into a copy of the controller, never a second simulator.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from finrocket_sim.control import design, mixing, spin
from finrocket_sim.control.interface import ATTITUDE_NAMES, Controller, ControllerError
from finrocket_sim.params.schema import Params
from finrocket_sim.runs.loop import RigPlant, RigRun, Timing, fly
from finrocket_sim.runs.scenario import InitialState

__all__ = ["DEFAULT_BIAS_DEG", "Monodromy", "SpinCase", "closed_loop_states", "floquet_report",
           "main", "measure_decay", "monodromy", "multipliers", "spin_model_multipliers",
           "step_study"]

#: fin zero errors [deg] of the default case: +-1 deg, fins 1 and 4 one way, 2 and 3 the
#: other: +1 deg of the pitch pattern and -1 deg of the yaw one, fixed in the body, so the
#: spinning rocket cones (about 0.07 deg at 720 deg/s) and the gimbal's bearings keep
#: sliding. The alternating (1, -1, 1, -1) is axis-free: no coning, the pitch and yaw
#: bearings stay stuck in their static friction, and small disturbances do not move them
DEFAULT_BIAS_DEG = (1.0, -1.0, -1.0, 1.0)
DEFAULT_BIAS = tuple(math.radians(b) for b in DEFAULT_BIAS_DEG)  # [rad]
_PLANT_NAMES = ("phi", "theta", "psi", "phidot", "thetadot", "psidot")
_FIN_NAMES = ("fin1", "fin2", "fin3", "fin4")
#: default settling time before sample k0 [s]: the loop starts at the roll rate (fins
#: neutral, controller states zero); after 1 s the orbit closes to IMU-noise level
SETTLE_S = 2.0


def _scale(name: str) -> float:
    """The scale of a state's perturbation, in its SI unit (module docstring: h_j =
    step x scale): 1 rad for angles (and commands), 10 rad/s for rates, 0.2 for the
    integrators."""
    if name.startswith("int_"):
        # an integrator of an angle [rad s] or of a rate [rad]: what it gathers in 0.2 s
        return 0.2
    return 10.0 if any(part.endswith("dot") for part in name.split("_")) else 1.0


def closed_loop_states(controller: Controller, config: str) -> tuple:
    """The names of the sampled closed loop's states (module docstring), in order."""
    law = controller.law
    plant = list(_PLANT_NAMES)
    if config == "rig":
        plant += [*_FIN_NAMES, *(f"{f}dot" for f in _FIN_NAMES)]
    own = list(law.state_names) or [f"x{i}" for i in range(law.nx)]
    own += [f"pending{i}_{n}" for i in range(law.delay) for n in mixing.COMMAND_NAMES]
    return (*plant, *own)


class _KickedController(Controller):
    """A copy of a linear controller whose states can be perturbed and read at chosen
    samples (the law, its saturation and delay line unchanged; stepped from Python)."""

    engine_side = False

    def __init__(self, base: Controller, kicks: dict, captures):
        if base.law.kind == "sil":
            raise ControllerError(f"controller '{base.name}' is compiled flight code: its "
                                  "states are not known here; use the YAML law it was "
                                  "written from")
        lim = tuple(None if math.isinf(v) else float(v) for v in base.channel_limits)
        super().__init__(base.law, fin_limit=None if math.isinf(base.fin_limit)
                         else base.fin_limit, channel_limits=lim,
                         resolve_roll=base.resolve_roll, name=base.name)
        self.kicks = kicks  # sample -> (nsim, nx + 3 d) added before that sample's update
        self.captures = tuple(captures)
        self.captured: dict = {}

    def reset(self, batch=None):
        super().reset(batch)
        self._count = 0
        self._rolls: list = []  # the roll angle of each recent update (delay line's fins)

    def _state(self) -> np.ndarray:
        n = self._x.shape[0]
        return np.hstack([self._x, self._pending.reshape(n, -1)])

    def update(self, measurement, references=None):
        k = self._count
        if self._x is not None:
            if k in self.captures:
                self.captured[k] = self._state()
            if k in self.kicks:
                self._kick(self.kicks[k])
        fins = super().update(measurement, references)
        self._rolls = [*self._rolls, self.last["y"][:, 0].copy()][-max(self.law.delay, 1):]
        self._count += 1
        return fins

    def _kick(self, dz: np.ndarray) -> None:
        nx, d = self.law.nx, self.law.delay
        self._x = self._x + dz[:, :nx]
        dp = dz[:, nx:].reshape(-1, d, 3)
        self._pending = self._pending + dp
        for i in range(d):  # each command as its fins, resolved at the roll it was made at
            phi = self._rolls[i] if self.resolve_roll else 0.0
            self._pending_fins[:, i] += mixing.mix(mixing.resolve(dp[:, i], phi))


class _KickedRig:
    """A `RigPlant` whose gimbal (and fin) state is perturbed and read at chosen physics
    steps, just before the loop measures it (the `Plant` methods passed through)."""

    def __init__(self, plant: RigPlant, kicks: dict, captures):
        self.plant, self.nsim = plant, plant.nsim
        rig = plant.batch
        lay = rig.layout
        fins = lay.fin_qpos is not None
        self._pos = np.concatenate([lay.hinge_qpos, lay.fin_qpos if fins else []]).astype(int)
        self._vel = np.concatenate([lay.hinge_dof, lay.fin_dof if fins else []]).astype(int)
        # the engine's own arrays, as the rig binds them (written between engine calls)
        self._qpos, self._qvel = rig.batch.bind("qpos"), rig.batch.bind("qvel")
        self.kicks, self.captures = kicks, tuple(captures)
        self.captured: dict = {}

    @property
    def diverged(self):
        return self.plant.diverged

    def held_command(self):
        return self.plant.held_command()

    def hold_sample(self, i):
        self.plant.hold_sample(i)

    def advance(self, commands):
        self.plant.advance(commands)

    def state(self) -> np.ndarray:
        """(nsim, n) phi, theta, psi, their rates, then fin angles and fin rates."""
        q, v = self._qpos[:, self._pos], self._qvel[:, self._vel]
        return np.hstack([q[:, :3], v[:, :3], q[:, 3:], v[:, 3:]])

    def measure(self):
        step = self.plant.batch.steps
        if step in self.captures:
            self.captured[step] = self.state()
        if step in self.kicks:
            dz = self.kicks[step]
            nf = (dz.shape[1] - 6) // 2
            self._qpos[:, self._pos] += np.hstack([dz[:, :3], dz[:, 6:6 + nf]])
            self._qvel[:, self._vel] += np.hstack([dz[:, 3:6], dz[:, 6 + nf:]])
            self.plant.batch.batch.forward()
        return self.plant.measure()


@dataclass(frozen=True)
class SpinCase:
    """One spinning closed loop: controller, preset, configuration, roll rate [rad/s],
    fin zero errors [rad], settling time [s] before the perturbed sample, IMU seed."""

    controller: Controller
    params: Params
    roll_rate: float
    fin_bias: tuple = DEFAULT_BIAS
    config: str = "rig"
    settle: float = SETTLE_S

    def __post_init__(self):
        if self.k0 < 1:
            raise ValueError(f"settle {self.settle:g} s: the orbit is perturbed at a "
                             "controller sample after the first; settle for at least one")

    @property
    def dt(self) -> float:
        return self.controller.dt

    @property
    def period_samples(self) -> int:
        """N: controller samples per roll period; ValueError unless a whole number."""
        n = 2 * math.pi / (abs(self.roll_rate) * self.dt) if self.roll_rate else math.inf
        if not math.isfinite(n) or abs(n - round(n)) > 1e-9 * n or round(n) < 2:
            raise ValueError(f"a roll rate of {math.degrees(self.roll_rate):g} deg/s has a "
                             f"roll period of {n:g} controller samples; the monodromy needs "
                             "a whole number of them (e.g. 720 deg/s at 100 Hz: 50)")
        return int(round(n))

    @property
    def k0(self) -> int:
        """The controller sample at which the orbit is perturbed."""
        return int(round(self.settle / self.dt))

    def fly(self, kicks: np.ndarray, samples: int, captures=()) -> tuple:
        """Fly len(kicks) copies of the loop from a steady spin for `samples` controller
        samples, each perturbed by its row of kicks (closed-loop state, SI) at sample k0.
        Returns (log of the loop, {sample: (nsim, n) state} at each capture)."""
        ctl, p = self.controller, self.params
        ts = p.simulation.timestep
        cs = ctl.steps_per_sample(ts)
        nsim, npl = kicks.shape[0], 6 + (8 if self.config == "rig" else 0)
        start = InitialState(euler_rates=(self.roll_rate, 0.0, 0.0))
        plant = RigPlant([RigRun(params=p, imu_seed=0, initial=start)] * nsim,
                         config=self.config, air=None)
        caps = sorted(set(captures))
        rig = _KickedRig(plant, {self.k0 * cs: kicks[:, :npl]}, [k * cs for k in caps])
        law = _KickedController(ctl, {self.k0: kicks[:, npl:]}, caps)
        timing = Timing(timestep=ts, controller_steps=cs, sample_steps=cs,
                        samples=samples + 1)
        refs = {"phidot": np.full(timing.updates, self.roll_rate)}
        bias = np.broadcast_to(np.asarray(self.fin_bias, dtype=float), (1, samples + 1, 4))
        rec = fly(rig, law, timing, references=refs, disturbance=bias)
        states = {k: np.hstack([rig.captured[k * cs], law.captured[k]]) for k in caps}
        return rec.log, states


@dataclass(frozen=True)
class Monodromy:
    """Phi in scaled coordinates (z = x / scale, the same eigenvalues as in SI), the state
    names and scales, the roll period [samples], the step, and the orbit's closure: the
    largest |z[k0 + N] - z[k0]| of the unperturbed loop, roll angle less 2 pi."""

    matrix: np.ndarray
    names: tuple
    scales: np.ndarray
    period_samples: int
    step: float
    closure: float


def monodromy(case: SpinCase, *, step: float = 1e-4) -> Monodromy:
    """The monodromy matrix of the case's loop by central differences (module docstring):
    one batch of 2 n + 1 simulations (the unperturbed loop first)."""
    names = closed_loop_states(case.controller, case.config)
    scales = np.array([_scale(n) for n in names])
    n, big_n, k0 = len(names), case.period_samples, case.k0
    h = step * scales
    kicks = np.zeros((2 * n + 1, n))
    kicks[1:n + 1] = np.diag(h)
    kicks[n + 1:] = -np.diag(h)
    _, states = case.fly(kicks, k0 + big_n, captures=(k0, k0 + big_n))
    end = states[k0 + big_n]
    phi = (end[1:n + 1] - end[n + 1:]) / (2 * h[:, None])  # row j: d x_end / d x_j
    matrix = phi.T / scales[:, None] * scales[None, :]
    turn = np.zeros(n)
    turn[0] = 2 * math.pi * math.copysign(1.0, case.roll_rate)
    closure = float(np.max(np.abs((end[0] - states[k0][0] - turn) / scales)))
    return Monodromy(matrix=matrix, names=names, scales=scales, period_samples=big_n,
                     step=step, closure=closure)


def multipliers(m: Monodromy) -> dict:
    """The Floquet multipliers, largest first: ``values`` all of them, ``roll_phase`` the
    one whose eigenvector is most the roll angle (module docstring), ``others`` the rest,
    ``largest`` the largest of those (complex)."""
    vals, vecs = np.linalg.eig(m.matrix)
    order = np.argsort(-np.abs(vals), kind="stable")
    vals, vecs = vals[order], vecs[:, order]
    share = np.abs(vecs) ** 2 / np.sum(np.abs(vecs) ** 2, axis=0)
    phase = int(np.argmax(share[m.names.index("phi")]))
    rest = np.delete(vals, phase)
    return {"values": vals, "roll_phase": complex(vals[phase]), "others": rest,
            "largest": complex(rest[0])}


def step_study(case: SpinCase, *, step: float = 1e-4) -> dict:
    """The monodromy at `step` (``monodromy``, its ``multipliers``) and the multipliers
    other than the roll phase at step / 2 (``others_half``); ``max_change``: the largest
    distance from a multiplier at `step` to the nearest at step / 2, and
    ``error_estimate`` = 4/3 of it, the error at `step` if it falls as h^2 (central
    differences on a smooth map; on ``rig`` see the module docstring)."""
    m = monodromy(case, step=step)
    f = multipliers(m)
    half = multipliers(monodromy(case, step=step / 2))["others"]
    change = max(float(np.min(np.abs(half - z))) for z in f["others"])
    return {"monodromy": m, "multipliers": f, "others_half": half, "max_change": change,
            "error_estimate": change * 4.0 / 3.0}


def measure_decay(case: SpinCase, *, amplitude: float = math.radians(1.0), periods: int = 16,
                  skip: int = 1) -> dict:
    """The measured decay per roll period of a pitch disturbance on the orbit.

    Two copies of the loop, one kicked by `amplitude` [rad] of pitch at sample k0; the
    deviation of the kicked one's gimbal attitude from the other's (the same IMU noise
    draws, so what is left is the disturbance's own response), its envelope
    e = sqrt(dtheta^2 + dpsi^2) (the spin turns a pitch error into yaw and back), the
    peak of e in each roll period after the kick, and the decay per period exp(slope) of
    a least-squares line through log peak over periods skip ... periods - 1 (the first
    left out: there the faster modes still show). Why 16 periods: the two largest pairs
    of multipliers have magnitudes within a few per cent and turn by different angles
    per period, so the envelope beats (about every 5 periods at 720 deg/s on ``rig``);
    a fit over about three beats averages the beating out, one over a single beat does
    not (docs/floquet.md). ``pitch_only``: the same with |dtheta| alone."""
    big_n, k0 = case.period_samples, case.k0
    n = len(closed_loop_states(case.controller, case.config))
    kicks = np.zeros((2, n))
    kicks[1, 1] = amplitude
    log, _ = case.fly(kicks, k0 + periods * big_n)
    d = (log["euler"][1] - log["euler"][0])[k0:k0 + periods * big_n]
    k = np.arange(skip, periods)
    out = {"amplitude": amplitude, "periods": periods, "skip": skip}
    for key, e in (("envelope", np.hypot(d[:, 1], d[:, 2])), ("pitch_only", np.abs(d[:, 1]))):
        peaks = e.reshape(periods, big_n).max(axis=1)
        slope = np.polyfit(k, np.log(peaks[skip:]), 1)[0]
        out[key] = {"decay_per_period": float(math.exp(slope)), "peaks": peaks}
    return out


def spin_model_multipliers(case: SpinCase) -> np.ndarray:
    """The multipliers the time-invariant roll-resolved model of
    `finrocket_sim.control.spin` predicts: the eigenvalues of its closed-loop transition
    per sample, to the power N, largest first. Valid for a rocket the same at every roll
    angle (``ideal``, no fin bias); the plant is the MuJoCo rig linearized at the spin
    (`finrocket_sim.nonlinear.linearize`, fins at the trim that holds the rate)."""
    ctl, p, rate = case.controller, case.params, case.roll_rate
    law = ctl.law
    if case.config == "rig":
        a, b, c, names = design.plant_model(p, "rig", roll_mode=law.roll_mode, roll_rate=rate)
    else:
        a, b, c, names = _ideal_attitude_plant(p, law.roll_mode, rate)
    pd = spin.spin_plant(a, b, c, names, law.dt, rate, spin.resolver_lag(ctl))
    lam = np.linalg.eigvals(np.asarray(design.closed_loop(pd, law.lti()).A))
    lam = lam ** case.period_samples
    return lam[np.argsort(-np.abs(lam), kind="stable")]


def _ideal_attitude_plant(p: Params, roll_mode: str, rate: float):
    """(A, B, C, names) of the ``ideal`` rig at a spin, the attitude states the loop feeds
    back (the roll angle only in roll-angle mode), input the channel commands as fin
    angles, output the attitude y (the form of `design.plant_model`)."""
    # MuJoCo, only here
    from finrocket_sim.nonlinear.linearize import linearize, trim_roll_rate

    lin = linearize(p, "ideal", euler_rates=(rate, 0.0, 0.0),
                    command=trim_roll_rate(p, "ideal", rate))
    wanted = [s for s in ATTITUDE_NAMES if roll_mode == "angle" or s != "phi"]
    keep = [lin.state_names.index(s) for s in wanted]
    c = np.zeros((len(ATTITUDE_NAMES), len(wanted)))
    for j, s in enumerate(wanted):
        c[ATTITUDE_NAMES.index(s), j] = 1.0
    return (lin.A[np.ix_(keep, keep)], lin.B[keep] @ mixing.MIX, c, tuple(wanted))


def _complex_lists(z) -> dict:
    z = np.atleast_1d(np.asarray(z, dtype=complex))
    return {"re": [float(v.real) for v in z], "im": [float(v.imag) for v in z]}


def floquet_report(controller: Controller, params: Params, roll_rate: float, *,
                   fin_bias=DEFAULT_BIAS,
                   config: str = "rig", settle: float = SETTLE_S, step: float = 1e-4,
                   halving: bool = True, measure: bool = False) -> dict:
    """The Floquet figures of a controller spinning at roll_rate [rad/s] on the nonlinear
    rig, JSON-ready (plain floats and lists, degrees only where a key says so).

    fin_bias: the four fins' zero errors [rad]; settle [s]; step: the finite-difference
    step (module docstring); halving: also at step / 2, for the error estimate;
    measure: also fly a 1 deg pitch disturbance and compare its decay (`measure_decay`).
    ValueError unless the roll period is a whole number of controller samples."""
    case = SpinCase(controller, params, roll_rate, fin_bias=tuple(fin_bias), config=config,
                    settle=settle)
    n_per = case.period_samples
    study = step_study(case, step=step) if halving else None
    m = study["monodromy"] if study else monodromy(case, step=step)
    f = study["multipliers"] if study else multipliers(m)
    largest = abs(f["largest"])
    period = n_per * case.dt
    out = {
        "controller": controller.name, "preset": params.name, "config": config,
        "controller_rate_hz": 1.0 / case.dt, "roll_rate_deg_s": math.degrees(roll_rate),
        "fin_bias_deg": [math.degrees(b) for b in fin_bias], "settle_s": settle,
        "period_s": period, "period_samples": n_per, "perturbed_sample": case.k0,
        "states": list(m.names), "step": step, "orbit_closure": m.closure,
        "multipliers": _complex_lists(f["others"]),
        "roll_phase_multiplier": _complex_lists(f["roll_phase"]),
        "largest_multiplier": _complex_lists(f["largest"]),
        "largest_magnitude": largest,
        "predicted_decay_per_period": largest,
        "time_constant_s": -period / math.log(largest) if 0.0 < largest < 1.0 else None,
        "stable": largest < 1.0,
        "step_error_estimate": None,
    }
    if study:
        out["step_error_estimate"] = study["error_estimate"]
        out["largest_magnitude_half_step"] = float(abs(study["others_half"][0]))
    if measure:
        d = measure_decay(case)
        got = d["envelope"]["decay_per_period"]
        out["measured"] = {"amplitude_deg": math.degrees(d["amplitude"]),
                           "periods": d["periods"], "skip": d["skip"],
                           "decay_per_period": got,
                           "decay_per_period_pitch_only": d["pitch_only"]["decay_per_period"],
                           "envelope_peaks_deg": [math.degrees(v)
                                                  for v in d["envelope"]["peaks"]],
                           "agreement_pct": 100.0 * abs(got - largest) / largest}
    return out


def main(argv=None) -> int:
    """``python -m finrocket_sim.runs.floquet --rate 720``: the figures, printed."""
    import argparse

    from finrocket_sim.control.files import load_controller
    from finrocket_sim.core.jsonio import dumps
    from finrocket_sim.core.shipped import find_input
    from finrocket_sim.params.presets import load_preset

    ap = argparse.ArgumentParser(prog="python -m finrocket_sim.runs.floquet",
                                 description="Floquet multipliers of the spinning loop")
    ap.add_argument("--rate", type=float, default=720.0, help="roll rate [deg/s]")
    ap.add_argument("--controller", default="lqr.yaml")
    ap.add_argument("--preset", default="paper")
    ap.add_argument("--config", choices=("ideal", "rig"), default="rig")
    ap.add_argument("--bias", type=float, nargs=4, default=DEFAULT_BIAS_DEG,
                    metavar="DEG", help="the four fins' zero errors [deg]")
    ap.add_argument("--measure", action="store_true",
                    help="also measure the decay of a 1 deg pitch disturbance")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    p = load_preset(args.preset)
    ctl = load_controller(find_input(args.controller, "controllers"), p)
    r = floquet_report(ctl, p, math.radians(args.rate),
                       fin_bias=[math.radians(b) for b in args.bias], config=args.config,
                       measure=args.measure)
    if args.json:
        print(dumps(r, indent=2))
        return 0
    print(f"{r['controller']} on {r['config']} at {r['roll_rate_deg_s']:g} deg/s, fin zero "
          f"errors {r['fin_bias_deg']} deg: period {r['period_s']:g} s "
          f"({r['period_samples']} samples)")
    for re, im in zip(r["multipliers"]["re"], r["multipliers"]["im"], strict=True):
        if abs(complex(re, im)) > 1e-3:
            print(f"  {re:+.5f} {im:+.5f}j   |{abs(complex(re, im)):.5f}|")
    print(f"largest |multiplier| {r['largest_magnitude']:.4f} (predicted decay per period; "
          f"step error estimate {r['step_error_estimate']:.1e}); roll phase "
          f"{r['roll_phase_multiplier']['re'][0]:.6f}; orbit closure {r['orbit_closure']:.1e}")
    if "measured" in r:
        ms = r["measured"]
        print(f"measured decay per period {ms['decay_per_period']:.4f}: "
              f"{ms['agreement_pct']:.1f} % from the prediction")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
