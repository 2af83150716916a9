"""What ``rig drive`` commands: a schedule of fin commands over time.

A :class:`CommandSchedule` is built in (the paper's experiment steps,
:func:`paper_step_schedule`) or read from a scenario file
(:func:`schedule_from_scenario`); :func:`resolve_schedule` takes either spelling.
A closed-loop scenario (``controller:``) gives a schedule with a ``loop``
(:class:`~finrocket_sim.rig.drive.closed_loop.RigLoop`): its command depends on the rig's
telemetry, :meth:`CommandSchedule.command`.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from finrocket_sim.params import paper
from finrocket_sim.rig.drive.options import DriveConfigError
from finrocket_sim.runs.scenario import load_scenario

__all__ = ["CommandSchedule", "paper_step_schedule", "schedule_from_scenario", "resolve_schedule"]


@dataclass(frozen=True)
class CommandSchedule:
    """What to command and for how long.

    Attributes:
        name: For the log.
        duration_s: Length of the run [s].
        command_at: ``t [s] -> (4,) fin commands [rad]`` (before the safety limits).
        params: The preset the scenario names (None: the caller's choice).
        config: Nonlinear configuration the scenario names (None: not given).
        seed: Seed the scenario names (IMU noise of the nonlinear ``rig`` model).
        air_speed_m_s: Mean air speed of the scenario (None: the preset's).
        notes: Remarks for the log (e.g. what of the scenario the drive ignores).
        loop: The closed loop (:class:`~finrocket_sim.rig.drive.closed_loop.RigLoop`) of a
            closed-loop scenario, None for an open-loop schedule; ``command_at`` is
            then its disturbance inputs alone.
    """

    name: str
    duration_s: float
    command_at: Callable[[float], np.ndarray]
    params: Any = None
    config: str | None = None
    seed: int | None = None
    air_speed_m_s: float | None = None
    notes: tuple[str, ...] = ()
    loop: Any = None

    def command(self, t: float, telemetry=None) -> np.ndarray:
        """The fin command [rad] of the cycle at t (before the safety limits): the
        schedule's, or its controller's on the newest TELEMETRY plus the disturbances.

        Raises:
            ValueError: The controller's output is not finite or out of range.
        """
        if self.loop is None:
            return self.command_at(t)
        return self.loop.command(t, telemetry)


def paper_step_schedule(
    axis: str = "pitch", *, hold_s: float | None = None, t_step: float = 0.0
) -> CommandSchedule:
    """The paper's experiment input (Eq. 47) as a step at ``t_step`` held ``hold_s``.

    Args:
        axis: ``pitch`` (U = [8 0 -8 0] deg), ``yaw`` ([0 8 0 -8]) or ``roll``
            ([-20 -20 -20 -20]).
        hold_s: How long the step is held [s] (default: the paper's 13 s).
        t_step: Time of the step [s]; zero before it.

    Returns:
        A schedule of duration ``t_step + hold_s``.
    """
    if axis not in paper.EXPERIMENT_INPUTS_DEG:
        raise DriveConfigError(
            f"paper step axis must be one of {', '.join(paper.EXPERIMENT_INPUTS_DEG)}, got {axis!r}"
        )
    hold = paper.PITCH_SETTLING_S if hold_s is None else float(hold_s)
    u = np.radians(paper.EXPERIMENT_INPUTS_DEG[axis])
    zero = np.zeros(4)

    def command_at(t: float) -> np.ndarray:
        return u.copy() if t >= t_step else zero.copy()

    return CommandSchedule(name=f"paper:{axis}", duration_s=t_step + hold, command_at=command_at)


def schedule_from_scenario(path: str | os.PathLike) -> CommandSchedule:
    """A schedule from a scenario file (``finrocket_sim.runs.scenario.load_scenario``).

    The fin commands are the scenario's input signals evaluated at the drive's
    cycle times (:meth:`Scenario.fin_commands`); the preset, configuration,
    seed and mean air speed are passed on for the models.  The scenario's wind
    variations and initial state cannot be imposed on a real tunnel: they are
    ignored, with a note.

    Raises:
        DriveConfigError: The scenario module is missing, or the file is invalid
            (the message is the scenario loader's).
    """
    try:
        sc = load_scenario(path)
    except (ValueError, OSError) as exc:  # ScenarioError, ParamError are ValueErrors
        raise DriveConfigError(str(exc)) from exc

    def command_at(t: float) -> np.ndarray:
        return np.asarray(sc.fin_commands(np.array([float(t)]))[0], dtype=float)

    notes = []
    if sc.wind.varies or sc.wind.has_crossflow:
        notes.append(
            "the scenario's wind variations are not imposed on the tunnel; "
            "the models run at its mean air speed"
        )
    ini = sc.initial
    if any(v != 0.0 for v in (*ini.euler, *ini.euler_rates, *ini.fins)):
        notes.append(
            "the scenario's initial state is ignored: the models start at rest "
            "at neutral, like the rig"
        )
    loop = None
    if sc.closed_loop:
        # the control layer (python-control): only a closed-loop scenario needs it
        from finrocket_sim.rig.drive.closed_loop import RigLoop

        loop = RigLoop(sc)
        ctl = loop.controller
        notes.append(
            f"closed loop: controller '{ctl.name}' ({ctl.law.kind}, {ctl.rate_hz:g} Hz, "
            f"delay {ctl.delay} sample(s)) on the rig's telemetry, its command through the "
            "limiter; delta*_cmd_deg is the command sent (controller plus the scenario's "
            "inputs); the models fly their own copies of the controller on their own "
            "outputs (their columns are not a replay of the rig's commands)"
        )
    return CommandSchedule(
        name=sc.name,
        duration_s=float(sc.duration),
        command_at=command_at,
        params=sc.params,
        config=sc.config,
        seed=int(sc.seed),
        air_speed_m_s=float(sc.mean_air_speed()),
        notes=tuple(notes),
        loop=loop,
    )


def resolve_schedule(spec: str) -> CommandSchedule:
    """``paper:pitch`` / ``paper:yaw`` / ``paper:roll`` (built in) or a scenario file path."""
    if spec.startswith("paper:"):
        return paper_step_schedule(spec.split(":", 1)[1])
    return schedule_from_scenario(spec)
