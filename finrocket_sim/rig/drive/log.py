"""What a ``rig drive`` log holds: its columns, its metadata and one row per cycle.

The file format is :mod:`finrocket_sim.io.riglog`; a drive log has the standard
columns with measured fins, ``seq`` and ``flags``, then the link columns
(:data:`LINK_COLUMNS`), then the models' columns (in closed loop first the rig
controller's ``ref_<signal>`` and ``U_*_deg`` columns, and per model its own command and
channel commands: :mod:`finrocket_sim.rig.drive.closed_loop`).  Its metadata records what
:func:`~finrocket_sim.rig.model_bank.replay_models` needs to reproduce the model
columns from the log alone.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from finrocket_sim.io.riglog import rig_log_columns
from finrocket_sim.io.riglog.schema import FIN_LIMIT_DEG, RATE_LIMIT_DEG_S
from finrocket_sim.rig.drive.host_link import HostLink
from finrocket_sim.rig.drive.options import DriveOptions
from finrocket_sim.rig.drive.summary import summary_path
from finrocket_sim.rig.limiter import CommandLimiter
from finrocket_sim.rig.model_bank import wrap_deg
from finrocket_sim.rig.protocol import TelemetryStatus
from finrocket_sim.rig.schedule import CommandSchedule

__all__ = ["LINK_COLUMNS", "NOT_SENT", "drive_columns", "drive_log_meta", "log_row"]

LINK_COLUMNS: dict[str, str] = {
    "cmd_seq": "1",
    "cmd_flags": "1",
    "rig_t_s": "s",
    "rig_cmd_seq": "1",
    "telemetry_age_s": "s",
}
"""Extra log columns of ``rig drive`` and their units.

``cmd_seq``: sequence number of the COMMAND sent in this cycle; ``cmd_flags``:
its :class:`CommandFlags` (1 = NEUTRAL); ``rig_t_s``: rig time of the newest
TELEMETRY; ``rig_cmd_seq``: the last COMMAND the rig says it applied;
``telemetry_age_s``: how old the newest TELEMETRY was when the cycle started.
``seq`` and ``flags`` are the newest TELEMETRY frame's sequence number and
:class:`TelemetryStatus` flags.  In the final row of a run whose link was down,
``cmd_flags`` also has :data:`NOT_SENT` (0x8000, never on the wire): the
neutral command could not be sent and ``cmd_seq`` is the last one that was.
"""

NOT_SENT = 0x8000
"""Log-only ``cmd_flags`` bit: this row's command could not be sent (link down)."""


def drive_columns(model_columns: list[str]) -> list[str]:
    """The log columns of ``rig drive`` for the given model columns."""
    return [
        *rig_log_columns(measured_fins=True, seq=True, flags=True),
        *LINK_COLUMNS,
        *model_columns,
    ]


def drive_log_meta(
    *,
    log_path: Path,
    device: str,
    schedule: CommandSchedule,
    params,
    options: DriveOptions,
    link: HostLink,
    limiter: CommandLimiter,
    model_timestep_s: float,
    air_speed_m_s: float,
) -> dict[str, Any]:
    """The metadata of a drive log (for :class:`~finrocket_sim.io.riglog.RigLogWriter`).

    ``synthetic`` comes from the first TELEMETRY's ``EMULATED`` flag unless the
    options force it; ``rig_id`` from the options, else the rig's ACK ident.
    """
    o = options
    tel = link.latest
    assert tel is not None
    synthetic = bool(tel.status & TelemetryStatus.EMULATED) if o.synthetic is None else o.synthetic
    ack = link.ack
    rig_id = o.rig_id or (ack.ident if ack is not None and ack.ident else "rig")
    meta: dict[str, Any] = {
        "rig_id": rig_id,
        "air_speed_m_s": air_speed_m_s,
        "sample_rate_hz": o.rate_hz,
        "synthetic": synthetic,
        "units": {**LINK_COLUMNS, **_loop_units(schedule, o)},
        "source": "finrocket-sim rig drive",
        "scenario": schedule.name,
        "device": device,
        "codec": link.codec.name,
        "preset": params.name,
        "model_timestep_s": repr(model_timestep_s),
        "model_air_speed_m_s": repr(air_speed_m_s),
        "linear_model": "paper analytic A B, zero-order hold per cycle" if o.linear else "none",
        "nonlinear_config": o.nonlinear_config or "none",
        "model_seed": str(o.seed),
        "max_deflection_deg": repr(math.degrees(limiter.max_deflection_rad)),
        "max_rate_deg_s": repr(math.degrees(limiter.max_rate_rad_s)),
        "summary": summary_path(log_path).name,
    }
    if schedule.loop is not None:
        meta.update(schedule.loop.meta())
    notes = [
        "delta*_cmd_deg: the command as sent, after the deflection and slew limits; "
        "seq, flags: newest TELEMETRY frame; the last row is the stop cycle "
        "(NEUTRAL)",
        *schedule.notes,
    ]
    meta["notes"] = "\n".join(notes)
    return meta


def _loop_units(schedule: CommandSchedule, o: DriveOptions) -> dict[str, str]:
    """Units of a closed loop's columns (references, channel commands), none open loop."""
    if schedule.loop is None:
        return {}
    prefixes = (("linear",) if o.linear else ()) + (("nonlinear",) if o.nonlinear_config else ())
    return schedule.loop.column_units(prefixes)


def log_row(
    t: float,
    cmd_deg: np.ndarray,
    cmd_seq: int,
    cmd_flags: int,
    link: HostLink,
    now: float,
    model_out: list[float],
) -> tuple[list[float], bool]:
    """One drive log row, in :func:`drive_columns` order.

    Args:
        t: The cycle's time [s].
        cmd_deg: The fin command sent [deg].
        cmd_seq: Its sequence number.
        cmd_flags: Its flags (with :data:`NOT_SENT` if it could not be sent).
        link: The link (newest TELEMETRY and its arrival time).
        now: Monotonic time of the row.
        model_out: The models' outputs, in their columns' order.

    Returns:
        (row, clipped): the IMU attitude wrapped to [-180, 180) deg, rates and measured
        fins clipped to the log's ranges; clipped says whether a rate or fin was changed.
    """
    tel = link.latest
    assert tel is not None
    att = wrap_deg(tel.attitude_deg)
    rates = np.asarray(tel.rates_deg_s, dtype=float)
    fins = np.asarray(tel.fins_meas_deg, dtype=float)
    r2 = np.clip(rates, -RATE_LIMIT_DEG_S, RATE_LIMIT_DEG_S)
    f2 = np.clip(fins, -FIN_LIMIT_DEG, FIN_LIMIT_DEG)
    clipped = bool(np.any(r2 != rates) or np.any(f2 != fins))
    row = [
        t,
        *cmd_deg.tolist(),
        *att.tolist(),
        *r2.tolist(),
        *f2.tolist(),
        link.latest_seq,
        int(tel.status),
        cmd_seq,
        cmd_flags,
        float(tel.t_s),
        tel.cmd_seq,
        max(0.0, now - link.latest_rx),
        *model_out,
    ]
    return row, clipped
