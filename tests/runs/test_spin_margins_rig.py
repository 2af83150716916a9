"""The delay margins of design --spin mean what they say on the nonlinear rig while it spins
(finrocket_sim/runs/spin_checks.py): the shipped LQR, with and without the resolver's lead,
at 720 and 1200 deg/s on the ``rig`` configuration."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from finrocket_sim.control import spin
from finrocket_sim.control.files import load_controller
from finrocket_sim.control.interface import Controller
from finrocket_sim.params import load_preset
from finrocket_sim.runs.spin_checks import bracket_spin_delay_margin

ROOT = Path(__file__).resolve().parents[2]
P = load_preset("paper")
#: the agreement asked of the linear margin: the rig's lies within 25 % of it. The full
#: bisection (docs/spin.md) finds 2-6 %; the gap left is for what the linear model leaves
#: out (the servo's slew and frame hold, friction, the stall) at larger spins
TOL = 0.25


def _maker(lead: bool):
    base = load_controller(ROOT / "controllers" / "lqr.yaml", P)

    def make() -> Controller:
        return Controller(base.law, fin_limit=base.fin_limit,
                          channel_limits=tuple(base.channel_limits), resolve_roll=True,
                          resolver_lead=lead, name=f"lqr{'_lead' if lead else ''}")
    return make


@pytest.mark.slow
@pytest.mark.parametrize("lead", [False, True])
def test_the_spinning_rigs_pitch_delay_margin_is_the_linear_one(lead):
    make = _maker(lead)
    rates = (720 * math.pi / 180, 1200 * math.pi / 180)
    linear = spin.spin_margins(make(), P, "rig", rates, leads=(lead,))
    cases = [("pitch", rate, e["loops"]["pitch"]["dm_ms"])
             for rate, e in zip(rates, linear, strict=True)]
    # pitch and yaw delayed together (the margin to extra computation time) at 1200 deg/s,
    # where the lead changes it most (65 against 179 ms)
    cases.append(("pitch_yaw", rates[1], linear[1]["common_delay"]["dm_ms"]))
    for axis, rate, dm_ms in cases:
        dm = dm_ms * 1e-3
        got = bracket_spin_delay_margin(make, P, axis, rate, linear_dm_s=dm, tol=TOL)
        where = (f"{axis} at {math.degrees(rate):g} deg/s, lead {lead}, linear "
                 f"{dm_ms:.0f} ms: {got}")
        assert got["stable_below"], where
        assert got["unstable_above"], where
