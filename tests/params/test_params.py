"""Parameter loading: units, provenance and every validation error path."""

from __future__ import annotations

import math

import numpy as np
import pytest

from finrocket_sim.params import ParamError, load_preset, preset_names
from finrocket_sim.params.schema import SOURCES
from tests.conftest import paper_doc, set_value


def test_paper_preset_loads_in_si_units():
    p = load_preset("paper")
    assert "paper" in preset_names()
    # the YAML writes the limits in degrees; inside they are radians
    assert p.gimbal.pitch_limit == pytest.approx(math.radians(30.0), rel=1e-15)
    assert p.imu.gyro_range == pytest.approx(math.radians(2000.0), rel=1e-15)
    assert p.simulation.timestep == pytest.approx(1e-3, rel=1e-15)  # written as 1 ms


def test_every_quantity_has_unit_and_known_source():
    doc = paper_doc()
    count = 0

    def walk(node):
        nonlocal count
        for v in node.values():
            if isinstance(v, dict) and "value" in v:
                assert v["source"] in SOURCES
                assert isinstance(v["unit"], str) and v["unit"]
                count += 1
            elif isinstance(v, dict):
                walk(v)

    walk(doc)
    assert count > 50


def test_mass_model_is_physical_and_centred():
    p = load_preset("paper")
    ev = np.linalg.eigvalsh(p.inertia)
    assert ev.min() > 0 and ev[0] + ev[1] >= ev[2]
    assert np.allclose(p.cm, 0.0, atol=1e-12)
    # the numbers force J_xx/J_yy ~ 0.12 (docs/model.md section 6)
    assert p.inertia[0, 0] / p.inertia[1, 1] == pytest.approx(0.12, rel=0.02)


@pytest.mark.parametrize(
    "key, value, fragment",
    [
        ("fins.area", 0.0, "'fins.area' is 0 m^2; it must be > 0"),
        ("fins.area", -1.0, "must be > 0"),
        ("body.tube_mass", -0.1, "'body.tube_mass'"),
        ("air.speed", 0.0, "'air.speed'"),
        ("air.density", -1.0, "'air.density'"),
        ("fins.x_cp", 0.3, "behind the CM"),
        ("fins.r_cp", 0.02, "outside the body radius"),
        ("fins.area", "big", "must be a finite number"),
        ("fins.area", True, "must be a finite number"),
        ("body.n_strips", 0, "'body.n_strips' is 0; it must be a whole number >= 1"),
        ("body.n_strips", 2.5, "'body.n_strips' is 2.5; it must be a whole number >= 1"),
        ("gimbal.euler_order", "abc", "allowed: zyx"),
        ("gimbal.roll.coulomb", 1.0, "sliding friction cannot exceed static"),
        ("parts.ballast_mass", 2.0, "CM is at x"),
        ("simulation.timestep", 50.0, "too coarse"),
        ("servo.deflection_range", 120.0, "at most 90 deg"),
    ],
)
def test_validation_names_file_and_key(write_preset, key, value, fragment):
    path = write_preset(set_value(paper_doc(), key, value))
    with pytest.raises(ParamError) as exc:
        load_preset(path)
    msg = str(exc.value)
    assert str(path) in msg
    assert fragment in msg


def test_unknown_key_rejected(write_preset):
    doc = paper_doc()
    doc["fins"]["colour"] = {"value": 1, "unit": "-", "source": "assumed"}
    with pytest.raises(ParamError, match=r"unknown key 'fins.colour'; allowed here: area"):
        load_preset(write_preset(doc))


def test_unknown_group_and_missing_group(write_preset):
    doc = paper_doc()
    doc["wind"] = {}
    with pytest.raises(ParamError, match="unknown key 'wind'"):
        load_preset(write_preset(doc))
    doc = paper_doc()
    del doc["servo"]
    with pytest.raises(ParamError, match="'servo' is missing; a preset has every group of air"):
        load_preset(write_preset(doc))


def test_wrong_unit_and_source_rejected(write_preset):
    doc = paper_doc()
    doc["fins"]["area"]["unit"] = "m"
    with pytest.raises(ParamError, match=r"'fins.area.unit' is 'm'; allowed: m\^2, mm\^2"):
        load_preset(write_preset(doc))
    doc = paper_doc()
    doc["fins"]["area"]["source"] = "guessed"
    with pytest.raises(ParamError, match="allowed: paper, measured, identified, assumed"):
        load_preset(write_preset(doc))
    doc = paper_doc()
    doc["fins"]["area"] = 0.01
    with pytest.raises(ParamError, match="must be a mapping"):
        load_preset(write_preset(doc))


def test_degree_units_convert(write_preset):
    doc = paper_doc()
    doc["gimbal"]["pitch_limit"] = {"value": 0.5, "unit": "rad", "source": "assumed"}
    assert load_preset(write_preset(doc)).gimbal.pitch_limit == 0.5


def test_stall_table_must_start_on_the_linear_line(write_preset):
    doc = paper_doc()
    doc["fins"]["stall_cl"]["value"][0] = 1.0
    with pytest.raises(ParamError, match="linear lift line"):
        load_preset(write_preset(doc))
    doc = paper_doc()
    doc["fins"]["stall_cl"]["value"] = doc["fins"]["stall_cl"]["value"][:-1]
    with pytest.raises(ParamError, match="equal length"):
        load_preset(write_preset(doc))


def test_bad_files(tmp_path):
    with pytest.raises(ParamError, match="unknown preset 'nope'"):
        load_preset("nope")
    with pytest.raises(ParamError, match="no such preset file"):
        load_preset(tmp_path / "missing.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("air: [1, 2\n")
    with pytest.raises(ParamError, match="not valid YAML"):
        load_preset(bad)
    lst = tmp_path / "list.yaml"
    lst.write_text("- 1\n- 2\n")
    with pytest.raises(ParamError, match="a preset is a mapping"):
        load_preset(lst)


def test_file_guards_are_param_errors(tmp_path, write_preset):
    (tmp_path / "dir.yaml").mkdir()
    with pytest.raises(ParamError, match="is a directory, not a preset file"):
        load_preset(tmp_path / "dir.yaml")
    empty = tmp_path / "empty.yaml"
    empty.write_text("")
    with pytest.raises(ParamError, match="empty.yaml: is empty"):
        load_preset(empty)
    path = write_preset(paper_doc())
    text = path.read_text()
    # a second 'air' group: YAML would silently keep the last one
    path.write_text(text + "air:\n  density: {value: 1.2, unit: kg/m^3, source: assumed}\n")
    with pytest.raises(ParamError, match="key 'air' is given twice"):
        load_preset(path)


def test_exponent_numbers_and_other_units_convert(write_preset):
    doc = paper_doc()
    doc["fins"]["area"] = {"value": "AREA", "unit": "mm^2", "source": "assumed"}
    path = write_preset(doc)
    # 94e2 (no dot): YAML 1.1 would read the string '94e2', the loader reads 9400.0
    path.write_text(path.read_text().replace("AREA", "94e2"))
    # 9400 mm^2 = 9400e-6 m^2: one rounding of the product
    assert load_preset(path).fins.area == pytest.approx(0.0094, rel=1e-15)


def test_list_values_are_checked_one_by_one(write_preset):
    doc = paper_doc()
    doc["fins"]["stall_alpha"]["value"][1] = "x"
    with pytest.raises(ParamError, match="'fins.stall_alpha.value' must be a list of finite"):
        load_preset(write_preset(doc))


def test_package_reexports_the_public_names():
    import finrocket_sim.params as params
    from finrocket_sim.params import presets, schema

    assert params.load_preset is presets.load_preset
    assert params.Params is schema.Params and params.ParamError is schema.ParamError
    assert {"describe", "preset_names", "preset_path", "params_from_dict"} <= set(params.__all__)
