"""The models run beside the rig: the paper's linear model and the MuJoCo rig.

:class:`ModelBank` steps both on the rig log's time base, with the fin command the
rig was sent held between cycles (zero-order hold); :func:`replay_models` runs it
over a log's commands afterwards (:func:`replay_inputs`) and so reproduces the model
columns a drive wrote.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from finrocket_sim.core.columns import model_column
from finrocket_sim.io.riglog.schema import (
    ATTITUDE_COLUMNS,
    FIN_COMMAND_COLUMNS,
    FIN_LIMIT_DEG,
    FIN_MEASURED_COLUMNS,
    RATE_COLUMNS,
    RATE_LIMIT_DEG_S,
)

__all__ = ["ModelBank", "replay_inputs", "replay_models", "wrap_deg"]


def wrap_deg(a: np.ndarray) -> np.ndarray:
    """Angles [deg] wrapped to [-180, 180), well inside the log's attitude range."""
    return (np.asarray(a, dtype=float) + 180.0) % 360.0 - 180.0


class _NeverRaised(Exception):
    """Stands for SimulationDiverged in a bank without the nonlinear model."""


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
            # the linear model and its zero-order hold (scipy): only a run with the linear model
            from finrocket_sim.linear.model import linear_model

            self._linear = linear_model(params, speed=air_speed_m_s)
            self.x = np.zeros(self._linear.A.shape[0])
        self.sim = None
        #: what advance_to raises when the nonlinear model diverges
        self.diverged: type[Exception] = _NeverRaised
        if nonlinear_config is not None:
            # MuJoCo: only a run with the nonlinear model loads it
            from finrocket_sim.nonlinear.batch import RigBatch
            from finrocket_sim.nonlinear.readouts import SimulationDiverged

            self.sim = RigBatch(params, nonlinear_config, nthread=1, seeds=[seed])
            self.diverged = SimulationDiverged
            if air_speed_m_s is not None and air_speed_m_s != params.air.speed:
                self.sim.set_air([-air_speed_m_s, 0.0, 0.0])  # the tunnel's free stream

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
            cols += [model_column(p, b) for b in (*ATTITUDE_COLUMNS, *RATE_COLUMNS)]
            if p == "nonlinear":
                cols += [model_column(p, b) for b in FIN_MEASURED_COLUMNS]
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
            self.sim.command(self.u)
            self.sim.advance(n)  # may raise SimulationDiverged
        self.steps = target

    def set_input(self, u_rad: np.ndarray) -> None:
        """The fin command [rad] held from now on."""
        self.u = np.asarray(u_rad, dtype=float).copy()

    def outputs(self) -> list[float]:
        """Model outputs now, in :meth:`columns` order (draws IMU noise in ``rig``)."""
        out: list[float] = []
        if self.linear:
            att = wrap_deg(np.degrees(self.x[6:9]))
            rates = np.clip(np.degrees(self.x[9:12]), -RATE_LIMIT_DEG_S, RATE_LIMIT_DEG_S)
            out += [*att.tolist(), *rates.tolist()]
        if self.sim is not None:
            o = self.sim.outputs()  # a batch of one rig
            att = wrap_deg(np.degrees(o.imu_euler[0]))
            rates = np.clip(np.degrees(o.imu_gyro[0]), -RATE_LIMIT_DEG_S, RATE_LIMIT_DEG_S)
            fins = np.clip(np.degrees(o.fin_angles[0]), -FIN_LIMIT_DEG, FIN_LIMIT_DEG)
            out += [*att.tolist(), *rates.tolist(), *fins.tolist()]
        return out


def replay_inputs(log_data: Mapping[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """The commanded fins of a rig log on its own time base.

    Args:
        log_data: The ``data`` mapping of :func:`~finrocket_sim.io.riglog.read_rig_log`.

    Returns:
        (t, fins): (n,) times [s] and (n, 4) commanded fin angles [rad], each held
        from its row's time until the next row's (zero-order hold).
    """
    t = np.asarray(log_data["t_s"], dtype=float)
    fins = np.column_stack([np.asarray(log_data[c], dtype=float) for c in FIN_COMMAND_COLUMNS])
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
