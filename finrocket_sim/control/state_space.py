"""A user's own discrete controller: x[k+1] = Ak x + Bk w, out = Ck x + Dk w at period dt.

Inputs w are named, each one of: an attitude state (``phi``, ``theta``, ``psi``,
``phidot``, ``thetadot``, ``psidot``), a reference ``ref_<name>`` or a tracking error
``e_<name>`` = reference - measurement, for the names the controller tracks (theta, psi,
and phi or phidot by its roll mode). Outputs are named channel commands (``U_theta``,
``U_psi``, ``U_phi``); a command not produced is 0. ``integrators`` lists the states
the interface's anti-windup may clamp.
"""

from __future__ import annotations

import numpy as np

from finrocket_sim.control.interface import ATTITUDE_NAMES, ROLL_MODES, ControllerError, LinearLaw
from finrocket_sim.control.mixing import COMMAND_NAMES


def input_names(roll_mode: str) -> tuple:
    """Every input name a state-space controller may use."""
    tracked = ("theta", "psi", ROLL_MODES[roll_mode])
    return (*ATTITUDE_NAMES, *(f"ref_{t}" for t in tracked), *(f"e_{t}" for t in tracked))


def state_space_law(ak, bk, ck, dk, *, dt: float, inputs, outputs, delay: int = 1,
                    roll_mode: str = "rate", integrators=()) -> LinearLaw:
    """The LinearLaw of a named discrete state space (module docstring)."""
    ak, bk, ck, dk = (np.atleast_2d(np.asarray(m, dtype=float)) for m in (ak, bk, ck, dk))
    n, ni, no = (0 if ak.size == 0 else ak.shape[0]), len(inputs), len(outputs)
    expect = {"A": (n, n), "B": (n, ni), "C": (no, n), "D": (no, ni)}
    for name, m in zip("ABCD", (ak, bk, ck, dk), strict=True):
        if n == 0 and name in "ABC" and m.size == 0:
            continue  # a static gain: no states
        if m.shape != expect[name]:
            raise ControllerError(f"state_space.{name} has shape {m.shape}; with {n} states, "
                                  f"{ni} inputs and {no} outputs it must be {expect[name]}")
    if n == 0:
        ak, bk, ck = np.zeros((0, 0)), np.zeros((0, ni)), np.zeros((no, 0))
    tracked = ("theta", "psi", ROLL_MODES[roll_mode])
    allowed = input_names(roll_mode)
    nv = 9 + 3 * delay
    sel = np.zeros((ni, nv))  # w = sel (y, r, pending)
    for i, name in enumerate(inputs):
        if name not in allowed:
            raise ControllerError(f"state_space input '{name}' is not one of "
                                  f"{', '.join(allowed)}")
        if name in ATTITUDE_NAMES:
            sel[i, ATTITUDE_NAMES.index(name)] = 1.0
        else:
            t = tracked.index(name.split("_", 1)[1])
            sel[i, 6 + t] = 1.0
            if name.startswith("e_"):
                sel[i, ATTITUDE_NAMES.index(tracked[t])] = -1.0
    place = np.zeros((3, no))
    for j, name in enumerate(outputs):
        if name not in COMMAND_NAMES:
            raise ControllerError(f"state_space output '{name}' is not one of "
                                  f"{', '.join(COMMAND_NAMES)}")
        place[COMMAND_NAMES.index(name), j] = 1.0
    ints = tuple(int(i) for i in integrators)
    if any(not 0 <= i < n for i in ints):
        raise ControllerError(f"state_space.integrators must be state indices 0..{n - 1}")
    return LinearLaw(A=ak, B=bk @ sel, C=place @ ck, D=place @ dk @ sel, dt=dt, delay=delay,
                     roll_mode=roll_mode, integrators=ints,
                     state_names=tuple(f"x{i}" for i in range(n)), kind="state_space")
