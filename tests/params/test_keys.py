"""Preset quantities by key path (finrocket_sim.params.keys)."""

from __future__ import annotations

import pytest

from finrocket_sim.params import load_preset
from finrocket_sim.params.keys import quantity_at, with_value
from finrocket_sim.params.presets import check_physics

P = load_preset("paper")


def test_quantity_at_reads_the_si_value_and_unit():
    assert quantity_at(P, "gimbal.roll.coulomb") == (P.gimbal.roll.coulomb, "N m")
    assert quantity_at(P, "fins.lift_slope") == (P.fins.lift_slope, "1/rad")
    with pytest.raises(KeyError, match="fins.nonsense"):
        quantity_at(P, "fins.nonsense")
    with pytest.raises(KeyError):
        quantity_at(P, "gimbal.roll")  # a group, not a quantity


def test_with_value_replaces_one_quantity_and_keeps_the_preset_loadable():
    q = with_value(P, "servo.kp", 0.5)
    assert q.servo.kp == 0.5 and q.servo.kv == P.servo.kv and P.servo.kp != 0.5
    # a new lift slope carries the lift table's first point with it: the loader's check
    # that the table starts on the linear lift line still holds (a sweep over the slope)
    r = with_value(P, "fins.lift_slope", 0.85 * P.fins.lift_slope)
    check_physics(r)
    assert r.fins.stall_cl[0] == pytest.approx(r.fins.lift_slope * r.fins.stall_alpha[0],
                                               rel=1e-15)
    assert r.fins.stall_cl[1:] == P.fins.stall_cl[1:]
