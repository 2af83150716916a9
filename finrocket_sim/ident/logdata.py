"""A rig log as identification data: its commands on its own time base and what its IMU
measured, in SI units.

The commands of row k are held from t_k until t_{k+1} (zero-order hold: the rig's computer
drives its servos this way); the outputs of row k are the state at t_k, before row k's
command acts. The roll angle is unwrapped (the log wraps it to +-180 deg), so that a
residual never jumps by a full turn. Times are taken relative to the first row.

The initial state: one row's attitude carries the IMU's noise, and a pitch offset of one
noise deviation (0.05 deg) starts a free oscillation of 0.05 deg x 2.8 rad/s = 0.14 deg/s,
more than the gyro's own noise. So the simulation starts from the mean of the rows before
the first command change (at most `REST_WINDOW_S`): the rig is taken to be at rest in its
initial state there, and averaging N rows divides the noise by sqrt(N). A log whose command
changes at its first row starts from that row alone.

A log that starts MOVING (a swing test: the operator pushed the rocket and logging began
during the coast) must not be averaged: the mean of a coast at 7 deg/s over 0.5 s sits
1.8 deg from its first row. Motion is told from the attitude itself, not from the gyro
(whose uncalibrated bias would look like motion): an axis moves when the slope of a
straight line through its first rows differs from zero by more than `MOVING_T` standard
errors of that slope, the errors taken from the line's own residual scatter (so the test
needs no noise figure from a preset; at rest the statistic follows Student's t with 19
degrees of freedom over the 21 rows of 0.2 s at 100 Hz, which passes 5 on one axis of
three in about one log in 4200, and then merely frees two nuisance values more than
needed). Such a log starts from
that line at its first row (the angle; the rates: the gyro's mean over those rows). That
is only the starting guess: the coast's start is not known better than the first rows
let it be, and a rate error of 0.01 deg/s shifts a 13 s coast by 0.13 deg. So the fit
frees the initial angle and rate of every moving axis as nuisance parameters
(`finrocket_sim.ident.fit`), estimated with the model's parameters from the whole log, and
the intervals of the model's parameters include what that costs.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from finrocket_sim.core.columns import (
    LOG_ATTITUDE,
    LOG_FIN_COMMANDS,
    LOG_FIN_MEASURED,
    LOG_RATES,
    TIME,
)
from finrocket_sim.core.errors import UserError
from finrocket_sim.io.riglog import (
    RigLogError,
    RigLogTooLarge,
    RigLogWindowError,
    read_rig_log,
)

__all__ = ["OUTPUT_NAMES", "LogData", "euler_rates_from_body", "load_log"]

#: the measured outputs, in the order of `LogData.outputs` columns (SI: rad, rad/s)
OUTPUT_NAMES = ("phi", "theta", "psi", "p", "q", "r")
#: the log column of each output
OUTPUT_COLUMNS = (*LOG_ATTITUDE, *LOG_RATES)
#: longest stretch of rows averaged into the initial state [s]: long enough to average
#: the noise of tens of rows, short against the pitch period (about 2.2 s)
REST_WINDOW_S = 0.5
#: slope t-statistic above which an axis counts as moving at the log's start (see above)
MOVING_T = 5.0
#: longest log identification takes [s], first row to last: every evaluation of the fit
#: simulates each log once per free parameter through its whole span (6e5 physics steps at
#: 1 ms), and a fit takes tens of evaluations; the rig's swing and step tests last about
#: 15 s. (The reader's own bound, `finrocket_sim.io.riglog.reader.MAX_LOG_SPAN_S`, is for
#: a replay's single pass.)
MAX_SPAN_S = 600.0
#: rows a moving start is judged and started from: 0.2 s, long enough for a slope from
#: 20 rows (at 100 Hz), short enough that a coast's deceleration (0.6 deg/s^2 at most in a
#: pitch swing) bends the line by only 0.01 deg
MOVING_WINDOW_S = 0.2


@dataclass(frozen=True)
class LogData:
    """One log, SI units: (n,) times from 0 [s], (n, 4) commands [rad], (n, 6) outputs
    (phi unwrapped, theta, psi [rad]; p, q, r [rad/s]), the initial fin angles [rad]."""

    name: str
    path: str
    t: np.ndarray
    commands: np.ndarray
    outputs: np.ndarray
    fins0: np.ndarray
    air_speed: float
    synthetic: bool

    def __len__(self) -> int:
        return self.t.size

    @property
    def rest_rows(self) -> int:
        """Rows before the first command change (at least 1, at most `REST_WINDOW_S`)."""
        changed = np.flatnonzero(np.any(self.commands != self.commands[0], axis=1))
        first = int(changed[0]) if changed.size else len(self)
        if np.any(self.commands[0] != self.fins0):
            first = 1  # the first row's command already moves the fins
        return max(1, min(first, int(np.searchsorted(self.t, REST_WINDOW_S, side="right"))))

    @property
    def start_rows(self) -> int:
        """Rows the start is judged from: the rest rows, at most `MOVING_WINDOW_S`."""
        window = int(np.searchsorted(self.t, MOVING_WINDOW_S, side="right"))
        return max(1, min(self.rest_rows, window))

    def _start_lines(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Straight lines through the first rows' angles: (3,) values at t = 0 [rad],
        (3,) slopes [rad/s] and (3,) slope t-statistics (0 where there are too few rows)."""
        n = self.start_rows
        if n < 4:
            return self.outputs[0, :3].copy(), np.zeros(3), np.zeros(3)
        t = self.t[:n]
        a = np.column_stack([np.ones(n), t])
        coef, *_ = np.linalg.lstsq(a, self.outputs[:n, :3], rcond=None)
        resid = self.outputs[:n, :3] - a @ coef
        sxx = float(np.sum((t - t.mean()) ** 2))
        se = np.sqrt(np.sum(resid ** 2, axis=0) / (n - 2) / sxx)
        with np.errstate(divide="ignore", invalid="ignore"):
            tstat = np.where(se > 0, np.abs(coef[1]) / se, np.where(coef[1] != 0, np.inf, 0))
        return coef[0], coef[1], tstat

    @property
    def moving_axes(self) -> tuple[int, ...]:
        """Gimbal axes (0 roll, 1 pitch, 2 yaw) moving at the log's start (see above)."""
        return tuple(int(i) for i in np.flatnonzero(self._start_lines()[2] > MOVING_T))

    @property
    def euler0(self) -> np.ndarray:
        """(3,) gimbal angles [rad] the simulation starts from (a starting guess where the
        log starts moving: the fit refines the moving axes)."""
        if not self.moving_axes:
            return self.outputs[:self.rest_rows, :3].mean(axis=0)
        value, _, _ = self._start_lines()
        still = [i for i in range(3) if i not in self.moving_axes]
        value[still] = self.outputs[:self.start_rows, still].mean(axis=0)
        return value

    @property
    def euler_rates0(self) -> np.ndarray:
        """(3,) gimbal rates [rad/s] the simulation starts from: the gyro's mean over the
        rest rows, or over the first rows where the log starts moving (as `euler0`)."""
        rows = self.start_rows if self.moving_axes else self.rest_rows
        return euler_rates_from_body(self.euler0, self.outputs[:rows, 3:].mean(axis=0))


def euler_rates_from_body(euler: np.ndarray, body: np.ndarray) -> np.ndarray:
    """3-2-1 Euler rates (phidot, thetadot, psidot) [rad/s] of body rates (p, q, r) at
    attitude (phi, theta, psi) [rad] (the gimbal's hinge rates)."""
    phi, theta, _ = euler
    p, q, r = body
    s, c = np.sin(phi), np.cos(phi)
    return np.array([p + (q * s + r * c) * np.tan(theta), q * c - r * s,
                     (q * s + r * c) / np.cos(theta)])


def load_log(path: str | os.PathLike, window: tuple[float, float] | None = None) -> LogData:
    """Read a rig log for identification; UserError (one line) if it cannot be used.

    window: (t0, t1) [s] of the log's ``t_s``: only its rows with t0 <= t_s <= t1, read
    from a log of any size (`read_rig_log`); times are then from the window's first row.
    """
    path = Path(path)
    option = f"--window {window[0]:.10g},{window[1]:.10g}" if window else None
    try:
        data, meta = read_rig_log(path, window=window)
    except RigLogWindowError as exc:
        raise UserError(f"{option}: {exc}") from None
    except RigLogTooLarge as exc:
        # a window needs no cutting: the bounds are then on the rows it keeps
        raise UserError(str(exc) if window else f"{exc}, or identify a stretch of it: "
                        "--window T0,T1 (seconds of its t_s)") from None
    except RigLogError as exc:
        raise UserError(str(exc)) from None
    except OSError as exc:
        raise UserError(f"{path}: cannot read the rig log ({exc.strerror or exc}); give "
                        "the path of a finrocket-rig-log file") from None
    n = data[TIME].size
    if n < 10:
        raise UserError(f"{path}: {n} data rows" + (f" in {option}" if window else "")
                        + "; identification needs at least 10"
                        + (": give a longer window" if window else ""))
    t = data[TIME] - data[TIME][0]
    if t[-1] > MAX_SPAN_S:
        raise UserError(f"{path}: the log spans {t[-1]:.6g} s; identification takes at most "
                        f"{MAX_SPAN_S:g} s a log (each evaluation of the fit simulates all of "
                        f"it): identify a stretch of at most {MAX_SPAN_S:g} s with --window "
                        "T0,T1 (seconds of its t_s), or cut the log into pieces")
    cmd = np.radians(np.column_stack([data[c] for c in LOG_FIN_COMMANDS]))
    out = np.column_stack([data[c] for c in OUTPUT_COLUMNS]).astype(float)
    out[:, 0] = np.unwrap(out[:, 0], period=360.0)
    out = np.radians(out)
    if all(c in data for c in LOG_FIN_MEASURED):
        fins0 = np.radians([data[c][0] for c in LOG_FIN_MEASURED])
    else:  # no servo feedback in the log: the rig starts with its fins neutral
        fins0 = np.zeros(4)
    return LogData(name=path.stem, path=str(path), t=t, commands=cmd, outputs=out,
                   fins0=np.asarray(fins0, dtype=float), air_speed=float(meta["air_speed_m_s"]),
                   synthetic=bool(meta["synthetic"]))
