"""The shared key readers: mappings and their allowed keys, choices, booleans, whole
numbers, units and whole-step periods; each mistake one line naming file, key and fix."""

from __future__ import annotations

import pytest

from finrocket_sim.core.errors import UserError
from finrocket_sim.core.key_reader import REQUIRED, KeyReader
from finrocket_sim.core.units import read_unit


class FileError(UserError):
    """The caller's own error kind."""


READ = KeyReader("f.yaml", FileError)


def message(call) -> str:
    """The one-line message of the caller's error kind that `call` raises."""
    with pytest.raises(FileError) as exc:
        call()
    text = str(exc.value)
    assert "\n" not in text, text
    return text


def test_join_builds_key_paths():
    assert KeyReader.join("", "wind") == "wind"
    assert KeyReader.join("wind", "gusts") == "wind.gusts"
    assert KeyReader.join("wind.gusts", 2) == "wind.gusts[2]"


def test_document_is_a_mapping_of_its_keys():
    assert READ.document({"name": "a"}, "scenario", ("name", "seed")) == {"name": "a"}
    assert message(lambda: READ.document([1, 2], "scenario", ("seed", "name"))) == (
        "f.yaml: a scenario is a mapping of keys (name, seed), got list [1, 2]")
    assert message(lambda: READ.document({"nme": "a"}, "scenario", ("name", "seed"))) == (
        "f.yaml: unknown key 'nme'; allowed here: name, seed")


def test_mapping_rejects_unknown_keys_naming_the_allowed_set():
    node = {"speed": 1, "note": "x"}
    assert READ.mapping(node, "wind", ("speed", "note")) is node
    assert READ.mapping(node, "wind") is node  # no allowed set: any keys
    assert message(lambda: READ.mapping({"sped": 1}, "wind", ("speed", "note"))) == (
        "f.yaml: unknown key 'wind.sped'; allowed here: note, speed")
    assert message(lambda: READ.mapping(3, "wind", ("speed", "note"))) == (
        "f.yaml: 'wind' must be a mapping of note, speed, got int 3")


def test_mapping_null_reads_empty_only_when_asked():
    assert READ.mapping(None, "wind", null_is_empty=True) == {}
    assert "'wind' must be a mapping, got NoneType None" in message(
        lambda: READ.mapping(None, "wind"))


def test_a_long_value_is_cut_to_keep_one_line():
    text = message(lambda: READ.mapping(["x" * 20] * 20, "inputs[0]"))
    assert text.endswith("...") and len(text) < 120


def test_choice():
    node = {"config": "rig"}
    assert READ.choice(node, "config", ("ideal", "rig")) == "rig"
    assert READ.choice({}, "config", ("ideal", "rig"), default="ideal") == "ideal"
    assert message(lambda: READ.choice({"config": "real"}, "config", ("ideal", "rig"))) == (
        "f.yaml: 'config' is 'real'; allowed: ideal, rig")
    assert message(lambda: READ.choice({}, "signal", ("step", "ramp"), at="inputs[0]")) == (
        "f.yaml: 'inputs[0].signal' is missing; allowed: step, ramp")
    assert message(lambda: READ.choice({"unit": "m"}, "unit", ("s", "ms"), at="duration",
                                       hint="units of time")) == (
        "f.yaml: 'duration.unit' is 'm'; allowed: s, ms (units of time)")


def test_choice_matches_the_type_too():
    # YAML's true equals 1 in Python and 1.0 equals 1: neither is the fin 1
    for value in (True, 1.0):
        assert "'fin' is" in message(lambda v=value: READ.choice({"fin": v}, "fin", (1, 2)))
    assert READ.choice({"fin": 2}, "fin", (1, 2)) == 2


def test_boolean():
    assert READ.boolean({"on": False}, "on") is False
    assert READ.boolean({}, "on", default=True) is True
    assert message(lambda: READ.boolean({"on": "yes"}, "on", at="lqr")) == (
        "f.yaml: 'lqr.on' is 'yes'; it must be true or false")
    assert message(lambda: READ.boolean({}, "on")) == (
        "f.yaml: 'on' is missing; give true or false")


@pytest.mark.parametrize("value, lo, hi, text", [
    (0, 1, None, "'n' is 0; it must be a whole number >= 1"),
    (2.0, 1, None, "'n' is 2.0; it must be a whole number >= 1"),
    (True, 0, None, "'n' is True; it must be a whole number >= 0"),
    (11, 1, 10, "'n' is 11; it must be a whole number from 1 to 10"),
    (6, None, 5, "'n' is 6; it must be a whole number <= 5"),
    ("3", None, None, "'n' is '3'; it must be a whole number"),
])
def test_integer_refusals(value, lo, hi, text):
    assert message(lambda: READ.integer({"n": value}, "n", lo=lo, hi=hi)) == f"f.yaml: {text}"


def test_integer_accepts_its_range_ends_and_defaults():
    assert READ.integer({"n": 1}, "n", lo=1, hi=10) == 1
    assert READ.integer({"n": 10}, "n", lo=1, hi=10) == 10
    assert READ.integer({}, "n", default=64) == 64
    assert message(lambda: READ.integer({}, "chunk", at="keep", lo=1)) == (
        "f.yaml: 'keep.chunk' is missing; give a whole number >= 1")


def test_whole_steps_counts_decimal_periods_in_binary():
    assert 0.3 / 0.1 != 3  # why the check has a tolerance
    assert READ.whole_steps(0.3, 0.1, key="k") == 3
    assert READ.whole_steps(0.07, 0.01, key="k") == 7  # 7.000000000000001
    assert READ.whole_steps(0.001, 0.001, key="k") == 1
    assert READ.whole_steps(0.0, 0.001, key="k", at_least=0) == 0


@pytest.mark.parametrize("period, step, kw, text", [
    (0.0025, 0.001, {}, "f.yaml: 'k' 0.0025 s is not a whole multiple of the physics step "
                        "(0.001 s); give a multiple of 0.001 s, e.g. 0.002 s"),
    (0.105, 0.01, {"step_name": "control step"},
     "'k' 0.105 s is not a whole multiple of the control step (0.01 s)"),
    (1 / 300, 0.001, {"rate": True, "unit": "ms"},
     "f.yaml: 'k' 300 Hz: its period 3.33333 ms is not a whole multiple of the physics step "
     "(1 ms); choose a rate whose period is a multiple of 1 ms, e.g. 333.33333333 Hz"),
    # less than one step: the nearest that fits is one step
    (0.0004, 0.001, {}, "give a multiple of 0.001 s, e.g. 0.001 s"),
    (0.0075, 0.001, {"fix": "lower the rate"}, "(0.001 s); lower the rate"),
])
def test_whole_steps_refusals_name_key_and_fix(period, step, kw, text):
    assert text in message(lambda: READ.whole_steps(period, step, key="k", **kw))


def test_options_are_named_on_their_own():
    options = KeyReader(None, FileError)
    assert message(lambda: options.whole_steps(0.0025, 0.001, key="control_timestep")) == (
        "control_timestep 0.0025 s is not a whole multiple of the physics step (0.001 s); "
        "give a multiple of 0.001 s, e.g. 0.002 s")
    assert message(lambda: options.choice({"--x": 3}, "--x", (1, 2))) == (
        "--x is 3; allowed: 1, 2")


def test_read_unit():
    assert read_unit({"unit": "ms"}, "time", source="f.yaml", key="d") == ("ms", 1e-3)
    assert read_unit({}, "time", source="f.yaml", key="d", default="s") == ("s", 1.0)
    assert message(lambda: read_unit({"unit": "deg"}, "time", source="f.yaml", key="d",
                                     error=FileError)) == (
        "f.yaml: 'd.unit' is 'deg'; allowed: s, ms (units of time)")
    # a subset of the dimension's spellings: no claim that they are all of them
    assert message(lambda: read_unit({"unit": "%"}, "ratio", source="f.yaml", key="n",
                                     units=("-",), error=FileError)) == (
        "f.yaml: 'n.unit' is '%'; allowed: -")


def test_required_is_a_named_sentinel():
    assert repr(REQUIRED) == "REQUIRED"
    assert READ.choice({}, "k", ("a",), default=None) is None  # None is a real default


# ---------------------------------------------------------------------------------------
# numbers, matrices, names and indices; suggestions that pass their own check
# ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("value, kw, text", [
    (float("nan"), {}, "'x' is nan; it must be a finite number"),
    (float("inf"), {"lo": 0.0}, "'x' is inf; it must be a finite number >= 0"),
    (True, {}, "'x' is True; it must be a finite number"),
    ("1", {}, "'x' is '1'; it must be a finite number"),
    (-1, {"lo": 0.0, "hi": 5.0, "unit": "deg"}, "'x' is -1 deg; it must be a finite number "
                                                 "from 0 to 5 deg"),
    (0.0, {"lo": 0.0, "lo_open": True, "hi": 5.0}, "'x' is 0; it must be a finite number > 0 "
                                                    "and <= 5"),
    (1e9, {"hi": 1e6, "why": "a reason"}, "'x' is 1e+09; it must be a finite number <= "
                                          "1e+06 (a reason)"),
])
def test_number_refusals(value, kw, text):
    assert message(lambda: READ.number({"x": value}, "x", **kw)) == f"f.yaml: {text}"


def test_number_accepts_its_range_ends_as_floats():
    assert READ.number({"x": 5}, "x", lo=0.0, hi=5.0) == 5.0
    assert isinstance(READ.number({"x": 5}, "x"), float)
    assert READ.number({}, "x", default=None) is None


def test_a_range_end_a_message_names_lies_inside_the_range():
    # 1/3 at six digits is 0.333333, below the end: the end is rounded inwards
    text = message(lambda: READ.number({"x": 0.0}, "x", lo=1 / 3, hi=2 / 3))
    lo, hi = (float(v) for v in text.split("from ")[1].split(" to "))
    assert 1 / 3 <= lo and hi <= 2 / 3
    assert READ.number({"x": lo}, "x", lo=1 / 3, hi=2 / 3) == lo


@pytest.mark.parametrize("rows, text", [
    ("AB", "'m' is 'AB'; it must be a list of rows"),
    ([1, 2], "'m' is [1, 2]; it must be a list of rows"),
    ([[1, 2], [3]], "'m' has rows of 1, 2 numbers; every row must have as many"),
    ([[1.0, float("nan")]], "'m[0][1]' is nan; every entry must be a finite number from -10 "
                            "to 10"),
    ([[1.0], [-11]], "'m[1][0]' is -11; every entry must be a finite number"),
    ([[False]], "'m[0][0]' is False"),
])
def test_matrix_refusals(rows, text):
    assert text in message(lambda: READ.matrix({"m": rows}, "m", max_abs=10.0))


def test_matrix_reads_rows_of_floats_and_the_empty_matrix():
    assert READ.matrix({"m": [[1, 2.5], [-10, 0]]}, "m", max_abs=10.0) == ((1.0, 2.5),
                                                                          (-10.0, 0.0))
    assert READ.matrix({"m": []}, "m", max_abs=1.0) == ()
    assert READ.matrix({}, "m", max_abs=1.0, default=()) == ()


def test_names_are_distinct_allowed_strings():
    allowed = ("a", "b", "c")
    assert READ.names({"n": ["b", "a"]}, "n", allowed) == ("b", "a")
    assert message(lambda: READ.names({"n": ["a", "b", "a"]}, "n", allowed)) == (
        "f.yaml: 'n[2]' is 'a' again (also at n[0]); give each name once")
    assert "allowed: a, b, c" in message(lambda: READ.names({"n": ["d"]}, "n", allowed))
    assert "must be a list" in message(lambda: READ.names({"n": "a"}, "n", allowed))


def test_indices_are_distinct_whole_numbers_in_range():
    assert READ.indices({"i": [2, 0]}, "i", 3) == (2, 0)
    assert "from 0 to 2" in message(lambda: READ.indices({"i": [3]}, "i", 3))
    assert "from 0 to 2" in message(lambda: READ.indices({"i": [0.5]}, "i", 3))
    assert "again" in message(lambda: READ.indices({"i": [1, 1]}, "i", 3))
    assert "nothing to index" in message(lambda: READ.indices({"i": [0]}, "i", 0))


@pytest.mark.parametrize("period, step, kw", [
    (1 / 300, 0.001, {"rate": True, "unit": "ms"}),  # 333.333 Hz would not pass
    (1 / 170, 0.001, {"rate": True, "unit": "ms"}),
    (1 / 7, 1e-3 / 3, {"rate": True, "unit": "ms"}),
    (0.00123456789, 1e-5 / 3, {}),
    (0.0025, 0.001, {}),
    (float("nan"), 0.001, {"rate": True}),
])
def test_a_suggested_period_or_rate_passes_when_typed_back(period, step, kw):
    text = message(lambda: READ.whole_steps(period, step, key="k", **kw))
    shown = float(text.split("e.g. ")[1].split()[0])
    typed = 1 / shown if kw.get("rate") else shown * (1e-3 if kw.get("unit") == "ms" else 1)
    assert READ.whole_steps(typed, step, key="k") >= 1
