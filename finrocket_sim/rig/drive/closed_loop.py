"""Closed loop on the rig: a scenario's controller in the real-time loop of ``rig drive``,
and the models beside it flying their own copies of it (SILS beside HILS).

`RigLoop` is what a closed-loop `~finrocket_sim.rig.schedule.CommandSchedule` commands with:
every drive cycle it is asked for the fin command at the cycle's time with the newest
TELEMETRY (`CommandSchedule.command`); when a controller sample is due (t >= k dt, dt the
controller's period: the drive's cycles are finer and jitter, a sample is taken in the
first cycle at or after its time) the controller reads the rig's IMU attitude, rates and
measured fins and the references at t; between samples its command is held. The
scenario's open-loop inputs are added as disturbances at every cycle. The command then
goes through the drive's limiter and watchdogs like any other. A controller output that is
not finite, or beyond the servo's deflection range (a controller for the rig limits its
fins: ``fin_limit``), is refused with a ValueError: the drive sends neutral and ends the
run as a fault (exit 1), the log intact up to that cycle.

`ClosedLoopBank` stands where the drive's `~finrocket_sim.rig.model_bank.ModelBank` stands
(the same methods): the linear and the nonlinear model each fly their own fresh copy of
the controller on their own outputs (the linear model's Euler angles and the body rates of
its Euler rates; the nonlinear model's simulated IMU and fins), with the same references
and disturbances, their commands clipped to the servo range. The rig's command is not
theirs: ``set_input`` is ignored. Its columns are the rig controller's references and
channel commands (``ref_<signal>``, ``U_theta_deg`` ...), then per model its usual columns,
its own fin command ``<model>_delta<i>_cmd_deg`` and channel commands ``<model>_U_*_deg``.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from finrocket_sim.control.interface import Controller, body_rates_from_euler
from finrocket_sim.control.mixing import COMMAND_NAMES
from finrocket_sim.rig.model_bank import ModelBank
from finrocket_sim.runs.loop import ClockSampler
from finrocket_sim.runs.scenario import Scenario, reference_values

__all__ = ["ClosedLoopBank", "LoopController", "RigLoop"]

#: the log unit of each tracked signal's reference column
_REF_UNITS = {"theta": ("deg", "deg"), "psi": ("deg", "deg"), "phi": ("deg", "deg"),
              "phidot": ("deg_s", "deg/s")}


class LoopController:
    """One copy of the controller, fed one plant, sampled on the drive's time base."""

    def __init__(self, controller: Controller, scenario: Scenario):
        self.ctl = controller
        self.scenario = scenario
        self.clock = ClockSampler(controller.dt)
        self.fins = np.zeros(4)
        self.U = np.zeros(3)
        self.refs = {n: 0.0 for n in controller.law.reference_names}

    def due(self, t: float) -> bool:
        return self.clock.due(t)

    def update(self, t: float, measurement: np.ndarray) -> np.ndarray:
        """The controller's fin command [rad] for the measurement at t (not yet accepted)."""
        vals = reference_values(self.scenario.references, self.ctl.law.reference_names,
                                np.array([t]))
        refs = {n: float(v[0]) for n, v in vals.items()}
        fins = np.asarray(self.ctl.update(measurement, refs), dtype=float)
        self.clock.take(t)
        self._pending = (refs, np.asarray(self.ctl.last["U_applied"][0], dtype=float))
        return fins

    def accept(self, fins: np.ndarray) -> None:
        self.fins = fins
        self.refs, self.U = self._pending

    def disturbance(self, t: float) -> np.ndarray:
        return self.scenario.fin_commands(np.array([t]))[0]

    def values(self, *, refs: bool) -> list[float]:
        """The log values: references (if asked) and the channel commands, in degrees."""
        out = [math.degrees(v) for v in self.refs.values()] if refs else []
        return out + np.degrees(self.U).tolist()


class RigLoop:
    """The scenario's controller on the rig (module docstring)."""

    def __init__(self, scenario: Scenario):
        self.scenario = scenario
        self.rig = LoopController(scenario.new_controller(), scenario)
        self.limit = scenario.params.servo.deflection_range
        # (cycle time, log values) of the commands sent: the drive writes a cycle's row
        # later, between cycles, when the controller may already have moved on
        self._sent: deque[tuple[float, list[float]]] = deque()
        self._logged = self.rig.values(refs=True)

    @property
    def controller(self) -> Controller:
        return self.rig.ctl

    def command(self, t: float, telemetry) -> np.ndarray:
        """The fin command [rad] at t from the newest TELEMETRY; ValueError if refused."""
        lc = self.rig
        if lc.due(t):
            meas = np.radians(np.concatenate([telemetry.attitude_deg, telemetry.rates_deg_s,
                                              telemetry.fins_meas_deg]))
            fins = lc.update(t, meas)
            self.check(fins, t, "the controller")
            lc.accept(fins)
        self._sent.append((t, lc.values(refs=True)))
        return lc.fins + lc.disturbance(t)

    def values_at(self, t: float) -> list[float]:
        """The log values (references, channel commands) of the command sent at cycle time
        t: the newest sent at or before t (rows are written in cycle order)."""
        while self._sent and self._sent[0][0] <= t:
            self._logged = self._sent.popleft()[1]
        return self._logged

    def check(self, fins: np.ndarray, t: float, who: str) -> None:
        name = self.rig.ctl.name
        faulted = getattr(self.rig.ctl, "faulted", None)  # a compiled flight controller's
        if faulted is not None and faulted.any():
            raise ValueError(f"{who} '{name}' faulted at t = {t:.4f} s (its step failed, or "
                             "gave a NaN or a command past its fin_limit)")
        if not np.all(np.isfinite(fins)):
            raise ValueError(f"{who} '{name}' gave a non-finite fin command "
                             f"{np.degrees(fins).tolist()} deg at t = {t:.4f} s")
        if np.any(np.abs(fins) > self.limit * (1 + 1e-9)):
            raise ValueError(f"{who} '{name}' gave {np.degrees(fins).round(3).tolist()} deg at "
                             f"t = {t:.4f} s, beyond the servo range "
                             f"+-{math.degrees(self.limit):g} deg (set its fin_limit)")

    # --- the log ------------------------------------------------------------------------
    def ref_columns(self) -> list[str]:
        return [f"ref_{n}_{_REF_UNITS[n][0]}" for n in self.rig.ctl.law.reference_names]

    @staticmethod
    def u_columns(prefix: str = "") -> list[str]:
        return [f"{prefix}{n}_deg" for n in COMMAND_NAMES]

    def column_units(self, prefixes) -> dict[str, str]:
        """Units of the closed-loop columns the rig log's schema does not know."""
        units = {c: _REF_UNITS[n][1] for c, n in zip(self.ref_columns(),
                                                      self.rig.ctl.law.reference_names,
                                                      strict=True)}
        for p in ("", *(f"{m}_" for m in prefixes)):
            units.update({c: "deg" for c in self.u_columns(p)})
        return units

    def meta(self) -> dict[str, str]:
        c = self.rig.ctl
        refs = "; ".join(f"{r.signal} on {r.target} from {r.start:g} s"
                         for r in self.scenario.references) or "none (hold at zero)"
        return {"controller": c.name, "controller_kind": c.law.kind,
                "controller_rate_hz": repr(c.rate_hz), "controller_delay_samples": str(c.delay),
                "references": refs}

    def model_bank(self, params, **kw) -> ClosedLoopBank:
        """The models beside the rig, each flying its own copy of the controller."""
        return ClosedLoopBank(params, self, **kw)


class ClosedLoopBank:
    """The models in closed loop beside the rig (module docstring); ModelBank's methods."""

    def __init__(self, params, loop: RigLoop, *, linear: bool = True,
                 nonlinear_config: str | None = "ideal", seed: int = 0,
                 air_speed_m_s: float | None = None):
        self.loop = loop
        self.params = params
        self.ts = float(params.simulation.timestep)
        self.banks: dict[str, ModelBank] = {}
        if linear:
            self.banks["linear"] = ModelBank(params, linear=True, nonlinear_config=None,
                                             air_speed_m_s=air_speed_m_s)
        if nonlinear_config is not None:
            self.banks["nonlinear"] = ModelBank(params, linear=False,
                                                nonlinear_config=nonlinear_config, seed=seed,
                                                air_speed_m_s=air_speed_m_s)
        self.loops = {p: LoopController(loop.scenario.new_controller(), loop.scenario)
                      for p in self.banks}
        self._out = {p: [] for p in self.banks}
        self._rig_values = loop.values_at(-math.inf)

    @property
    def prefixes(self) -> tuple[str, ...]:
        return tuple(self.banks)

    def columns(self) -> list[str]:
        cols = [*self.loop.ref_columns(), *self.loop.u_columns()]
        for p, bank in self.banks.items():
            cols += bank.columns()
            cols += [f"{p}_delta{i}_cmd_deg" for i in range(1, 5)]
            cols += self.loop.u_columns(f"{p}_")
        return cols

    def warm_up(self, period_s: float) -> None:
        for bank in self.banks.values():
            bank.warm_up(period_s)

    def _measurement(self, p: str, out: list[float]) -> np.ndarray:
        if p == "linear":
            x = self.banks[p].x
            e, er = x[6:9], x[9:12]
            return np.concatenate([e, body_rates_from_euler(e, er)])
        return np.radians(np.asarray(out[:10], dtype=float))  # IMU attitude, gyro, fins

    def advance_to(self, t_s: float) -> None:
        """Advance every model to t holding its own command, then let its controller act."""
        self._rig_values = self.loop.values_at(t_s)
        lim = self.loop.limit
        for p, bank in self.banks.items():
            bank.advance_to(t_s)
            out = bank.outputs()  # once per cycle: it draws the IMU noise
            self._out[p] = out
            lc = self.loops[p]
            if lc.due(t_s):
                fins = lc.update(t_s, self._measurement(p, out))
                if not np.all(np.isfinite(fins)):
                    # the drive ends a run on a diverged model; MuJoCo is loaded by now
                    from finrocket_sim.nonlinear.readouts import SimulationDiverged

                    raise SimulationDiverged(f"the {p} model's controller gave a non-finite "
                                             f"fin command at t = {t_s:.4f} s")
                lc.accept(fins)
            bank.set_input(np.clip(lc.fins + lc.disturbance(t_s), -lim, lim))

    def set_input(self, u_rad: np.ndarray) -> None:
        """Ignored: the models fly their own controllers, not the rig's command."""

    def outputs(self) -> list[float]:
        out = list(self._rig_values)
        for p, bank in self.banks.items():
            out += self._out[p]
            out += np.degrees(bank.u).tolist()
            out += self.loops[p].values(refs=False)
        return out
