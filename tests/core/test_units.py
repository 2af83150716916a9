"""The one unit table and the `{value, unit}` leaf parser."""

from __future__ import annotations

import math

import pytest

from finrocket_sim.core.errors import UserError
from finrocket_sim.core.units import (
    UNITS,
    dimension_of,
    is_number,
    parse_quantities,
    parse_quantity,
    to_si,
    units_of,
)


def test_every_dimension_has_exactly_one_si_unit():
    dims = {dim for dim, _ in UNITS.values()}
    for dim in dims:
        si = [u for u in units_of(dim) if to_si(u) == 1.0]
        assert len(si) == 1, (dim, si)


@pytest.mark.parametrize("unit, value, si", [
    ("deg", 180.0, math.pi),          # definition of the degree
    ("deg/s", 90.0, math.pi / 2),
    ("ms", 250.0, 0.25),
    ("mm", 80.0, 0.08),
    ("mm^2", 1e6, 1.0),               # (1e-3 m)^2
    ("g", 45.0, 0.045),
    ("1/deg", 1.0, 180.0 / math.pi),  # per degree is more per radian
    ("%", 12.5, 0.125),
    ("Hz", 3.0, 3.0),
])
def test_factors_are_the_definitions(unit, value, si):
    # exact up to one rounding of the product (1 ulp-level relative error)
    assert parse_quantity({"value": value, "unit": unit}, dimension_of(unit), source="f",
                          key="k") == pytest.approx(si, rel=1e-15)


def test_angle_and_rate_list_degrees_first():
    assert units_of("angle") == ("deg", "rad")
    assert units_of("rate") == ("deg/s", "rad/s")
    assert units_of("time") == ("s", "ms")


def test_is_number_refuses_bools_and_non_finite():
    assert is_number(3) and is_number(-2.5)
    for bad in (True, False, math.nan, math.inf, "1", None):
        assert not is_number(bad)


@pytest.mark.parametrize("leaf, fragment", [
    (3.0, "f.yaml: 'a.b' must be a mapping {value: ..., unit: s|ms}, got 3.0"),
    ({"value": 1, "unit": "deg"}, "f.yaml: 'a.b.unit' is 'deg'; allowed: s, ms (units of time)"),
    ({"value": 1}, "'a.b.unit' is missing; allowed: s, ms"),
    ({"value": "1", "unit": "s"}, "'a.b.value' must be a finite number, got '1'"),
    ({"value": math.inf, "unit": "s"}, "'a.b.value' must be a finite number"),
    ({"value": True, "unit": "s"}, "'a.b.value' must be a finite number"),
    ({"value": 1, "unit": "s", "units": "s"}, "unknown key 'a.b.units'; allowed here: note, "
                                              "unit, value"),
    ({"value": -5, "unit": "ms"}, "'a.b' is -5 ms; it must be > 0"),
])
def test_scalar_errors_name_file_key_and_units(leaf, fragment):
    with pytest.raises(UserError) as exc:
        parse_quantity(leaf, "time", source="f.yaml", key="a.b", check="positive")
    assert fragment in str(exc.value)


def test_checks_apply_to_the_si_value_and_give_the_reason():
    assert parse_quantity({"value": -3, "unit": "mm"}, "length", source="f", key="x",
                          check="negative") == pytest.approx(-0.003, rel=1e-15)
    with pytest.raises(UserError, match=r"'x' is 3 mm; it must be < 0 \(behind the CM\)"):
        parse_quantity({"value": 3, "unit": "mm"}, "length", source="f", key="x",
                       check="negative", reason="behind the CM")
    with pytest.raises(UserError, match="between 0 and 1"):
        parse_quantity({"value": 150, "unit": "%"}, "ratio", source="f", key="x",
                       check="unit_interval")
    assert parse_quantity({"value": 0, "unit": "s"}, "time", source="f", key="x",
                          check="nonneg") == 0.0


def test_tags_are_required_choices():
    tags = {"source": ("paper", "assumed")}
    leaf = {"value": 1, "unit": "kg", "source": "paper", "note": "why"}
    assert parse_quantity(leaf, "mass", source="f", key="m", tags=tags) == 1.0
    with pytest.raises(UserError, match=r"'m.source' is 'guess'; allowed: paper, assumed"):
        parse_quantity({**leaf, "source": "guess"}, "mass", source="f", key="m", tags=tags)
    with pytest.raises(UserError, match=r"unit: kg\|g, source: paper\|assumed"):
        parse_quantity(1.0, "mass", source="f", key="m", tags=tags)


def test_lists_sizes_broadcast_and_per_element_checks():
    leaf = {"value": [0, 90, -90], "unit": "deg"}
    assert parse_quantities(leaf, "angle", source="f", key="e", size=3) == pytest.approx(
        (0.0, math.pi / 2, -math.pi / 2), rel=1e-15)
    assert parse_quantities({"value": [1, 2, 3, 4, 5], "unit": "rad"}, "angle", source="f",
                            key="e") == (1.0, 2.0, 3.0, 4.0, 5.0)
    assert parse_quantities({"value": 0.5, "unit": "m/s"}, "speed", source="f", key="i",
                            size=3, broadcast=True) == (0.5, 0.5, 0.5)
    with pytest.raises(UserError, match=r"'e.value' must be a list of 3 finite numbers, got"):
        parse_quantities({"value": [1, 2], "unit": "deg"}, "angle", source="f", key="e",
                         size=3)
    with pytest.raises(UserError, match=r"\(or one number for all\)"):
        parse_quantities({"value": "x", "unit": "m/s"}, "speed", source="f", key="i", size=3,
                         broadcast=True)
    with pytest.raises(UserError, match="must be a list of finite numbers"):
        parse_quantities({"value": [1, None], "unit": "rad"}, "angle", source="f", key="e")
    with pytest.raises(UserError, match=r"'i\[1\]' is -0.1 m/s; it must be >= 0"):
        parse_quantities({"value": [0.1, -0.1, 0], "unit": "m/s"}, "speed", source="f",
                         key="i", size=3, check="nonneg")


def test_error_kind_is_the_callers():
    class FileError(UserError):
        pass

    with pytest.raises(FileError):
        parse_quantity({"value": 1, "unit": "furlong"}, "length", source="f", key="k",
                       error=FileError)


def test_a_key_may_accept_fewer_units_than_its_dimension():
    leaf = {"value": 2, "unit": "%"}
    assert parse_quantity(leaf, "ratio", source="f", key="n") == 0.02
    with pytest.raises(UserError, match=r"^f: 'n.unit' is '%'; allowed: -$"):
        parse_quantity(leaf, "ratio", source="f", key="n", units=("-",))
    with pytest.raises(UserError, match=r"'n.unit' is '%'; allowed: -$"):
        parse_quantities({"value": [1, 2], "unit": "%"}, "ratio", source="f", key="n",
                         units=("-",))


def test_comment_keys_are_free_text_only_where_allowed():
    leaf = {"value": 1, "unit": "s", "note": "why", "source": "bench, 2024"}
    with pytest.raises(UserError, match=r"unknown key 'k.source'; allowed here: note, unit, "
                                        r"value"):
        parse_quantity(leaf, "time", source="f", key="k")
    assert parse_quantity(leaf, "time", source="f", key="k",
                          comment_keys=("note", "source")) == 1.0


def test_bounds_narrow_a_check_and_the_message_gives_the_range_in_the_files_unit():
    kw = {"source": "f", "key": "x", "check": "positive", "hi": math.radians(90)}
    assert parse_quantity({"value": 90, "unit": "deg"}, "angle", **kw) == math.radians(90)
    with pytest.raises(UserError, match=r"'x' is 91 deg; it must be > 0 and <= 90 deg "
                                        r"\(the servo\)"):
        parse_quantity({"value": 91, "unit": "deg"}, "angle", reason="the servo", **kw)
    with pytest.raises(UserError, match=r"'x' is 2 rad; it must be > 0 and <= 1.57079 rad"):
        parse_quantity({"value": 2, "unit": "rad"}, "angle", **kw)
    with pytest.raises(UserError, match=r"'x' is 0 deg; it must be > 0 and <= 90 deg"):
        parse_quantity({"value": 0, "unit": "deg"}, "angle", **kw)
    with pytest.raises(UserError, match=r"'x\[1\]' is 5 Hz; it must be from 0.1 to 1 Hz"):
        parse_quantities({"value": [1, 5], "unit": "Hz"}, "frequency", source="f", key="x",
                         lo=0.1, hi=1.0)
    # the end the message names is accepted when typed back
    with pytest.raises(UserError) as exc:
        parse_quantity({"value": 0.1, "unit": "deg"}, "angle", source="f", key="x",
                       lo=1 / 3)
    shown = float(str(exc.value).split(">= ")[1].split()[0])
    assert parse_quantity({"value": shown, "unit": "deg"}, "angle", source="f", key="x",
                          lo=1 / 3) >= 1 / 3
