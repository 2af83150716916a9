"""Drive the rig in real time: fin commands out, IMU back, the models alongside.

``finrocket-sim rig drive SCENARIO --device PATH`` runs :func:`drive`: a loop at
a fixed rate (default 200 Hz) that, every cycle,

1. reads what the rig sent since the previous cycle (TELEMETRY frames) and runs
   the host-side watchdog checks (below);
2. evaluates the schedule's fin command U(t) at the cycle's time, applies the
   safety limits (:class:`CommandLimiter`: clip to +-``servo.deflection_range``,
   slew at most ``servo.rate_limit`` x period per cycle) and sends it as a
   COMMAND at once;
3. advances the linear and the nonlinear model (:class:`ModelBank`) to the
   cycle's time with the previous cycle's command held (zero-order hold), so
   all three systems see the same U(t);
4. writes one log row (:mod:`finrocket_sim.io.riglog`): t, commanded fins
   (as sent), measured fins, IMU attitude and rates, seq, flags, the models'
   outputs, and a few link columns.

Safety.  A fault ends the run: no valid TELEMETRY for ``telemetry_timeout_s``
(default 0.2 s), the link going down (:class:`LinkDown`), ``max_bad_frames``
(default 10) bad frames (CRC failures and other rejected frames) without a
valid TELEMETRY in between, the rig's watchdog flag appearing after the rig had
accepted our commands (or never clearing), a non-finite command, or a diverged
model.  Then the fins are commanded to neutral (COMMAND with ``NEUTRAL`` and
zero angles, sent ``neutral_repeats`` times, where the link still carries it),
the cycle's row is written with the neutral command, the log and its summary
are closed and :class:`RigFault` is raised (exit code 1 in the CLI).  Ctrl-C
(``KeyboardInterrupt``) does the same and re-raises ``KeyboardInterrupt``
(exit code 130).  A normal end also sends NEUTRAL: the last row of every log is
the stop cycle, with the neutral command.  A dead link cannot carry a command:
the rig's own watchdog (``WATCHDOG_S`` = 0.25 s, PROTOCOL.md section 5)
centres the fins then.

Time base.  t = 0 is the first cycle, started right after the first TELEMETRY
frame arrived.  ``t_s`` of a row is the measured time the cycle started; cycles
are scheduled at k / rate, and a cycle that starts more than one period late
skips the missed slots (counted as missed deadlines).  The models advance in
whole physics steps of the preset (``simulation.timestep``) to
``round(t_s / timestep)`` steps, so they stay on the log's time base and
:func:`replay_models` reproduces their columns from the log alone.

Timing statistics (loop period, start lateness "jitter", missed deadlines,
work per cycle, telemetry age, round-trip time) go into the summary: a JSON
sidecar ``LOG.summary.json`` (the log itself admits no comment lines after its
header row) and on screen.
"""

from __future__ import annotations

import json
import math
import os
import time
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from finrocket_sim.io.riglog import RigLogError, RigLogWriter, rig_log_columns
from finrocket_sim.rig.codec import Codec, load_codec
from finrocket_sim.rig.protocol import (
    WATCHDOG_S,
    Ack,
    AckStatus,
    CommandFlags,
    MsgType,
    Telemetry,
    TelemetryStatus,
)
from finrocket_sim.rig.transport import LinkDown, SerialTransport, Transport, UdpTransport

__all__ = [
    "RigFault",
    "DriveConfigError",
    "CommandSchedule",
    "DriveOptions",
    "DriveResult",
    "CommandLimiter",
    "ModelBank",
    "drive",
    "open_link",
    "paper_step_schedule",
    "schedule_from_scenario",
    "resolve_schedule",
    "replay_inputs",
    "replay_models",
    "summary_path",
    "drive_columns",
    "LINK_COLUMNS",
]

_ATT = ("phi_deg", "theta_deg", "psi_deg")
_RATES = ("p_deg_s", "q_deg_s", "r_deg_s")
_FIN_CMD = tuple(f"delta{i}_cmd_deg" for i in range(1, 5))
_FIN_MEAS = tuple(f"delta{i}_meas_deg" for i in range(1, 5))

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

_RATE_LIMIT_LOG = 5000.0  # deg/s, the log's range of rate columns
_FIN_LIMIT_LOG = 90.0  # deg


class RigFault(RuntimeError):
    """The run ended because of a fault; the fins were commanded to neutral.

    Attributes:
        result: The :class:`DriveResult` (log and summary written), or None if
            the fault happened before the log was opened.
    """

    def __init__(self, message: str, result: DriveResult | None = None) -> None:
        super().__init__(message)
        self.result = result


class DriveConfigError(ValueError):
    """A bad drive setting (schedule, option, device string): the user's mistake."""


# ---------------------------------------------------------------------------------------
# command schedules
# ---------------------------------------------------------------------------------------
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
    """

    name: str
    duration_s: float
    command_at: Callable[[float], np.ndarray]
    params: Any = None
    config: str | None = None
    seed: int | None = None
    air_speed_m_s: float | None = None
    notes: tuple[str, ...] = ()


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
    from finrocket_sim.params import paper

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
        from finrocket_sim.runs import scenario as scenario_mod
    except ImportError as exc:  # pragma: no cover - the module ships with the package
        raise DriveConfigError(
            f"scenario files need finrocket_sim.runs.scenario, which cannot be imported ({exc}); "
            "use a built-in schedule: paper:pitch, paper:yaw or paper:roll"
        ) from exc
    try:
        sc = scenario_mod.load_scenario(path)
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
    return CommandSchedule(
        name=sc.name,
        duration_s=float(sc.duration),
        command_at=command_at,
        params=sc.params,
        config=sc.config,
        seed=int(sc.seed),
        air_speed_m_s=float(sc.mean_air_speed()),
        notes=tuple(notes),
    )


def resolve_schedule(spec: str) -> CommandSchedule:
    """``paper:pitch`` / ``paper:yaw`` / ``paper:roll`` (built in) or a scenario file path."""
    if spec.startswith("paper:"):
        return paper_step_schedule(spec.split(":", 1)[1])
    return schedule_from_scenario(spec)


# ---------------------------------------------------------------------------------------
# safety limits
# ---------------------------------------------------------------------------------------
class CommandLimiter:
    """Deflection and slew limits applied to every command before it is sent.

    Args:
        max_deflection_rad: |delta_i| <= this [rad].
        max_rate_rad_s: Slew limit [rad/s]; per cycle the command moves at most
            ``max_rate_rad_s * period_s`` from the previous one sent.
        period_s: Nominal cycle period [s].

    The first command slews from neutral (the rig starts with its fins centred
    by its watchdog).
    """

    def __init__(self, max_deflection_rad: float, max_rate_rad_s: float, period_s: float):
        if not (math.isfinite(max_deflection_rad) and 0 < max_deflection_rad <= math.pi / 2):
            raise DriveConfigError(
                f"max deflection {math.degrees(max_deflection_rad)!r} deg: allowed 0 < x <= 90 deg"
            )
        if not (math.isfinite(max_rate_rad_s) and max_rate_rad_s > 0):
            raise DriveConfigError(
                f"max fin rate {math.degrees(max_rate_rad_s)!r} deg/s: allowed > 0"
            )
        self.max_deflection_rad = float(max_deflection_rad)
        self.max_rate_rad_s = float(max_rate_rad_s)
        self.max_step_rad = self.max_rate_rad_s * float(period_s)
        self.last = np.zeros(4)
        self.clipped = 0  # commands changed by the deflection limit
        self.slewed = 0  # commands changed by the slew limit

    def __call__(self, u_rad: np.ndarray) -> np.ndarray:
        """The limited command [rad] for a requested one (4,) [rad].

        Raises:
            ValueError: If the request is not 4 finite numbers.
        """
        u = np.asarray(u_rad, dtype=float).reshape(-1)
        if u.shape != (4,) or not np.all(np.isfinite(u)):
            raise ValueError(f"fin command must be 4 finite angles, got {u_rad!r}")
        lim = self.max_deflection_rad
        c = np.clip(u, -lim, lim)
        if np.any(c != u):
            self.clipped += 1
        s = self.last + np.clip(c - self.last, -self.max_step_rad, self.max_step_rad)
        if np.any(s != c):
            self.slewed += 1
        self.last = s
        return s.copy()

    def neutral(self) -> np.ndarray:
        """Record that neutral was commanded (no slew limit: centring is the safe state)."""
        self.last = np.zeros(4)
        return self.last.copy()


# ---------------------------------------------------------------------------------------
# models alongside
# ---------------------------------------------------------------------------------------
def _wrap_deg(a: np.ndarray) -> np.ndarray:
    return (np.asarray(a, dtype=float) + 180.0) % 360.0 - 180.0


class ModelBank:
    """The linear and the nonlinear model, stepped on the log's time base.

    Both advance in whole physics steps ``ts`` (the preset's
    ``simulation.timestep``): :meth:`advance_to` ``(t)`` goes to
    ``round(t / ts)`` steps holding the current input, :meth:`set_input`
    changes it.  The linear model uses the exact zero-order-hold
    discretisation over each advance (``n * ts``; cached per n, the same as
    ``LinearModel.discrete(n * ts)``).

    Args:
        params: The preset.
        linear: Run the paper's linear model (columns ``linear_*``).
        nonlinear_config: ``ideal`` or ``rig`` for the nonlinear model
            (columns ``nonlinear_*``), None for none.
        seed: IMU noise seed of the nonlinear ``rig`` configuration.
        air_speed_m_s: Air speed of both models (default: the preset's).

    Outputs (:meth:`outputs`, degrees): ``linear_phi_deg .. linear_r_deg_s``
    (the Euler angles and, as p, q, r, the Euler rates: equal to the body
    rates to first order), ``nonlinear_phi_deg .. nonlinear_r_deg_s`` (what the
    simulated IMU reports: attitude and gyro, noisy and saturated in ``rig``)
    and ``nonlinear_delta1_meas_deg ..`` (the simulated fin angles).  Angles
    are wrapped to [-180, 180) deg and rates clipped to +-5000 deg/s (the log's
    ranges).
    """

    def __init__(
        self,
        params,
        *,
        linear: bool = True,
        nonlinear_config: str | None = "ideal",
        seed: int = 0,
        air_speed_m_s: float | None = None,
    ) -> None:
        self.params = params
        self.ts = float(params.simulation.timestep)
        self.steps = 0
        self.u = np.zeros(4)
        self.linear = linear
        self.nonlinear_config = nonlinear_config
        self._zoh: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        self._linear = None
        if linear:
            from finrocket_sim.linear.model import linear_model

            self._linear = linear_model(params, speed=air_speed_m_s)
            self.x = np.zeros(self._linear.A.shape[0])
        self.sim = None
        if nonlinear_config is not None:
            from finrocket_sim.nonlinear.simulator import RigSimulator

            self.sim = RigSimulator(params, nonlinear_config, seed=seed)
            if air_speed_m_s is not None and air_speed_m_s != params.air.speed:
                w = self.sim.wind()
                self.sim.set_wind(w * (air_speed_m_s / params.air.speed))

    def warm_up(self, period_s: float) -> None:
        """Precompute the linear model's ZOH for advances of about ``period_s`` (no state
        change), so that the first real-time cycles do not pay for it."""
        if self.linear:
            n = max(1, int(round(period_s / self.ts)))
            for k in range(max(1, n - 1), n + 3):
                self._ad_bd(k)

    @property
    def prefixes(self) -> tuple[str, ...]:
        """Model column prefixes present."""
        return (("linear",) if self.linear else ()) + (
            ("nonlinear",) if self.sim is not None else ()
        )

    def columns(self) -> list[str]:
        """The model columns, in :meth:`outputs` order."""
        cols: list[str] = []
        for p in self.prefixes:
            cols += [f"{p}_{b}" for b in (*_ATT, *_RATES)]
            if p == "nonlinear":
                cols += [f"nonlinear_{b}" for b in _FIN_MEAS]
        return cols

    def _ad_bd(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        hit = self._zoh.get(n)
        if hit is None:
            from finrocket_sim.linear.discrete import zoh  # scipy, only with the linear model

            hit = zoh(self._linear.A, self._linear.B, n * self.ts)
            if len(self._zoh) < 512:
                self._zoh[n] = hit
        return hit

    def advance_to(self, t_s: float) -> None:
        """Advance both models to ``round(t_s / ts)`` physics steps holding the input."""
        target = int(round(float(t_s) / self.ts))
        n = target - self.steps
        if n <= 0:
            return
        if self.linear:
            ad, bd = self._ad_bd(n)
            self.x = ad @ self.x + bd @ self.u
        if self.sim is not None:
            self.sim.step(self.u, n)  # may raise SimulationDiverged
        self.steps = target

    def set_input(self, u_rad: np.ndarray) -> None:
        """The fin command [rad] held from now on."""
        self.u = np.asarray(u_rad, dtype=float).copy()

    def outputs(self) -> list[float]:
        """Model outputs now, in :meth:`columns` order (draws IMU noise in ``rig``)."""
        out: list[float] = []
        if self.linear:
            att = _wrap_deg(np.degrees(self.x[6:9]))
            rates = np.clip(np.degrees(self.x[9:12]), -_RATE_LIMIT_LOG, _RATE_LIMIT_LOG)
            out += [*att.tolist(), *rates.tolist()]
        if self.sim is not None:
            o = self.sim.outputs()
            att = _wrap_deg(np.degrees(o.imu_euler))
            rates = np.clip(np.degrees(o.imu_gyro), -_RATE_LIMIT_LOG, _RATE_LIMIT_LOG)
            fins = np.clip(np.degrees(o.fin_angles), -_FIN_LIMIT_LOG, _FIN_LIMIT_LOG)
            out += [*att.tolist(), *rates.tolist(), *fins.tolist()]
        return out


# ---------------------------------------------------------------------------------------
# replay helpers
# ---------------------------------------------------------------------------------------
def replay_inputs(log_data: Mapping[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """The commanded fins of a rig log on its own time base.

    Args:
        log_data: The ``data`` mapping of :func:`~finrocket_sim.io.riglog.read_rig_log`.

    Returns:
        (t, fins): (n,) times [s] and (n, 4) commanded fin angles [rad], each held
        from its row's time until the next row's (zero-order hold).
    """
    t = np.asarray(log_data["t_s"], dtype=float)
    fins = np.column_stack([np.asarray(log_data[c], dtype=float) for c in _FIN_CMD])
    return t, np.radians(fins)


def replay_models(
    t: np.ndarray,
    fins_rad: np.ndarray,
    params,
    *,
    linear: bool = True,
    nonlinear_config: str | None = "ideal",
    seed: int = 0,
    air_speed_m_s: float | None = None,
) -> dict[str, np.ndarray]:
    """Run :class:`ModelBank` over (t, fins) exactly as :func:`drive` did.

    With the log's ``t_s`` and ``deltaN_cmd_deg`` (:func:`replay_inputs`) and
    the settings in the log's metadata (``nonlinear_config``, ``model_seed``,
    ``model_air_speed_m_s``) this reproduces the log's model columns.

    Returns:
        Model column name -> (n,) values.
    """
    bank = ModelBank(
        params,
        linear=linear,
        nonlinear_config=nonlinear_config,
        seed=seed,
        air_speed_m_s=air_speed_m_s,
    )
    cols = bank.columns()
    rows = []
    for tk, uk in zip(np.asarray(t, dtype=float), np.asarray(fins_rad, dtype=float), strict=True):
        bank.advance_to(tk)
        rows.append(bank.outputs())
        bank.set_input(uk)
    arr = np.asarray(rows, dtype=float).reshape(len(rows), len(cols))
    return {c: arr[:, j] for j, c in enumerate(cols)}


# ---------------------------------------------------------------------------------------
# the drive loop
# ---------------------------------------------------------------------------------------
@dataclass(frozen=True)
class DriveOptions:
    """Settings of :func:`drive`.

    Attributes:
        rate_hz: Control loop rate [Hz] (>= 50 recommended by the protocol).
        duration_s: Run length [s]; None: the schedule's.
        telemetry_timeout_s: Fault when no valid TELEMETRY for this long [s].
        max_bad_frames: Fault after this many bad frames without a valid
            TELEMETRY in between.
        rig_watchdog_fault: Fault when the rig reports its watchdog after it had
            accepted commands, or still reports it ``accept_timeout_s`` in.
        accept_timeout_s: See ``rig_watchdog_fault`` [s].
        handshake: Send HELLO and wait for ACK first.
        hello_tries: HELLO attempts.
        hello_timeout_s: Wait per HELLO [s].
        first_telemetry_timeout_s: Wait for the first TELEMETRY [s].
        neutral_repeats: NEUTRAL commands sent at the end (one per period).
        max_deflection_rad: Deflection limit [rad]; None: ``servo.deflection_range``.
        max_rate_rad_s: Slew limit [rad/s]; None: ``servo.rate_limit``.
        linear: Run the linear model alongside.
        nonlinear_config: ``ideal``/``rig`` nonlinear model, None: none.
        seed: IMU noise seed of the nonlinear model.
        air_speed_m_s: Tunnel air speed for the models and the log [m/s]; None:
            the schedule's, else the preset's.
        codec: Codec spec (:func:`~finrocket_sim.rig.protocol.load_codec`).
        baud: Serial baud rate.
        rig_id: Log ``rig_id``; None: the rig's ACK ident, else "rig".
        synthetic: Force the log's ``synthetic`` flag; None: from the
            ``EMULATED`` flag of the first TELEMETRY.
        overwrite: Replace an existing log.
        progress_s: Print a status line this often [s]; 0: never.
    """

    rate_hz: float = 200.0
    duration_s: float | None = None
    telemetry_timeout_s: float = 0.2
    max_bad_frames: int = 10
    rig_watchdog_fault: bool = True
    accept_timeout_s: float = 1.0
    handshake: bool = True
    hello_tries: int = 10
    hello_timeout_s: float = 0.2
    first_telemetry_timeout_s: float = 2.0
    neutral_repeats: int = 5
    max_deflection_rad: float | None = None
    max_rate_rad_s: float | None = None
    linear: bool = True
    nonlinear_config: str | None = "ideal"
    seed: int = 0
    air_speed_m_s: float | None = None
    codec: str = "finrocket-v1"
    baud: int = 921600
    rig_id: str | None = None
    synthetic: bool | None = None
    overwrite: bool = False
    progress_s: float = 1.0

    def validate(self) -> None:
        """Raise DriveConfigError naming the first bad setting."""
        if not (math.isfinite(self.rate_hz) and 4.0 / 0.25 <= self.rate_hz <= 2000.0):
            raise DriveConfigError(
                f"--rate {self.rate_hz!r} Hz: allowed 16 .. 2000 Hz "
                "(well above 1/WATCHDOG_S = 4 Hz; 50 Hz or more advised)"
            )
        if self.duration_s is not None and not (
            math.isfinite(self.duration_s) and self.duration_s > 0
        ):
            raise DriveConfigError(f"--duration {self.duration_s!r} s: allowed > 0")
        if not (math.isfinite(self.telemetry_timeout_s) and self.telemetry_timeout_s > 0):
            raise DriveConfigError(
                f"--telemetry-timeout {self.telemetry_timeout_s!r} s: allowed > 0"
            )
        if self.max_bad_frames < 1:
            raise DriveConfigError(f"--max-bad-frames {self.max_bad_frames}: allowed >= 1")
        if self.nonlinear_config not in (None, "ideal", "rig"):
            raise DriveConfigError(f"--config {self.nonlinear_config!r}: allowed ideal, rig")


@dataclass
class DriveResult:
    """What :func:`drive` did.

    Attributes:
        outcome: ``completed``, ``fault`` or ``interrupted``.
        message: The fault (or interruption) message; "" when completed.
        log_path: The rig log.
        summary_path: Its JSON summary (``LOG.summary.json``).
        rows: Rows written (= cycles run).
        summary: The summary (also in the JSON file).
    """

    outcome: str
    message: str
    log_path: Path | None
    summary_path: Path | None
    rows: int
    summary: dict[str, Any] = field(default_factory=dict)


def summary_path(log_path: str | os.PathLike) -> Path:
    """The JSON sidecar of a log: ``LOG.summary.json`` next to it."""
    p = Path(log_path)
    return p.with_name(p.name + ".summary.json")


def drive_columns(model_columns: list[str]) -> list[str]:
    """The log columns of ``rig drive`` for the given model columns."""
    return [
        *rig_log_columns(measured_fins=True, seq=True, flags=True),
        *LINK_COLUMNS,
        *model_columns,
    ]


def open_link(device: str, *, baud: int = 921600) -> tuple[Transport, bool]:
    """Open the host end of a link.

    Args:
        device: A serial port path (``/dev/ttyACM0``, ``COM3``, a pty slave) or
            ``udp://HOST:PORT`` (the rig's address).
        baud: Serial baud rate.

    Returns:
        (transport, datagrams).

    Raises:
        DriveConfigError: A malformed ``udp://`` address.
        LinkDown: The port cannot be opened.
    """
    if device.startswith("udp://"):
        host, sep, port = device[len("udp://") :].rpartition(":")
        if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
            raise DriveConfigError(f"--device {device!r}: allowed udp://HOST:PORT")
        local = "127.0.0.1" if host in ("127.0.0.1", "localhost") else "0.0.0.0"
        return UdpTransport(local=(local, 0), remote=(host, int(port))), True
    return SerialTransport(device, baud), False


def _pct(values: list[float] | np.ndarray, scale: float = 1e3) -> dict[str, Any] | None:
    a = np.asarray(values, dtype=float) * scale
    if a.size == 0:
        return None
    return {
        "p50": float(np.percentile(a, 50)),
        "p99": float(np.percentile(a, 99)),
        "min": float(a.min()),
        "max": float(a.max()),
        "mean": float(a.mean()),
        "n": int(a.size),
    }


class _Fault(Exception):
    """Internal: a fault detected inside the loop."""


class _Drive:
    """State of one drive run (see :func:`drive`)."""

    def __init__(
        self,
        schedule: CommandSchedule,
        device: str,
        log_path: Path,
        params,
        options: DriveOptions,
        transport: Transport | None,
        out: Callable[[str], None],
        limiter: CommandLimiter,
    ) -> None:
        self.schedule = schedule
        self._limiter = limiter
        self.columns: list[str] = []
        self.device = device
        self.log_path = log_path
        self.params = params
        self.o = options
        self.out = out
        self.codec: Codec = load_codec(options.codec)
        self.transport = transport
        self.datagrams = isinstance(transport, UdpTransport)
        self.period = 1.0 / options.rate_hz
        self.duration = options.duration_s or schedule.duration_s
        self.tx_seq = 0
        self.commands_sent = 0
        self.writer: RigLogWriter | None = None
        # telemetry
        self.latest: Telemetry | None = None
        self.latest_seq = 0
        self.latest_rx = 0.0
        self.tel_frames = 0
        self.bad_since_valid = 0
        self.bad_prev = 0
        self.ack: Ack | None = None
        self.hellos: set[int] = set()
        self._cycle_t = -1.0
        self.flags_seen = 0
        self.rig_accepted = False
        self.send_time = np.full(65536, np.nan)
        self.rtt: list[float] = []
        self.tel_age: list[float] = []
        # timing
        self.t0 = 0.0
        self.late: list[float] = []
        self.periods: list[float] = []
        self.work: list[float] = []
        self.cpu: list[float] = []
        self.missed = 0
        self.rows = 0
        self.last_t = -1.0
        self.values_clipped = 0
        self.link_alive = True
        self.neutral_sent = 0
        self.last_sent: dict[str, Any] | None = None
        self.started_wall = time.time()

    # --- link ---------------------------------------------------------------------
    def _next_seq(self) -> int:
        s = self.tx_seq
        self.tx_seq = (s + 1) % 65536
        return s

    def _write(self, frame: bytes) -> None:
        assert self.transport is not None
        try:
            self.transport.write(frame)
        except LinkDown:
            self.link_alive = False
            raise

    def _send_command(self, fins_deg: np.ndarray, flags: int, now: float) -> int:
        seq = self._next_seq()
        self._write(self.codec.encode_command(seq, fins_deg.tolist(), flags))
        self.send_time[seq] = now
        self.commands_sent += 1
        self.last_sent = {"seq": seq, "fins_deg": [float(v) for v in fins_deg], "flags": int(flags)}
        return seq

    def _read(self, timeout: float) -> None:
        assert self.transport is not None
        try:
            data = self.transport.read(max(0.0, timeout))
        except LinkDown:
            self.link_alive = False
            raise
        if data:
            self._process(data, time.monotonic())

    def _process(self, data: bytes, now: float) -> None:
        got_tel = False
        for fr in self.codec.feed(data):
            if fr.msg_type == MsgType.TELEMETRY:
                tel = fr.message
                assert isinstance(tel, Telemetry)
                self.latest, self.latest_seq, self.latest_rx = tel, fr.seq, now
                self.tel_frames += 1
                got_tel = True
                self.flags_seen |= int(tel.status)
                if not tel.status & TelemetryStatus.WATCHDOG:
                    if not self.rig_accepted:
                        self.rig_accepted = True
                    ts = self.send_time[tel.cmd_seq]
                    if math.isfinite(ts):
                        self.rtt.append(now - ts)
                        self.send_time[tel.cmd_seq] = np.nan
            elif fr.msg_type == MsgType.ACK:
                ack = fr.message
                assert isinstance(ack, Ack)
                if ack.acked_seq in self.hellos and self.ack is None:
                    self.ack = ack
        bad = self.codec.stats.bad_frames
        if got_tel:
            self.bad_since_valid = 0
        else:
            self.bad_since_valid += bad - self.bad_prev
        self.bad_prev = bad

    def handshake(self) -> None:
        o = self.o
        if o.handshake:
            for _ in range(o.hello_tries):
                seq = self._next_seq()
                self.hellos.add(seq)
                try:
                    hello = self.codec.encode_hello(seq, "finrocket-sim rig drive")
                except NotImplementedError as exc:
                    raise _Fault(f"{exc}: use --no-handshake with this codec") from exc
                self._write(hello)
                end = time.monotonic() + o.hello_timeout_s
                while self.ack is None and time.monotonic() < end:
                    self._read(end - time.monotonic())
                if self.ack is not None:
                    break
            if self.ack is None:
                raise _Fault(
                    f"no ACK from the rig on {self.device} after {o.hello_tries} "
                    f"HELLOs ({o.hello_timeout_s:g} s each): is it powered, the "
                    "device right, the codec right? (--no-handshake for a rig "
                    "without HELLO)"
                )
            if self.ack.status != AckStatus.OK:
                raise _Fault(
                    f"the rig refused the session: ACK status "
                    f"{AckStatus(self.ack.status).name}, it speaks protocol "
                    f"version {self.ack.protocol_version}"
                )
        end = time.monotonic() + o.first_telemetry_timeout_s
        beat = time.monotonic()
        while self.latest is None and time.monotonic() < end:
            if not o.handshake and time.monotonic() >= beat:
                # No HELLO: a HEARTBEAT (no effect on the fins) tells a UDP rig where we are.
                try:
                    self._write(self.codec.encode_heartbeat(self._next_seq(), time.monotonic()))
                except NotImplementedError:
                    beat = math.inf
                beat += 0.2
            self._read(min(end, beat) - time.monotonic())
        if self.latest is None:
            st = self.codec.stats
            raise _Fault(
                f"no TELEMETRY from the rig within {o.first_telemetry_timeout_s:g} s "
                f"({st.garbage_bytes} garbage bytes, {st.bad_frames} bad frames)"
            )

    # --- log ----------------------------------------------------------------------
    def open_log(self, models: ModelBank) -> None:
        o, p = self.o, self.params
        tel = self.latest
        assert tel is not None
        synthetic = (
            bool(tel.status & TelemetryStatus.EMULATED) if o.synthetic is None else o.synthetic
        )
        rig_id = o.rig_id or (self.ack.ident if self.ack is not None and self.ack.ident else "rig")
        air = self._air_speed()
        meta: dict[str, Any] = {
            "rig_id": rig_id,
            "air_speed_m_s": air,
            "sample_rate_hz": o.rate_hz,
            "synthetic": synthetic,
            "units": dict(LINK_COLUMNS),
            "source": "finrocket-sim rig drive",
            "scenario": self.schedule.name,
            "device": self.device,
            "codec": self.codec.name,
            "preset": p.name,
            "model_timestep_s": repr(models.ts),
            "model_air_speed_m_s": repr(air),
            "linear_model": "paper analytic A B, zero-order hold per cycle" if o.linear else "none",
            "nonlinear_config": o.nonlinear_config or "none",
            "model_seed": str(o.seed),
            "max_deflection_deg": repr(math.degrees(self._limiter.max_deflection_rad)),
            "max_rate_deg_s": repr(math.degrees(self._limiter.max_rate_rad_s)),
            "summary": summary_path(self.log_path).name,
        }
        notes = [
            "delta*_cmd_deg: the command as sent, after the deflection and slew limits; "
            "seq, flags: newest TELEMETRY frame; the last row is the stop cycle "
            "(NEUTRAL)",
            *self.schedule.notes,
        ]
        meta["notes"] = "\n".join(notes)
        self.columns = drive_columns(models.columns())
        self.writer = RigLogWriter(self.log_path, meta, self.columns, overwrite=o.overwrite)

    def _air_speed(self) -> float:
        if self.o.air_speed_m_s is not None:
            return float(self.o.air_speed_m_s)
        if self.schedule.air_speed_m_s is not None:
            return float(self.schedule.air_speed_m_s)
        return float(self.params.air.speed)

    def _row(
        self,
        t: float,
        cmd_deg: np.ndarray,
        seq: int,
        flags: int,
        now: float,
        model_out: list[float],
    ) -> None:
        tel = self.latest
        assert tel is not None and self.writer is not None
        att = _wrap_deg(tel.attitude_deg)
        rates = np.asarray(tel.rates_deg_s, dtype=float)
        fins = np.asarray(tel.fins_meas_deg, dtype=float)
        r2 = np.clip(rates, -_RATE_LIMIT_LOG, _RATE_LIMIT_LOG)
        f2 = np.clip(fins, -_FIN_LIMIT_LOG, _FIN_LIMIT_LOG)
        if np.any(r2 != rates) or np.any(f2 != fins):
            self.values_clipped += 1
        age = max(0.0, now - self.latest_rx)
        row = [
            t,
            *cmd_deg.tolist(),
            *att.tolist(),
            *r2.tolist(),
            *f2.tolist(),
            self.latest_seq,
            int(tel.status),
            seq,
            flags,
            float(tel.t_s),
            tel.cmd_seq,
            age,
            *model_out,
        ]
        self.writer.write_row(row)
        self.rows += 1
        self.last_t = t

    # --- loop ---------------------------------------------------------------------
    def checks(self, now: float, t: float) -> None:
        o = self.o
        age = now - self.latest_rx
        if age > o.telemetry_timeout_s:
            st = self.codec.stats
            extra = (
                f"; {st.garbage_bytes} garbage bytes and {st.bad_frames} bad frames "
                "received so far: line noise, a wrong baud rate or codec?"
                if st.garbage_bytes or st.bad_frames
                else ""
            )
            raise _Fault(
                f"IMU stalled: no valid TELEMETRY for {age:.3f} s "
                f"(--telemetry-timeout {o.telemetry_timeout_s:g} s){extra}"
            )
        if self.bad_since_valid >= o.max_bad_frames:
            st = self.codec.stats
            raise _Fault(
                f"{self.bad_since_valid} bad frames in a row without a valid "
                f"TELEMETRY (--max-bad-frames {o.max_bad_frames}; CRC failures "
                f"{st.crc_failures}, truncated {st.truncated}, bad payload "
                f"{st.bad_payload}): the line is corrupting frames"
            )
        tel = self.latest
        if o.rig_watchdog_fault and tel is not None:
            wd = bool(tel.status & TelemetryStatus.WATCHDOG)
            if wd and self.rig_accepted:
                raise _Fault(
                    "the rig's watchdog centred the fins (WATCHDOG flag): our "
                    "COMMANDs stopped reaching it"
                )
            if wd and t > o.accept_timeout_s:
                raise _Fault(
                    f"the rig has not applied any COMMAND after {t:.2f} s (WATCHDOG "
                    "flag still set): check the link's host -> rig direction and "
                    "the codec"
                )

    def loop(self, models: ModelBank) -> str:
        """Run the cycles; the last one commands neutral.  Returns the end note."""
        o = self.o
        limiter = self._limiter
        self.t0 = time.monotonic()
        k = 0
        prev_start: float | None = None
        next_progress = o.progress_s if o.progress_s > 0 else math.inf
        self._cycle_t = 0.0
        while True:
            deadline = self.t0 + k * self.period
            while True:
                left = deadline - time.monotonic()
                if left <= 0:
                    break
                self._read(left)
            self._read(0.0)
            start = time.monotonic()
            t = start - self.t0
            if t <= self.last_t:
                t = self.last_t + 1e-6
            self._cycle_t = t
            cpu0 = time.thread_time()
            late = start - deadline
            self.late.append(late)
            if prev_start is not None:
                self.periods.append(start - prev_start)
            prev_start = start
            if late >= self.period:
                skip = int(late // self.period)
                self.missed += skip
                k += skip
            self.checks(start, t)
            if t >= self.duration:
                return self.finish_neutral(models, t, start)
            try:
                req = self.schedule.command_at(t)
                u = limiter(req)
            except ValueError as exc:
                raise _Fault(
                    f"the schedule gave an invalid command at t = {t:.4f} s: {exc}"
                ) from exc
            cmd_deg = np.asarray(np.degrees(u), dtype=np.float32).astype(float)
            seq = self._send_command(cmd_deg, CommandFlags.NONE, start)
            self._models_row(models, t, cmd_deg, seq, CommandFlags.NONE, start)
            self.work.append(time.monotonic() - start)
            self.cpu.append(time.thread_time() - cpu0)
            if t >= next_progress:
                next_progress += o.progress_s
                self._progress(t)
            k += 1

    def _models_row(
        self, models: ModelBank, t: float, cmd_deg: np.ndarray, seq: int, flags: int, now: float
    ) -> None:
        from finrocket_sim.nonlinear.simulator import SimulationDiverged

        try:
            models.advance_to(t)
            out = models.outputs()
        except SimulationDiverged as exc:
            raise _Fault(f"the nonlinear model diverged: {exc}") from exc
        self._row(t, cmd_deg, seq, int(flags), now, out)
        models.set_input(np.radians(cmd_deg))
        self.tel_age.append(now - self.latest_rx)

    def cycle_t(self) -> float | None:
        """Time of the current cycle if its row is not written yet, else None."""
        return self._cycle_t if self._cycle_t > self.last_t else None

    def finish_neutral(self, models: ModelBank | None, t: float | None, now: float) -> str:
        """Command neutral (repeatedly, while the link lives) and write the final row.

        Args:
            models: The models (None: the log is not open, no row).
            t: The row's time (None: now).
            now: Monotonic time of the row.

        Returns:
            A note on what could be sent.
        """
        self._limiter.neutral()
        zero = np.zeros(4)
        seq = -1

        def send() -> bool:
            nonlocal seq
            if not (self.link_alive and self.transport is not None and not self.transport.closed):
                return False
            try:
                s = self._send_command(zero, CommandFlags.NEUTRAL, time.monotonic())
            except LinkDown:
                return False
            self.neutral_sent += 1
            seq = s if seq < 0 else seq
            return True

        alive = send()  # safety first: the fins go to neutral before anything else
        note = ""
        if models is not None and self.writer is not None and not self.writer.closed:
            if t is None:
                t = time.monotonic() - self.t0
            if t <= self.last_t:
                t = self.last_t + 1e-6
            flags = int(CommandFlags.NEUTRAL)
            row_seq = seq
            if row_seq < 0:
                flags |= NOT_SENT
                row_seq = self.last_sent["seq"] if self.last_sent else 0
            try:
                self._models_row(models, t, zero, row_seq, flags, now)
            except (_Fault, RigLogError) as exc:
                note = f"; final row not written ({exc})"
        for _ in range(self.o.neutral_repeats - 1):
            if not alive:
                break
            try:
                self._read(self.period)
            except LinkDown:
                break
            alive = send()
        if self.neutral_sent:
            note = f"NEUTRAL sent {self.neutral_sent} time(s)" + note
        else:
            note = (
                "the link is down: NEUTRAL could not be sent; the rig's watchdog centres "
                f"the fins within {WATCHDOG_S:g} s of the last command"
            ) + note
        return note

    def _progress(self, t: float) -> None:
        tel = self.latest
        lat = np.asarray(self.late[-int(self.o.rate_hz) :]) * 1e3
        th = f"theta rig {tel.attitude_deg[1]:+7.2f} deg" if tel is not None else ""
        self.out(
            f"  t = {t:6.2f} s  rows {self.rows:6d}  telemetry {self.tel_frames:6d}  "
            f"late p99 {np.percentile(lat, 99):5.2f} ms  missed {self.missed}  {th}"
        )

    # --- summary ------------------------------------------------------------------
    def summary(self, outcome: str, message: str, note: str) -> dict[str, Any]:
        dur = self.last_t if self.rows else 0.0
        tel_rate = self.tel_frames / dur if dur > 0 else None
        return {
            "format": "finrocket-rig-drive-summary 1",
            "outcome": outcome,
            "message": message,
            "end_note": note,
            "log": str(self.log_path),
            "scenario": self.schedule.name,
            "device": self.device,
            "codec": self.codec.name,
            "started_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime(self.started_wall)),
            "rate_hz": self.o.rate_hz,
            "duration_s": self.duration,
            "rows": self.rows,
            "cycles": self.rows,
            "t_last_s": dur,
            "timing": {
                "period_ms": _pct(self.periods),
                "start_late_ms": _pct(self.late),
                "max_jitter_ms": float(max(self.late) * 1e3) if self.late else None,
                "missed_deadlines": self.missed,
                "work_ms": _pct(self.work),
                "work_cpu_ms": _pct(self.cpu),
                "note": "start_late: cycle start minus its deadline k/rate (the loop's "
                "jitter); missed_deadlines: period slots skipped because a cycle "
                "started a full period or more late; work: wall time from cycle "
                "start to row written, work_cpu: the same in this thread's CPU "
                "time (work >> work_cpu means the OS preempted the loop)",
            },
            "telemetry": {
                "frames": self.tel_frames,
                "rate_hz": tel_rate,
                "age_ms": _pct(self.tel_age),
                "round_trip_ms": _pct(self.rtt),
                "flags_seen": [
                    f.name for f in TelemetryStatus if f.value and self.flags_seen & f.value
                ],
                "decoder": asdict(self.codec.stats),
            },
            "commands": {
                "sent": self.commands_sent,
                "clipped": self._limiter.clipped,
                "slew_limited": self._limiter.slewed,
                "neutral_sent": self.neutral_sent,
                "last_sent": self.last_sent,
            },
            "values_clipped_rows": self.values_clipped,
            "link_alive_at_end": self.link_alive,
        }


def _write_summary(path: Path, summary: dict[str, Any]) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
    os.replace(tmp, path)


def format_summary(summary: Mapping[str, Any]) -> list[str]:
    """Human-readable lines of a drive summary."""
    tm = summary["timing"]
    tel = summary["telemetry"]
    lines = [
        f"rig drive: {summary['outcome']}: {summary['rows']} cycles over "
        f"{summary['t_last_s']:.3f} s at {summary['rate_hz']:g} Hz -> {summary['log']}"
    ]
    if tm["period_ms"]:
        p, lt = tm["period_ms"], tm["start_late_ms"]
        lines.append(
            f"  loop period p50 {p['p50']:.3f} ms, p99 {p['p99']:.3f} ms, "
            f"max {p['max']:.3f} ms; start jitter p50 {lt['p50']:.3f} ms, "
            f"p99 {lt['p99']:.3f} ms, max {lt['max']:.3f} ms; "
            f"missed deadlines {tm['missed_deadlines']}"
        )
    if tm["work_ms"]:
        w, c = tm["work_ms"], tm["work_cpu_ms"]
        lines.append(
            f"  work per cycle p50 {w['p50']:.3f} ms, p99 {w['p99']:.3f} ms, "
            f"max {w['max']:.3f} ms (CPU p50 {c['p50']:.3f} ms, p99 {c['p99']:.3f} ms)"
        )
    d = tel["decoder"]
    rate = f"{tel['rate_hz']:.1f} frames/s" if tel["rate_hz"] else "-"
    rtt = tel["round_trip_ms"]
    rtt_s = f", round trip p50 {rtt['p50']:.2f} ms p99 {rtt['p99']:.2f} ms" if rtt else ""
    lines.append(
        f"  telemetry {tel['frames']} frames ({rate}){rtt_s}; CRC failures "
        f"{d['crc_failures']}, lost {d['missed_seq']}, garbage bytes "
        f"{d['garbage_bytes']}; flags seen {', '.join(tel['flags_seen']) or '-'}"
    )
    c = summary["commands"]
    lines.append(
        f"  commands sent {c['sent']}, clipped {c['clipped']}, slew-limited "
        f"{c['slew_limited']}, NEUTRAL at the end {c['neutral_sent']}"
    )
    if summary.get("end_note"):
        lines.append(f"  end: {summary['end_note']}")
    return lines


def _gc_frozen(fn: Callable[..., Any], *args: Any) -> Any:
    """Call fn with the objects that exist now moved out of the garbage collector's reach.

    A full collection early in a process walks every object the imports made (numpy,
    scipy, MuJoCo: ~10 ms here) and lands in the middle of a cycle; ``gc.freeze``
    makes those collections cheap.  The objects are unfrozen again afterwards.
    """
    import gc

    gc.collect()
    gc.freeze()
    try:
        return fn(*args)
    finally:
        gc.unfreeze()


def drive(
    schedule: CommandSchedule,
    device: str,
    log_path: str | os.PathLike,
    *,
    params=None,
    options: DriveOptions | None = None,
    transport: Transport | None = None,
    out: Callable[[str], None] | None = None,
) -> DriveResult:
    """Run the real-time loop against a rig (see the module docstring).

    Args:
        schedule: The fin commands and duration.
        device: Serial port path or ``udp://HOST:PORT`` (used to open the link
            unless ``transport`` is given, and recorded in the log).
        log_path: The rig log to create (``LOG.summary.json`` is written beside it).
        params: Preset for the limits and the models (default: the schedule's,
            else ``paper``).
        options: :class:`DriveOptions`.
        transport: An already open host-side transport (closed at the end).
        out: Receives the screen lines (default: print).

    Returns:
        The :class:`DriveResult` of a completed run.

    Raises:
        RigFault: A fault ended the run (fins commanded to neutral where the
            link allowed; log and summary written up to the fault), or the rig
            could not be reached.
        KeyboardInterrupt: Ctrl-C, after the same neutral-and-close procedure.
        DriveConfigError: Bad options, an unopenable log (exists, no folder).
    """
    o = options or DriveOptions()
    o.validate()
    if out is None:

        def out(s: str) -> None:
            print(s, flush=True)

    if params is None:
        params = schedule.params
    if params is None:
        from finrocket_sim.params.schema import load_preset

        params = load_preset("paper")
    log_path = Path(log_path)
    if (
        transport is None
        and os.name == "posix"
        and not device.startswith("udp://")
        and not os.path.exists(device)
    ):
        raise DriveConfigError(
            f"--device {device}: no such device (a serial port path, or udp://HOST:PORT)"
        )
    if log_path.exists() and not o.overwrite:
        raise DriveConfigError(f"log {log_path} exists; choose another --log or --overwrite")
    if not log_path.parent.is_dir():
        raise DriveConfigError(f"log folder {log_path.parent} does not exist")
    try:
        load_codec(o.codec)  # fail fast on a bad --codec, before touching the rig
    except ValueError as exc:
        raise DriveConfigError(str(exc)) from exc
    period = 1.0 / o.rate_hz
    lim = (
        o.max_deflection_rad if o.max_deflection_rad is not None else params.servo.deflection_range
    )
    rate = o.max_rate_rad_s if o.max_rate_rad_s is not None else params.servo.rate_limit
    limiter = CommandLimiter(min(lim, math.radians(90.0)), rate, period)

    if transport is None:
        try:
            transport, _ = open_link(device, baud=o.baud)  # DriveConfigError: bad udp://
        except LinkDown as exc:
            raise RigFault(f"cannot open the rig link: {exc}") from exc
    d = _Drive(schedule, device, log_path, params, o, transport, out, limiter)
    models: ModelBank | None = None
    outcome, message, note = "completed", "", ""
    interrupted: BaseException | None = None
    error: Exception | None = None
    try:
        try:
            models = ModelBank(
                params,
                linear=o.linear,
                nonlinear_config=o.nonlinear_config,
                seed=o.seed,
                air_speed_m_s=d._air_speed(),
            )
            models.warm_up(period)
            d.handshake()
            d.open_log(models)
            out(
                f"rig drive: {schedule.name} for {d.duration:g} s at {o.rate_hz:g} Hz on "
                f"{device} ({d.codec.name}); log {log_path}"
            )
            note = _gc_frozen(d.loop, models)
        except (KeyboardInterrupt, Exception) as exc:
            if isinstance(exc, KeyboardInterrupt):
                interrupted = exc
                outcome, message = "interrupted", "interrupted (Ctrl-C or SIGTERM)"
            elif isinstance(exc, _Fault):
                outcome, message = "fault", str(exc)
            elif isinstance(exc, LinkDown):
                outcome, message = "fault", f"link lost: {exc}"
            else:
                error = exc
                outcome, message = "fault", f"unexpected error: {type(exc).__name__}: {exc}"
            if d.transport is not None:
                note = d.finish_neutral(models if d.writer else None, d.cycle_t(), time.monotonic())
    finally:
        if d.writer is not None:
            d.writer.close()
        if d.transport is not None:
            d.transport.close()
    if d.writer is None:
        # never got as far as the log: nothing to summarise
        if interrupted is not None:
            raise interrupted
        raise RigFault(f"{message} ({note})" if note else message) from error
    summary = d.summary(outcome, message, note)
    spath = summary_path(log_path)
    _write_summary(spath, summary)
    for line in format_summary(summary):
        out(line)
    result = DriveResult(
        outcome=outcome,
        message=message,
        log_path=log_path,
        summary_path=spath,
        rows=d.rows,
        summary=summary,
    )
    if interrupted is not None:
        raise interrupted
    if outcome == "fault":
        raise RigFault(message, result) from error
    return result
