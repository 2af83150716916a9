"""The strict YAML reader: duplicate keys, YAML 1.2 numbers, no aliases, guarded reading."""

from __future__ import annotations

import time

import pytest

from finrocket_sim.core import yamlio
from finrocket_sim.core.errors import UserError
from finrocket_sim.core.yamlio import parse_yaml, read_yaml


def one_line_error(text: str, source: str = "f.yaml") -> str:
    with pytest.raises(UserError) as exc:
        parse_yaml(text, source=source)
    msg = str(exc.value)
    assert "\n" not in msg and msg.startswith(f"{source}: "), msg
    return msg


def test_numbers_as_people_write_them():
    doc = parse_yaml("a: 1e9\nb: 1.0e6\nc: -1e-3\nd: 10\ne: 2.5\nf: +3\ng: .5\nh: 1E3\n")
    assert doc == {"a": 1e9, "b": 1e6, "c": -1e-3, "d": 10, "e": 2.5, "f": 3, "g": 0.5,
                   "h": 1000.0}
    assert type(doc["a"]) is float and type(doc["d"]) is int


def test_yaml_1_1_surprises_are_gone():
    doc = parse_yaml("octal: 010\nsexagesimal: 1:30\nyes_word: yes\noff_word: off\n"
                     "hex: 0x1f\noct: 0o17\nflag: true\n")
    # YAML 1.1 would give 8, 90, True, False
    assert doc == {"octal": 10, "sexagesimal": "1:30", "yes_word": "yes", "off_word": "off",
                   "hex": 31, "oct": 15, "flag": True}


def test_duplicate_key_is_an_error_naming_both_lines():
    msg = one_line_error("name: a\nduration: 1\nname: b\n")
    assert "key 'name' is given twice (first on line 1)" in msg
    assert "line 3" in msg
    msg = one_line_error("wind:\n  speed: 1\n  speed: 2\n")
    assert "key 'speed' is given twice" in msg


def test_aliases_anchors_and_merge_keys_are_refused():
    assert "anchors and aliases" in one_line_error("a: &x 1\nb: *x\n")
    assert "anchors and aliases" in one_line_error("a: &x [1]\n")
    assert "merge keys" in one_line_error("a: 1\n<<: {b: 2}\n")


def test_billion_laughs_fails_at_the_first_anchor():
    lol = "a: &a [lol, lol]\n" + "".join(
        f"{chr(98 + i)}: &{chr(98 + i)} [*{chr(97 + i)}, *{chr(97 + i)}]\n" for i in range(9))
    assert "anchors and aliases" in one_line_error(lol)


@pytest.mark.parametrize("text", ["[" * 100_000, "{a: " * 100_000, "- " * 100_000 + "x"])
def test_deep_nesting_fails_fast_without_recursion_error(text):
    t0 = time.perf_counter()
    msg = one_line_error(text)
    assert f"nested deeper than {yamlio.MAX_DEPTH} levels" in msg
    # the check stops at MAX_DEPTH; a generous bound against a parse of the whole input
    assert time.perf_counter() - t0 < 10.0


def test_nesting_within_the_limit_reads():
    depth = yamlio.MAX_DEPTH - 1
    doc = parse_yaml("[" * depth + "]" * depth)
    for _ in range(depth - 1):
        doc = doc[0]
    assert doc == []


@pytest.mark.parametrize("text, fragment", [
    ("", "is empty"),
    ("   \n\n", "is empty"),
    ("# only a comment\n", "holds no value"),
    ("a: [1, 2\n", "not valid YAML"),
    ("a: 1\n---\nb: 2\n", "but found another document"),
    ("x\x00y", "binary data"),
    ("a: \x07\n", "binary data"),
    ("a: !!python/object:os.system ls\n", "not valid YAML"),
    ("a: " + "9" * 5000 + "\n", "too long"),
])
def test_bad_text_is_one_line(text, fragment):
    assert fragment in one_line_error(text)


def test_read_guards(tmp_path):
    def fails(path, fragment, **kw):
        with pytest.raises(UserError) as exc:
            read_yaml(path, **kw)
        msg = str(exc.value)
        assert "\n" not in msg and str(path) in msg and fragment in msg, msg

    fails(tmp_path / "missing.yaml", "no such preset file", what="preset file")
    fails(tmp_path, "is a directory, not a scenario file", what="scenario file")
    empty = tmp_path / "empty.yaml"
    empty.write_bytes(b"")
    fails(empty, "is empty")
    latin = tmp_path / "latin1.yaml"
    latin.write_bytes("note: caf\xe9\n".encode("latin-1"))
    fails(latin, "is not UTF-8 text (byte 0xe9 at offset 9)")
    binary = tmp_path / "image.yaml"
    binary.write_bytes(b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR")
    fails(binary, "not UTF-8")
    big = tmp_path / "big.yaml"
    big.write_bytes(b"a: " + b"x" * yamlio.MAX_BYTES + b"\n")
    t0 = time.perf_counter()
    fails(big, "is larger than")
    assert time.perf_counter() - t0 < 1.0  # refused before parsing: no parse of 1 MB


def test_read_accepts_utf8_with_bom(tmp_path):
    path = tmp_path / "bom.yaml"
    path.write_bytes("\ufeffnote: café\nx: 1e-3\n".encode())
    assert read_yaml(path) == {"note": "café", "x": 1e-3}


def test_error_kind_is_the_callers(tmp_path):
    class PresetError(UserError):
        pass

    with pytest.raises(PresetError, match="not valid YAML"):
        parse_yaml("a: 1\na: 2\n", error=PresetError)
    with pytest.raises(PresetError, match="no such"):
        read_yaml(tmp_path / "none.yaml", error=PresetError)
