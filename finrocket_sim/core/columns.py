"""The column table: every column of a trajectory and of a rig log, and how the two map.

A trajectory (`finrocket_sim.core.trajectory.Trajectory`, its CSV) names a column by the
quantity and its unit (``theta_deg``, ``phidot_deg_s``); `TRAJECTORY_TABLE` lists them in
the order a run writes them, with the backends that write each. A rig log
(`finrocket_sim.io.riglog`) names what the rig's computer sends and its sensors report
(``delta1_cmd_deg``, ``p_deg_s``); `RIG_LOG_TABLE` lists its standard columns in file
order. The two meet twice, and not symmetrically:

- `SIMULATED_RIG_LOG`: the trajectory column a simulated log (``synth-log``) writes into
  each rig-log column: the commands and servo angles as they are, attitude and rates as
  the simulated IMU reports them (``imu_*``);
- `RIG_LOG_READ_AS`: the trajectory column a rig log's column is compared as: the IMU's
  attitude as the gimbal angles, its body rates p, q, r as the Euler rates (equal to first
  order in the gimbal angles).

Writers and readers take their names from here (the tuples below, `backend_columns`,
`state_column`, `reference_column`, `error_column`, `model_column`), so that each name is
spelled in one place.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = [
    "AIR", "BACKENDS", "BODY_RATES", "CHANNEL_COMMANDS", "EULER_ANGLES", "EULER_RATES",
    "FIN_ANGLES", "FIN_COMMANDS", "IMU_ANGLES", "IMU_RATES", "LOG_ATTITUDE", "LOG_FIN_COMMANDS",
    "LOG_FIN_MEASURED", "LOG_FLAGS", "LOG_OPTIONAL", "LOG_RATES", "LOG_REQUIRED", "LOG_SEQ",
    "MODEL_PREFIXES", "RIG_LOG_READ_AS", "RIG_LOG_TABLE", "SIMULATED_RIG_LOG", "TIME",
    "TRACKED_SIGNALS", "TRAJECTORY_TABLE", "RigLogColumn", "TrajectoryColumn", "backend_columns",
    "error_column", "model_column", "reference_column", "state_column",
]

#: sample time [s], the first column of both formats
TIME = "t_s"

# --- trajectory columns ----------------------------------------------------------------
#: the backends that write trajectories (`finrocket_sim.runs.runner.BACKENDS`)
BACKENDS = ("linear", "nonlinear")
#: commanded fin deflections [deg]
FIN_COMMANDS = tuple(f"delta{i}_deg" for i in range(1, 5))
#: gimbal angles roll, pitch, yaw [deg] (roll unwrapped)
EULER_ANGLES = ("phi_deg", "theta_deg", "psi_deg")
#: gimbal (3-2-1 Euler) rates [deg/s]
EULER_RATES = ("phidot_deg_s", "thetadot_deg_s", "psidot_deg_s")
#: true body rates p, q, r [deg/s]
BODY_RATES = ("p_deg_s", "q_deg_s", "r_deg_s")
#: actual fin angles [deg]
FIN_ANGLES = tuple(f"fin{i}_deg" for i in range(1, 5))
#: the IMU's body rates [deg/s] (saturated and noisy in the rig configuration)
IMU_RATES = ("imu_p_deg_s", "imu_q_deg_s", "imu_r_deg_s")
#: the IMU's attitude [deg] (roll wrapped to +-180 deg)
IMU_ANGLES = ("imu_phi_deg", "imu_theta_deg", "imu_psi_deg")
#: the air the rocket saw: speed along the tunnel and the cross-flow [m/s]
AIR = ("air_speed_m_s", "wind_v_m_s", "wind_w_m_s")
#: channel commands U_theta, U_psi, U_phi a controller applies [deg]
#: (`finrocket_sim.control.mixing.COMMAND_NAMES` with their unit)
CHANNEL_COMMANDS = ("U_theta_deg", "U_psi_deg", "U_phi_deg")
#: the signals a closed loop can track, in the order controllers list them (pitch, yaw,
#: then roll by angle or by rate); each has a reference and an error column
TRACKED_SIGNALS = ("theta_deg", "psi_deg", "phi_deg", "phidot_deg_s")

_STATE_COLUMNS = dict(zip(("phi", "theta", "psi", "phidot", "thetadot", "psidot"),
                          (*EULER_ANGLES, *EULER_RATES), strict=True))


def state_column(state: str) -> str:
    """The column of a gimbal state (`finrocket_sim.core.names.STATE_NAMES` angle or rate):
    ``theta`` -> ``theta_deg``, ``phidot`` -> ``phidot_deg_s``."""
    return _STATE_COLUMNS[state]


def reference_column(signal: str) -> str:
    """The closed loop's reference of a tracked signal column: ``ref_theta_deg``."""
    return f"ref_{signal}"


def error_column(signal: str) -> str:
    """The closed loop's tracking error (reference minus true value): ``err_theta_deg``."""
    return f"err_{signal}"


@dataclass(frozen=True)
class TrajectoryColumn:
    """One trajectory column: name (its unit's suffix included), unit, what it holds, the
    backends that write it, and whether only a closed-loop run writes it."""

    name: str
    unit: str
    meaning: str
    backends: tuple[str, ...] = BACKENDS
    closed_loop_only: bool = False


def _group(names, unit: str, meaning: str, **kw) -> list[TrajectoryColumn]:
    return [TrajectoryColumn(n, unit, meaning, **kw) for n in names]


_NONLINEAR = ("nonlinear",)
_SAMPLED = (
    TrajectoryColumn(TIME, "s", "sample time"),
    *_group(FIN_COMMANDS, "deg", "fin command (closed loop: controller plus disturbance)"),
    *_group(EULER_ANGLES, "deg", "gimbal angle (roll unwrapped)"),
    *_group(EULER_RATES, "deg/s", "gimbal (Euler) rate"),
    *_group(BODY_RATES, "deg/s", "true body rate", backends=_NONLINEAR),
    *_group(FIN_ANGLES, "deg", "actual fin angle (servo)", backends=_NONLINEAR),
    *_group(IMU_RATES, "deg/s", "IMU body rate", backends=_NONLINEAR),
    *_group(IMU_ANGLES, "deg", "IMU attitude (roll wrapped to +-180 deg)",
            backends=_NONLINEAR),
    TrajectoryColumn(AIR[0], "m/s", "air speed along the tunnel", _NONLINEAR),
    *_group(AIR[1:], "m/s", "cross-flow (tunnel y, z)", backends=_NONLINEAR),
    *_group(CHANNEL_COMMANDS, "deg", "channel command the controller applies",
            closed_loop_only=True),
)
_UNIT = {c.name: c.unit for c in _SAMPLED}
#: every trajectory column, in the order runs write them (a run writes a subsequence)
TRAJECTORY_TABLE: dict[str, TrajectoryColumn] = {c.name: c for c in (
    *_SAMPLED,
    *(c for s in TRACKED_SIGNALS for c in (
        TrajectoryColumn(reference_column(s), _UNIT[s], f"reference of {s}",
                         closed_loop_only=True),
        TrajectoryColumn(error_column(s), _UNIT[s], f"reference minus {s}",
                         closed_loop_only=True))),
)}


def backend_columns(backend: str, *, closed_loop: bool = False) -> tuple[str, ...]:
    """The columns `backend` writes, in file order: all of them in open loop; in closed loop
    those it may write (a run has the reference and error columns of what it tracks, and a
    rig plant flown without wind no air columns)."""
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {', '.join(BACKENDS)}, got {backend!r}")
    return tuple(c.name for c in TRAJECTORY_TABLE.values()
                 if backend in c.backends and (closed_loop or not c.closed_loop_only))


# --- rig-log columns -------------------------------------------------------------------
#: commanded angles of fins 1..4 [deg]
LOG_FIN_COMMANDS = tuple(f"delta{i}_cmd_deg" for i in range(1, 5))
#: measured angles of fins 1..4 [deg]
LOG_FIN_MEASURED = tuple(f"delta{i}_meas_deg" for i in range(1, 5))
#: IMU Euler angles roll, pitch, yaw [deg]
LOG_ATTITUDE = ("phi_deg", "theta_deg", "psi_deg")
#: IMU body rates p, q, r [deg/s]
LOG_RATES = ("p_deg_s", "q_deg_s", "r_deg_s")
#: the newest telemetry frame's sequence number and status flags
LOG_SEQ, LOG_FLAGS = "seq", "flags"
#: columns every rig log has: time, commanded fins, IMU attitude and rates
LOG_REQUIRED = (TIME, *LOG_FIN_COMMANDS, *LOG_ATTITUDE, *LOG_RATES)
#: the standard optional columns: measured fins, sequence number, status flags
LOG_OPTIONAL = (*LOG_FIN_MEASURED, LOG_SEQ, LOG_FLAGS)
#: prefixes of the model columns a rig log may carry (``linear_theta_deg``)
MODEL_PREFIXES = ("linear", "nonlinear")


def model_column(prefix: str, name: str) -> str:
    """A model's copy of a rig-log column: ``model_column("linear", "theta_deg")`` is
    ``linear_theta_deg``."""
    return f"{prefix}_{name}"


@dataclass(frozen=True)
class RigLogColumn:
    """One standard rig-log column: name, unit (the log's spelling, ``1``: a count), what it
    holds, whether every log has it; the trajectory column a simulated log takes it from
    and the one it is compared as (None: no such column)."""

    name: str
    unit: str
    meaning: str
    required: bool
    simulated_from: str | None
    read_as: str | None


def _log_group(names, unit: str, meaning: str, required: bool, simulated_from,
               read_as) -> list[RigLogColumn]:
    return [RigLogColumn(n, unit, meaning, required, s, r)
            for n, s, r in zip(names, simulated_from, read_as, strict=True)]


#: every standard rig-log column, in file order (`finrocket_sim.io.riglog.rig_log_columns`)
RIG_LOG_TABLE: dict[str, RigLogColumn] = {c.name: c for c in (
    RigLogColumn(TIME, "s", "sample time", True, TIME, TIME),
    *_log_group(LOG_FIN_COMMANDS, "deg", "fin command sent", True, FIN_COMMANDS,
                FIN_COMMANDS),
    # a simulated log holds what the simulated IMU reports; a log is compared as the true state
    *_log_group(LOG_ATTITUDE, "deg", "IMU attitude (roll wrapped to +-180 deg)", True,
                IMU_ANGLES, EULER_ANGLES),
    *_log_group(LOG_RATES, "deg/s", "IMU body rate", True, IMU_RATES, EULER_RATES),
    *_log_group(LOG_FIN_MEASURED, "deg", "measured fin angle (servo)", False, FIN_ANGLES,
                FIN_ANGLES),
    RigLogColumn(LOG_SEQ, "1", "telemetry frame sequence number", False, None, None),
    RigLogColumn(LOG_FLAGS, "1", "telemetry status flags", False, None, None),
)}

# --- the mapping -----------------------------------------------------------------------
#: rig-log column -> the trajectory column a simulated log writes into it
SIMULATED_RIG_LOG: dict[str, str] = {c.name: c.simulated_from for c in RIG_LOG_TABLE.values()
                                     if c.simulated_from is not None}
#: rig-log column -> the trajectory column it is compared as
RIG_LOG_READ_AS: dict[str, str] = {c.name: c.read_as for c in RIG_LOG_TABLE.values()
                                   if c.read_as is not None}
