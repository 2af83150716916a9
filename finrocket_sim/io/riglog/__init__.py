"""Rig log format ``finrocket-rig-log 1``: schema, writer and validating reader.

A rig log is a UTF-8 CSV file with a metadata header::

    # format: finrocket-rig-log 1
    # rig_id: tunnel-A
    # air_speed_m_s: 20.0
    # sample_rate_hz: 200.0
    # software_version: finrocket-sim 0.1.0
    # synthetic: false
    # units: t_s=s, delta1_cmd_deg=deg, ..., p_deg_s=deg/s, ...
    # notes: first line of free text
    # notes: second line
    t_s,delta1_cmd_deg,delta2_cmd_deg,...
    0.0,1.5,-1.5,...

Rules (the reader enforces all of them):

* Line 1 is exactly ``# format: finrocket-rig-log 1``.  Then ``# key: value``
  metadata lines, then one header row, then data rows.  Blank lines are
  ignored anywhere; ``#`` lines after the header row are errors.
* Required metadata: ``rig_id`` (text), ``air_speed_m_s`` (0..400 m/s),
  ``sample_rate_hz`` (> 0 .. 1e6 Hz, *nominal*: sample times may be uneven,
  only ``t_s`` is authoritative), ``software_version`` (text), ``synthetic``
  (``true``/``false``: true for emulator/simulator generated data), ``units``
  (``column=unit`` for every column, comma separated).  Optional: ``notes``
  (repeatable; lines are joined with newlines) and any other lower-case
  ``key`` (kept as a string).
* Columns: required ``t_s``, ``delta1_cmd_deg``..``delta4_cmd_deg``,
  ``phi_deg``, ``theta_deg``, ``psi_deg``, ``p_deg_s``, ``q_deg_s``,
  ``r_deg_s``; optional ``delta1_meas_deg``..``delta4_meas_deg``, ``seq``,
  ``flags``; model outputs ``<prefix>_<base>`` where base is an attitude, rate
  or fin column (e.g. ``linear_theta_deg``, ``nonlinear_q_deg_s``), with the
  base column's unit and range; and any other column whose unit is declared
  (finite values only, no range check).  Names: ``[A-Za-z0-9_]``, unique.
* Values are plain decimal numbers (no quoting, no ``_`` separators).  Every
  value must be finite.  Ranges (inclusive):

  ======================================  =======  ===========================
  column                                  unit     allowed
  ======================================  =======  ===========================
  ``t_s``                                 s        0 .. 1e6, strictly increasing
  ``deltaN_cmd_deg``, ``deltaN_meas_deg``  deg      -90 .. 90
  ``phi_deg``, ``theta_deg``, ``psi_deg``  deg      -360 .. 360
  ``p_deg_s``, ``q_deg_s``, ``r_deg_s``    deg/s    -5000 .. 5000
  ``seq``                                 1        integer 0 .. 2**53
  ``flags``                               1        integer 0 .. 2**32-1
  ======================================  =======  ===========================

  Uneven sample spacing is allowed (a real-time loop jitters); gaps are not
  an error.

Crash safety: the header is written and flushed when the writer is created
and every row is flushed as it is written (optionally ``os.fsync``-ed), so
after a crash every completed row is on disk and the file reads back.  A
power loss can still leave a half-written last line; ``read_rig_log(...,
allow_truncated_tail=True)`` (what ``compare`` and ``rig replay`` use) keeps a last
line without its newline when it is a complete row, and skips it with a
``RigLogWarning`` naming the line when it is not (only the last line, and only if it
has no newline; a cut inside the last number cannot be told from a shorter number).
``min_rows`` turns a log with too few data rows (a header alone) into an error.
``read_rig_log(..., window=(t0, t1))`` reads the rows of a stretch of a log of any size,
a piece at a time (its bounds apply to the rows kept; see :mod:`.reader`).
``RigLogWriter(..., atomic=True)`` writes a log that appears under its name only when
complete (``synth-log``); ``rig drive`` streams rows to the final name instead, so that
a crash keeps every row measured so far.

Every validation failure raises :class:`RigLogError` naming the file, the
line number, the column and what is allowed.  Uses numpy and stdlib only.

The rules are in :mod:`.schema` (columns, units, ranges, metadata), the writer in
:mod:`.writer`, the reader in :mod:`.reader`; this package's namespace is their
public interface.
"""

from finrocket_sim.io.riglog.reader import RigLogTooLarge, RigLogWindowError, read_rig_log
from finrocket_sim.io.riglog.schema import (
    ATTITUDE_COLUMNS,
    COLUMN_LIMITS,
    COLUMN_UNITS,
    FIN_COMMAND_COLUMNS,
    FIN_MEASURED_COLUMNS,
    FORMAT_NAME,
    FORMAT_VERSION,
    INTEGER_COLUMNS,
    MODEL_BASE_COLUMNS,
    OPTIONAL_COLUMNS,
    RATE_COLUMNS,
    REQUIRED_COLUMNS,
    RigLogError,
    RigLogWarning,
    column_spec,
    rig_log_columns,
)
from finrocket_sim.io.riglog.writer import RigLogWriter

__all__ = [
    "FORMAT_NAME",
    "FORMAT_VERSION",
    "REQUIRED_COLUMNS",
    "OPTIONAL_COLUMNS",
    "MODEL_BASE_COLUMNS",
    "INTEGER_COLUMNS",
    "COLUMN_UNITS",
    "COLUMN_LIMITS",
    "ATTITUDE_COLUMNS",
    "RATE_COLUMNS",
    "FIN_COMMAND_COLUMNS",
    "FIN_MEASURED_COLUMNS",
    "RigLogError",
    "RigLogTooLarge",
    "RigLogWarning",
    "RigLogWindowError",
    "RigLogWriter",
    "read_rig_log",
    "rig_log_columns",
    "column_spec",
]
