"""The sampled-data loop inside the engine: a closed loop on the rig as one engine call.

`fly` (`finrocket_sim.runs.loop`) hands a loop to `fly_in_engine` when the plant is the rig
built for it (`RigPlant(..., law_state=state_size(...))`) and the controller is a linear
law (every shipped kind: LQR, PID, state space) or a compiled flight controller
(`finrocket_sim.control.sil`). The engine plugin ``finrocket.controller``
(src/plugins/controller.c) then does, at every state a simulation reaches, what the loop
and the rig do between engine calls on the per-sample path: the IMU measurement (with its
delay, bias, noise, saturation and roll wrap), the law (roll unwrapping, Euler rates, one
product, channel and fin saturation, roll resolution, the anti-windup clamp, the delay
line), the transport delay, the disturbance, and the rig's servo (range, frame hold,
deadband, slew limiter), written as the next step's servo reference. The same operations in
the same order on the same draws: the same bits as the per-sample path
(tests/runs/test_engine_loop.py).

What travels how (MuJoCo 4.0.1):

- the loop's state, per simulation, in ``plugin_state`` (the law's matrices and states,
  its delay line, the ring of controller outputs the transport delay reads, the servo's
  target, the IMU's past sensor values): what a batch keeps one of per run, and what
  `mujoco.batch.Batch` carries from one engine call to the next;
- what changes from step to step and is drawn in Python (the IMU noise of each instant,
  from each run's own generator as the per-sample path draws it; the references of each
  controller sample; the disturbance of each step) as per-step user data: the engine's
  rollout sets ``userdata`` from its control sequence before every step (``control_spec``
  ``mjSTATE_USERDATA``), and records it after the step with what the loop wrote there
  (the measurement, the command, the channel commands applied), which gives the record
  without a second pass;
- the plugin acts in its ``advance`` callback, which the engine calls once per step after
  the integrator has written the new state (``compute`` runs at each of a Runge-Kutta
  step's stages), and writes ``ctrl``, which the engine's servos read in the next step.

A run is one engine call per stretch of steps: stretches end where a run's air changes
(the aerodynamics reads it from its own plugin state) and are cut so that a call records
at most `STATES_PER_CALL` states over the batch.
"""

from __future__ import annotations

import numpy as np

from finrocket_sim.control import mixing
from finrocket_sim.nonlinear.imperfections import delay_steps

__all__ = ["HEADER", "IO", "STATES_PER_CALL", "fly_in_engine", "state_size"]

#: the plugin_state header (src/plugins/controller.h, LAW_*), name and size, in order
HEADER = (("armed", 1), ("step", 1), ("acted", 1), ("last", 1), ("nx", 1), ("delay", 1),
          ("nint", 1), ("cs", 1), ("ss", 1), ("extra", 1), ("ring", 1), ("imu_delay", 1),
          ("rig", 1), ("resolve", 1), ("sil", 1), ("fin_limit", 1), ("channel_limit", 3),
          ("servo_active", 1), ("frame_ratio", 1), ("deadband", 1), ("dmax", 1),
          ("deflection", 1), ("gyro_noise", 1), ("attitude_noise", 1), ("gyro_range", 1),
          ("bias", 3), ("cutoff", 1), ("nlink", 1), ("tunnel_quat", 4), ("site_quat", 4),
          ("tunnel_inv", 4), ("actuator", 4), ("have_phi", 1), ("phi", 1), ("u_applied", 3),
          ("mix", 12), ("unmix", 12), ("at_links", 1), ("at_matrix", 1), ("at_ints", 1),
          ("at_cint", 1), ("at_x", 1), ("at_pending", 1), ("at_pending_fins", 1),
          ("at_ring", 1), ("at_held", 1), ("at_target", 1), ("at_imu", 1), ("at_command", 1),
          ("at_sil", 1), ("lead", 1))
_AT = {}
_n = 0
for _name, _size in HEADER:
    _AT[_name] = slice(_n, _n + _size)
    _n += _size
HEADER_SIZE = _n
#: the per-step user data (controller.h, IO_*): inputs, then what the loop writes
IO = {"noise": slice(0, 6), "ref": slice(6, 9), "dist": slice(9, 13),
      "imu_euler": slice(13, 16), "imu_gyro": slice(16, 19), "fin_ctrl": slice(19, 23),
      "command": slice(23, 27), "u_applied": slice(27, 30), "controller_fins": slice(30, 34),
      "fault": slice(34, 35)}
IO_SIZE = 35
#: most links of the kinematic chain to the IMU a state is sized for (the rig has 6)
MAX_LINKS = 16
#: most recorded states per engine call, over the batch: about 50 MB of states and user data
STATES_PER_CALL = 100_000


def _sections(nx: int, delay: int, nint: int, ring: int, imu_delay: int, sil_words: int):
    """(name, size) of the sections after the header, in order."""
    nz = nx + 9 + 3 * delay
    return (("links", 10 * MAX_LINKS), ("matrix", (3 + nx) * nz), ("ints", nint),
            ("cint", 3 * nint), ("x", nx), ("pending", 3 * delay),
            ("pending_fins", 4 * delay), ("ring", 4 * ring), ("held", 4), ("target", 4),
            ("imu", 7 * (imu_delay + 1)), ("command", 4), ("sil", sil_words))


def _ring(controller_steps: int, max_extra: int) -> int:
    """Entries of the ring of controller outputs: the transport delay reaches back
    max_extra steps, the sample before it and the newest."""
    return int(max_extra) // int(controller_steps) + 3


def state_size(controller, controller_steps: int, max_extra: int, params) -> int:
    """plugin_state entries a loop of `controller` needs on a rig of `params`: with a
    transport delay of at most max_extra physics steps."""
    law = controller.law
    nx, nint = law.nx, len(law.integrators)
    sections = _sections(nx, controller.delay, nint, _ring(controller_steps, max_extra),
                         delay_steps(params), getattr(controller, "state_words", 0))
    return HEADER_SIZE + sum(size for _, size in sections)


def _pack(plant, controller, timing, extra: np.ndarray) -> tuple[np.ndarray, dict]:
    """(nsim, law_state) the loop's state at its start, and where its sections lie."""
    b = plant.batch
    nsim = plant.nsim
    law = controller.law
    sil = law.kind == "sil"  # a compiled controller (finrocket_sim.control.sil)
    nx = law.nx
    ints = tuple(law.integrators)
    ring = _ring(timing.controller_steps, int(extra.max()))
    imu_delay = b._imu_delay.steps if b.imu_delayed else 0
    sections = _sections(nx, controller.delay, len(ints), ring, imu_delay,
                         getattr(controller, "state_words", 0))
    st = np.zeros((nsim, b.law_state))
    at, n = {}, HEADER_SIZE
    for name, size in sections:
        at[name] = slice(n, n + size)
        st[:, _AT[f"at_{name}"]] = n
        n += size
    if n > b.law_state:
        raise ValueError(f"the rig's loop state holds {b.law_state} entries; this loop needs {n}")

    def put(name, value):
        st[:, _AT[name]] = value

    put("armed", 1.0)
    put("acted", -1.0)
    put("last", timing.total_steps)
    put("nx", nx)
    put("delay", controller.delay)
    put("nint", len(ints))
    put("cs", timing.controller_steps)
    put("ss", timing.sample_steps)
    st[:, _AT["extra"]] = extra[:, None]
    put("ring", ring)
    put("imu_delay", imu_delay)
    rig = b.config == "rig"
    put("rig", float(rig))
    put("resolve", float(controller.resolve_roll))
    put("lead", getattr(controller, "resolver_lead_s", 0.0))
    put("sil", float(controller.sil_slot + 1) if sil else 0.0)
    put("fin_limit", controller.fin_limit)
    put("channel_limit", controller.channel_limits)
    servo = b._servo_input
    put("servo_active", float(servo.active))
    put("frame_ratio", servo.timestep / servo.frame_period if servo.frame_period > 0 else 0.0)
    put("deadband", servo.deadband)
    st[:, _AT["dmax"]] = b._dmax
    st[:, _AT["deflection"]] = b._deflection
    st[:, _AT["gyro_noise"]] = b._gyro_noise
    st[:, _AT["attitude_noise"]] = b._attitude_noise
    st[:, _AT["gyro_range"]] = b._gyro_range
    st[:, _AT["bias"]] = b._gyro_bias
    sensors = b._sensors
    quats, axes, qadrs, dadrs, qpos0s, tunnel_quat, site_quat = sensors._link_arrays
    nlink = len(qadrs)
    if nlink > MAX_LINKS:
        raise ValueError(f"the IMU's chain has {nlink} links; the loop holds {MAX_LINKS}")
    put("cutoff", sensors._cutoff)
    put("nlink", nlink)
    put("tunnel_quat", tunnel_quat)
    put("site_quat", site_quat)
    put("tunnel_inv", b._tunnel_inv)
    put("actuator", b._act)
    put("mix", mixing.MIX.ravel())
    put("unmix", mixing.UNMIX.ravel())
    links = np.concatenate([quats.ravel(), axes.ravel(), qadrs, dadrs, qpos0s])
    st[:, at["links"].start:at["links"].start + links.size] = links
    if not sil:
        st[:, at["matrix"]] = law.step_matrix.ravel()
        st[:, at["ints"]] = ints
        st[:, at["cint"]] = law.C[:, list(ints)].T.ravel()
    else:
        st[:, at["sil"]] = controller.initial_states(nsim)
    st[:, at["held"]] = plant.held_command()
    st[:, at["target"]] = np.broadcast_to(servo.target, (nsim, 4))
    st[:, at["command"]] = plant.held_command()
    return st, at


def fly_in_engine(plant, controller, timing, *, references: dict, disturbance: np.ndarray,
                  extra: np.ndarray, progress=None):
    """`finrocket_sim.runs.loop.fly` on a rig built for the engine-side loop: the same
    arguments (disturbance (nsim or 1, samples, 4), extra (nsim,) transport delays), the
    fields of the same `LoopRecord` (log, controller_fins, diverged, faulted). A run that
    diverges stops in the engine; its records from then on repeat its last."""
    b = plant.batch
    nsim, cs, ss = plant.nsim, timing.controller_steps, timing.sample_steps
    total, n = timing.total_steps, timing.samples
    names = controller.reference_names
    controller.check_references(references)
    refs = np.zeros((timing.updates, 3))
    for i, name in enumerate(names):
        if name in references:
            refs[:, i] = np.broadcast_to(np.asarray(references[name], dtype=float),
                                         (timing.updates,))
    dist = np.broadcast_to(disturbance, (nsim, n, 4))
    state, at = _pack(plant, controller, timing, extra)

    # the instants (a controller or an output sample): one draw each, in order
    instant = np.zeros(total + 1, dtype=bool)
    instant[::cs] = True
    instant[::ss] = True
    steps_of = np.flatnonzero(instant)
    index_of = np.cumsum(instant) - 1  # a state's instant (at an instant)
    noise = np.zeros((nsim, steps_of.size, 6))
    if b.config == "rig":
        noise[:] = b._noise_rows(steps_of.size)

    def inputs(states: np.ndarray) -> np.ndarray:
        """(nsim, len(states), IO_SIZE) the user data of the loop at those states."""
        io = np.zeros((nsim, states.size, IO_SIZE))
        on = instant[states]
        io[:, on, IO["noise"]] = noise[:, index_of[states[on]]]
        on = states % cs == 0
        io[:, on, IO["ref"]] = refs[states[on] // cs]
        io[:, :, IO["dist"]] = dist[:, np.minimum(states // ss, n - 1)]
        return io

    # what the loop wrote at each instant, and the states at the output samples
    written = np.zeros((nsim, steps_of.size, IO_SIZE))
    qpos = np.empty((nsim, n, b.model.nq))
    qvel = np.empty((nsim, n, b.model.nv))
    plant.hold_sample(0)
    written[:, 0] = b.start_law(state, inputs(np.array([0]))[:, 0])
    qpos[:, 0], qvel[:, 0] = b.qpos(), b.qvel()
    longest = max(1, STATES_PER_CALL // nsim)
    if progress is not None:
        longest = min(longest, max(1, total // 50))
    edges = sorted({0, total, *(_air_changes(plant.air, n) * ss).tolist(),
                    *range(0, total, longest)})
    for a, z in zip(edges[:-1], edges[1:], strict=True):
        if a % ss == 0:
            plant.hold_sample(a // ss)
        reached = np.arange(a + 1, z + 1)
        q, v, io = b.advance_law(inputs(reached), strict=plant.strict)
        keep = instant[reached]
        written[:, index_of[reached[keep]]] = io[:, keep]
        out = reached % ss == 0
        qpos[:, reached[out] // ss], qvel[:, reached[out] // ss] = q[:, out], v[:, out]
        plant.record_frames(a, q)
        if progress is not None:
            progress(z / max(total, 1))
    b.end_law(b.law_state_now()[:, at["command"]])
    if progress is not None:
        progress(1.0)

    at_sample = written[:, index_of[::ss]]
    euler, euler_rates, body_rates = b.truth_of(qpos, qvel)
    fins = (at_sample[:, :, IO["fin_ctrl"]] if b.layout.fin_qpos is None
            else qpos[..., b.layout.fin_qpos])
    log = {"fins": at_sample[:, :, IO["command"]], "U": at_sample[:, :, IO["u_applied"]],
           "euler": euler, "euler_rates": euler_rates, "body_rates": body_rates,
           "fin_angles": fins, "imu_gyro": at_sample[:, :, IO["imu_gyro"]],
           "imu_euler": at_sample[:, :, IO["imu_euler"]]}
    controller_fins = written[:, index_of[::cs], IO["controller_fins"]]
    faulted = written[:, :, IO["fault"]].any(axis=(1, 2))
    return {"log": log, "controller_fins": controller_fins,
            "diverged": plant.diverged.copy(), "faulted": faulted}


def _air_changes(air, n: int) -> np.ndarray:
    """The output samples i >= 1 at which some run's air (nsim, n, 3) changes (bit for
    bit): the aerodynamics reads it from its plugin state, set between engine calls."""
    if air is None:
        return np.zeros(0, dtype=np.int64)
    return np.flatnonzero(np.any(air[:, 1:] != air[:, :-1], axis=(0, 2))) + 1
