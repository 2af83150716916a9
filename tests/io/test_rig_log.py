"""Tests for the rig log format (finrocket_sim.io.riglog)."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from finrocket_sim.io.riglog import (
    COLUMN_LIMITS,
    REQUIRED_COLUMNS,
    RigLogError,
    RigLogWarning,
    RigLogWriter,
    column_spec,
    read_rig_log,
    rig_log_columns,
)

META = {
    "rig_id": "tunnel-A",
    "air_speed_m_s": 20.0,
    "sample_rate_hz": 200.0,
    "software_version": "finrocket-sim test",
    "synthetic": True,
    "notes": "step on fin 1\nsecond line",
    "operator": "jd",
}


def _row(i: int, cols: list[str]) -> dict[str, float]:
    row = {}
    for j, c in enumerate(cols):
        if c == "t_s":
            row[c] = 0.005 * i
        elif c in ("seq", "flags"):
            row[c] = i
        else:
            row[c] = ((i * 7 + j * 3) % 50) * 0.37 - 9.0
    return row


def _write(path: Path, n: int = 5, cols: list[str] | None = None, **kw) -> list[dict]:
    cols = cols or rig_log_columns(measured_fins=True, seq=True, flags=True)
    rows = [_row(i, cols) for i in range(n)]
    with RigLogWriter(path, META, cols, **kw) as w:
        for r in rows:
            w.write_row(r)
    return rows


# -- round trip ------------------------------------------------------------------


def test_round_trip_values_and_meta(tmp_path: Path) -> None:
    cols = rig_log_columns(measured_fins=True, seq=True, flags=True, model_prefixes=["linear"])
    cols += ["nonlinear_theta_deg", "dyn_pressure_pa"]
    meta = dict(META, units={"dyn_pressure_pa": "Pa"})
    path = tmp_path / "run.csv"
    rng = np.random.default_rng(1)
    rows = []
    with RigLogWriter(path, meta, cols) as w:
        t = 0.0
        for i in range(50):
            t += rng.uniform(0.001, 0.01)  # uneven sample times are allowed
            row = {c: float(rng.uniform(-80, 80)) for c in cols}
            row.update(t_s=t, seq=i, flags=int(rng.integers(0, 2**16)))
            row["dyn_pressure_pa"] = float(rng.uniform(0, 1e5))
            w.write_row(row)
            rows.append(row)
        assert w.rows_written == 50
    data, got = read_rig_log(path)
    assert list(data) == cols
    for c in cols:
        np.testing.assert_array_equal(data[c], [r[c] for r in rows])  # exact (repr)
    assert data["seq"].dtype == np.int64 and data["flags"].dtype == np.int64
    assert data["t_s"].dtype == np.float64
    assert got["format"] == "finrocket-rig-log" and got["format_version"] == 1
    for k in ("rig_id", "air_speed_m_s", "sample_rate_hz", "software_version", "synthetic"):
        assert got[k] == META[k]
    assert got["notes"] == META["notes"]
    assert got["operator"] == "jd"
    assert got["units"]["dyn_pressure_pa"] == "Pa"
    assert got["units"]["p_deg_s"] == "deg/s"
    assert got["units"]["linear_q_deg_s"] == "deg/s"
    assert got["columns"] == cols


def test_sequence_rows_and_minimal_columns(tmp_path: Path) -> None:
    path = tmp_path / "min.csv"
    cols = list(REQUIRED_COLUMNS)
    meta = {k: META[k] for k in ("rig_id", "air_speed_m_s", "sample_rate_hz")}
    meta["synthetic"] = False
    with RigLogWriter(path, meta, cols) as w:
        w.write_row([0.0] * len(cols))
        w.write_row(np.array([0.5] + [1.0] * (len(cols) - 1)))
    data, got = read_rig_log(path)
    assert got["synthetic"] is False
    assert got["software_version"]  # defaulted
    assert got["notes"] == ""
    np.testing.assert_array_equal(data["t_s"], [0.0, 0.5])


def test_header_only_log_reads_as_empty(tmp_path: Path) -> None:
    path = tmp_path / "empty.csv"
    RigLogWriter(path, META, list(REQUIRED_COLUMNS)).close()
    data, _ = read_rig_log(path)
    assert all(v.shape == (0,) for v in data.values())


def test_column_spec_and_limits() -> None:
    assert column_spec("delta3_cmd_deg") == ("deg", (-90.0, 90.0))
    assert column_spec("linear_theta_deg") == ("deg", COLUMN_LIMITS["theta_deg"])
    assert column_spec("mj_model_r_deg_s") == ("deg/s", (-5000.0, 5000.0))
    assert column_spec("dyn_pressure_pa") == (None, None)


# -- writer behaviour ---------------------------------------------------------------


def test_refuses_to_overwrite(tmp_path: Path) -> None:
    path = tmp_path / "run.csv"
    _write(path, n=3)
    before = path.read_bytes()
    with pytest.raises(FileExistsError, match="overwrite=True"):
        RigLogWriter(path, META, list(REQUIRED_COLUMNS))
    assert path.read_bytes() == before  # nothing already written is lost
    _write(path, n=2, overwrite=True)
    data, _ = read_rig_log(path)
    assert len(data["t_s"]) == 2


def test_close_is_idempotent_and_write_after_close_fails(tmp_path: Path) -> None:
    w = RigLogWriter(tmp_path / "a.csv", META, list(REQUIRED_COLUMNS), fsync=True)
    w.write_row([0.0] * len(REQUIRED_COLUMNS))
    w.close()
    w.close()
    assert w.closed
    with pytest.raises(ValueError, match="closed"):
        w.write_row([1.0] * len(REQUIRED_COLUMNS))


@pytest.mark.parametrize(
    "patch, column, allowed",
    [
        ({"delta2_cmd_deg": 90.5}, "delta2_cmd_deg", "[-90, 90]"),
        ({"q_deg_s": float("nan")}, "q_deg_s", "finite"),
        ({"psi_deg": float("inf")}, "psi_deg", "finite"),
        ({"seq": 1.5}, "seq", "integer"),
        ({"flags": -1}, "flags", "integer"),
        ({"t_s": 0.0}, "t_s", "strictly increasing"),
        ({"phi_deg": "abc"}, "phi_deg", "finite"),
    ],
)
def test_writer_rejects_bad_rows_and_writes_nothing(
    tmp_path: Path, patch: dict, column: str, allowed: str
) -> None:
    path = tmp_path / "w.csv"
    cols = rig_log_columns(seq=True, flags=True)
    with RigLogWriter(path, META, cols) as w:
        w.write_row(_row(0, cols))
        w.write_row(_row(1, cols))
        bad = dict(_row(2, cols), **patch)
        with pytest.raises(RigLogError) as ei:
            w.write_row(bad)
        assert ei.value.column == column
        assert ei.value.line is not None and f"line {ei.value.line}" in str(ei.value)
        assert allowed in str(ei.value)
        w.write_row(_row(2, cols))
    data, _ = read_rig_log(path)
    assert len(data["t_s"]) == 3


def test_writer_rejects_bad_keys_columns_and_meta(tmp_path: Path) -> None:
    cols = list(REQUIRED_COLUMNS)
    with RigLogWriter(tmp_path / "k.csv", META, cols) as w:
        row = _row(0, cols)
        with pytest.raises(RigLogError, match="missing"):
            w.write_row({k: v for k, v in row.items() if k != "q_deg_s"})
        with pytest.raises(RigLogError, match="unknown"):
            w.write_row(dict(row, typo_col=1.0))
        with pytest.raises(RigLogError, match="exactly"):
            w.write_row([0.0] * 3)
    with pytest.raises(RigLogError, match="required column missing"):
        RigLogWriter(tmp_path / "c.csv", META, cols[:-1])
    with pytest.raises(RigLogError, match="duplicate"):
        RigLogWriter(tmp_path / "d.csv", META, cols + ["t_s"])
    with pytest.raises(RigLogError, match="needs its unit"):
        RigLogWriter(tmp_path / "e.csv", META, cols + ["dyn_pressure_pa"])
    with pytest.raises(RigLogError, match="not allowed; allowed: 'deg/s'"):
        RigLogWriter(tmp_path / "f.csv", dict(META, units={"p_deg_s": "rad/s"}), cols)
    with pytest.raises(RigLogError, match="synthetic"):
        RigLogWriter(tmp_path / "g.csv", {k: v for k, v in META.items() if k != "synthetic"}, cols)
    with pytest.raises(RigLogError, match="air_speed_m_s"):
        RigLogWriter(tmp_path / "h.csv", dict(META, air_speed_m_s=-1), cols)
    with pytest.raises(RigLogError, match="rig_id"):
        RigLogWriter(tmp_path / "i.csv", dict(META, rig_id="two\nlines"), cols)
    assert not any((tmp_path / n).exists() for n in "cdefghi")


# -- crash safety -------------------------------------------------------------------


def test_rows_survive_when_writer_is_never_closed(tmp_path: Path) -> None:
    path = tmp_path / "crash.csv"
    cols = rig_log_columns(seq=True)
    w = RigLogWriter(path, META, cols)
    rows = [_row(i, cols) for i in range(20)]
    for r in rows:
        w.write_row(r)
    # no close(): read what is on disk now, as another process would
    data, _ = read_rig_log(path)
    np.testing.assert_array_equal(data["seq"], np.arange(20))
    np.testing.assert_array_equal(data["theta_deg"], [r["theta_deg"] for r in rows])
    w.close()


def test_rows_survive_a_hard_process_crash(tmp_path: Path) -> None:
    path = tmp_path / "crash.csv"
    # The child imports only the rig log package (numpy and the standard library): fast start.
    code = textwrap.dedent(
        f"""
        import os
        from finrocket_sim.io.riglog import RigLogWriter, rig_log_columns
        cols = rig_log_columns(seq=True)
        w = RigLogWriter({str(path)!r}, {META!r}, cols)
        for i in range(30):
            w.write_row({{c: (i if c == "seq" else 0.01 * i) for c in cols}})
        os._exit(3)  # no close, no interpreter shutdown, no buffer flush
        """
    )
    proc = subprocess.run([sys.executable, "-c", code], timeout=60)
    assert proc.returncode == 3
    data, _ = read_rig_log(path)
    np.testing.assert_array_equal(data["seq"], np.arange(30))


def test_truncated_last_line(tmp_path: Path) -> None:
    path = tmp_path / "t.csv"
    _write(path, n=4)
    with open(path, "a") as f:
        f.write("0.5,1.0,2.")  # half a row, no newline
    with pytest.raises(RigLogError) as ei:
        read_rig_log(path)
    assert "truncated" in str(ei.value) and ei.value.line == _line_count(path)
    with pytest.warns(RigLogWarning, match=f"line {_line_count(path)}: the last row is cut off"):
        data, _ = read_rig_log(path, allow_truncated_tail=True)
    assert len(data["t_s"]) == 4


def test_a_complete_last_row_without_newline_is_used(tmp_path: Path) -> None:
    # another tool (or an editor) may leave out the final newline: the row is whole
    path = tmp_path / "t.csv"
    rows = _write(path, n=4)
    path.write_bytes(path.read_bytes()[:-1])  # drop the final "\n" only
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no warning for a whole row
        data, _ = read_rig_log(path, allow_truncated_tail=True)
    np.testing.assert_array_equal(data["t_s"], [r["t_s"] for r in rows])
    data, _ = read_rig_log(path)  # the strict reading keeps it too
    assert len(data["t_s"]) == 4


def test_a_header_without_rows_can_be_refused(tmp_path: Path) -> None:
    path = tmp_path / "empty.csv"
    RigLogWriter(path, META, list(REQUIRED_COLUMNS)).close()
    with pytest.raises(RigLogError, match="0 data row"):
        read_rig_log(path, min_rows=2)


def test_a_directory_is_not_a_log(tmp_path: Path) -> None:
    with pytest.raises(RigLogError, match="is a directory"):
        read_rig_log(tmp_path)


def test_atomic_writer_appears_only_complete(tmp_path: Path) -> None:
    path = tmp_path / "a.csv"
    _write(path, n=2)
    before = path.read_bytes()
    cols = rig_log_columns(measured_fins=True, seq=True, flags=True)
    with pytest.raises(KeyboardInterrupt):
        with RigLogWriter(path, META, cols, overwrite=True, atomic=True) as w:
            w.write_row(_row(0, cols))
            assert path.read_bytes() == before  # nothing under the name while writing
            raise KeyboardInterrupt
    assert path.read_bytes() == before  # the good earlier log is kept
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.csv"]  # no temporary left
    _write(path, n=3, overwrite=True, atomic=True)
    assert len(read_rig_log(path)[0]["t_s"]) == 3
    with pytest.raises(FileExistsError):
        _write(path, n=1, atomic=True)  # without overwrite an existing log is kept
    assert len(read_rig_log(path)[0]["t_s"]) == 3


def _line_count(path: Path) -> int:
    return len(path.read_text().split("\n"))


# -- reader validation: every error names file, line, column and what is allowed ---

BASE_COLS = rig_log_columns(seq=True)


def _good_lines(tmp_path: Path) -> list[str]:
    path = tmp_path / "good.csv"
    _write(path, n=4, cols=BASE_COLS)
    return path.read_text().split("\n")[:-1]


def _find(lines: list[str], prefix: str) -> int:
    return next(i for i, s in enumerate(lines) if s.startswith(prefix))


def _set_field(lines: list[str], row: int, col: str, value: str) -> int:
    """Set a value in data row ``row`` (0-based); return its 1-based line number."""
    hdr = _find(lines, "t_s,")
    i = hdr + 1 + row
    fields = lines[i].split(",")
    fields[BASE_COLS.index(col)] = value
    lines[i] = ",".join(fields)
    return i + 1


def _mut_format(lines):
    lines[0] = "# format: some-other-log 1"
    return 1, "format", "finrocket-rig-log 1"


def _mut_version(lines):
    lines[0] = "# format: finrocket-rig-log 2"
    return 1, "format", "allowed: 1"


def _mut_unit(lines):
    i = _find(lines, "# units:")
    lines[i] = lines[i].replace("q_deg_s=deg/s", "q_deg_s=rad/s")
    return i + 1, "q_deg_s", "allowed: 'deg/s'"


def _mut_unit_missing(lines):
    i = _find(lines, "# units:")
    lines[i] = lines[i].replace(", r_deg_s=deg/s", "")
    return i + 1, "r_deg_s", "allowed: 'deg/s'"


def _mut_required_column(lines):
    i = _find(lines, "t_s,")
    lines[i] = lines[i].replace("psi_deg", "psi_rad")
    return i + 1, "psi_deg", "required"


def _mut_duplicate_column(lines):
    i = _find(lines, "t_s,")
    lines[i] = lines[i].replace("seq", "t_s")
    return i + 1, "t_s", "unique"


def _mut_time_back(lines):
    return _set_field(lines, 2, "t_s", "0.001"), "t_s", "strictly increasing"


def _mut_time_equal(lines):
    return _set_field(lines, 1, "t_s", "0.0"), "t_s", "strictly increasing"


def _mut_nan(lines):
    return _set_field(lines, 1, "theta_deg", "nan"), "theta_deg", "finite"


def _mut_inf(lines):
    return _set_field(lines, 3, "p_deg_s", "-inf"), "p_deg_s", "finite"


def _mut_overflow(lines):
    return _set_field(lines, 3, "q_deg_s", "1e999"), "q_deg_s", "finite"


def _mut_deflection(lines):
    return _set_field(lines, 2, "delta4_cmd_deg", "90.01"), "delta4_cmd_deg", "[-90, 90] deg"


def _mut_rate(lines):
    return _set_field(lines, 0, "r_deg_s", "-5000.5"), "r_deg_s", "[-5000, 5000] deg/s"


def _mut_attitude(lines):
    return _set_field(lines, 0, "phi_deg", "361"), "phi_deg", "[-360, 360] deg"


def _mut_parse(lines):
    return _set_field(lines, 1, "q_deg_s", "12abc"), "q_deg_s", "cannot parse"


def _mut_underscore(lines):
    return _set_field(lines, 1, "q_deg_s", "1_000"), "q_deg_s", "cannot parse"


def _mut_empty_field(lines):
    return _set_field(lines, 1, "phi_deg", ""), "phi_deg", "cannot parse"


def _mut_seq_fraction(lines):
    return _set_field(lines, 2, "seq", "2.5"), "seq", "integer"


def _mut_field_count(lines):
    i = _find(lines, "t_s,") + 2
    lines[i] = lines[i] + ",1.0"
    return i + 1, None, f"exactly {len(BASE_COLS)}"


def _mut_synthetic(lines):
    i = _find(lines, "# synthetic:")
    lines[i] = "# synthetic: maybe"
    return i + 1, "synthetic", "'true' or 'false'"


def _mut_air_speed(lines):
    i = _find(lines, "# air_speed_m_s:")
    lines[i] = "# air_speed_m_s: -3"
    return i + 1, "air_speed_m_s", "0 <= x <= 400"


def _mut_sample_rate(lines):
    i = _find(lines, "# sample_rate_hz:")
    lines[i] = "# sample_rate_hz: 0"
    return i + 1, "sample_rate_hz", "0 < x"


def _mut_missing_meta(lines):
    i = _find(lines, "# rig_id:")
    del lines[i]
    return _find(lines, "t_s,"), "rig_id", "required"


def _mut_duplicate_meta(lines):
    i = _find(lines, "# rig_id:")
    lines.insert(i + 1, "# rig_id: other")
    return i + 2, "rig_id", "allowed once"


def _mut_bad_meta_line(lines):
    lines.insert(2, "#no colon here")
    return 3, None, "'# key: value'"


def _mut_comment_after_header(lines):
    i = _find(lines, "t_s,") + 2
    lines.insert(i, "# late comment")
    return i + 1, None, "only before"


MUTATIONS = [
    _mut_format,
    _mut_version,
    _mut_unit,
    _mut_unit_missing,
    _mut_required_column,
    _mut_duplicate_column,
    _mut_time_back,
    _mut_time_equal,
    _mut_nan,
    _mut_inf,
    _mut_overflow,
    _mut_deflection,
    _mut_rate,
    _mut_attitude,
    _mut_parse,
    _mut_underscore,
    _mut_empty_field,
    _mut_seq_fraction,
    _mut_field_count,
    _mut_synthetic,
    _mut_air_speed,
    _mut_sample_rate,
    _mut_missing_meta,
    _mut_duplicate_meta,
    _mut_bad_meta_line,
    _mut_comment_after_header,
]


@pytest.mark.parametrize("mutate", MUTATIONS, ids=lambda f: f.__name__[5:])
def test_validation_errors_name_file_line_column(tmp_path: Path, mutate) -> None:
    lines = _good_lines(tmp_path)
    line, column, allowed = mutate(lines)
    path = tmp_path / "bad.csv"
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(RigLogError) as ei:
        read_rig_log(path)
    err = ei.value
    msg = str(err)
    assert isinstance(err, ValueError)
    assert str(path) in msg
    assert err.line == line and f"line {line}" in msg, msg
    if column is not None:
        assert err.column == column and f"'{column}'" in msg, msg
    assert "allowed" in msg and allowed in msg, msg


def test_non_utf8_names_the_line(tmp_path: Path) -> None:
    lines = _good_lines(tmp_path)
    path = tmp_path / "bin.csv"
    raw = ("\n".join(lines) + "\n").encode().replace(b"tunnel-A", b"tunnel-\xff")
    path.write_bytes(raw)
    with pytest.raises(RigLogError, match=r"line 2.*UTF-8"):
        read_rig_log(path)


def test_first_error_reported_is_the_earliest_line(tmp_path: Path) -> None:
    lines = _good_lines(tmp_path)
    _set_field(lines, 3, "theta_deg", "nan")
    line = _set_field(lines, 1, "q_deg_s", "9999")
    path = tmp_path / "two.csv"
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(RigLogError) as ei:
        read_rig_log(path)
    assert ei.value.line == line and ei.value.column == "q_deg_s"


def test_crlf_and_blank_lines_are_accepted(tmp_path: Path) -> None:
    lines = _good_lines(tmp_path)
    lines.insert(_find(lines, "t_s,") + 2, "")
    path = tmp_path / "crlf.csv"
    path.write_bytes(("\r\n".join(lines) + "\r\n\r\n").encode())
    data, _ = read_rig_log(path)
    assert len(data["t_s"]) == 4


# -- reading in columns ------------------------------------------------------------


def _long_log(path: Path, rows: int, odd: dict[int, str] | None = None) -> list[str]:
    """A log of `rows` rows of random numbers written as text by hand (the header of the
    writer), with some data lines replaced by `odd` ({row: line}); its data lines."""
    cols = rig_log_columns(measured_fins=True, seq=True)
    with RigLogWriter(path, META, cols):
        pass
    rng = np.random.default_rng(4)
    vals = rng.uniform(-80.0, 80.0, (rows, len(cols)))
    vals[:, 0] = np.arange(rows) * 0.001
    lines = [",".join([*(repr(float(v)) for v in row[:-1]), str(i)])
             for i, row in enumerate(vals)]
    for k, text in (odd or {}).items():
        lines[k] = text
    with open(path, "a", newline="") as f:
        f.write("\n".join(lines) + "\n")
    return lines


def test_a_long_log_reads_to_the_same_doubles_as_python_float(tmp_path: Path) -> None:
    """Rows parsed a piece of text at a time, most in one go by numpy and the pieces with
    an odd line (a blank line, a CR LF, a non-breaking space the format's blanks allow,
    a number with an exponent and no fraction) line by line: every value is the double
    Python's float reads from its text, in file order, in pieces of any length."""
    path = tmp_path / "long.csv"
    n = 30_000  # about 8 MB: several pieces
    t = lambda k: repr(k * 0.001)  # noqa: E731
    odd = {17_000: "", 17_001: f"{t(17_001)},1e1,\u00a02.5,-3.,+.5," + ",".join(["0"] * 10)
           + ",17001\r", 25_000: "   "}
    lines = _long_log(path, n, odd)
    data, meta = read_rig_log(path)
    want = [[float(f) for f in line.split(",")] for line in lines if line.strip()]
    got = np.column_stack([data[c] for c in meta["columns"]])
    assert got.shape == (n - 2, len(meta["columns"]))
    assert np.array_equal(got, np.array(want))
    assert data["seq"].dtype == np.int64


def test_an_error_deep_in_a_long_log_names_its_line(tmp_path: Path) -> None:
    """A value out of range in a later piece and a row of too few values after it: the
    earlier one is reported, by its line in the file."""
    path = tmp_path / "bad.csv"
    # 9999 is out of range from the attitude on (360 deg; the commands before it in range)
    lines = _long_log(path, 20_000, {12_345: ",".join(["0.5"] * 5 + ["9999"] * 10 + ["1"]),
                                     15_000: "1,2,3"})
    first_row_line = path.read_text().splitlines().index(lines[0]) + 1
    with pytest.raises(RigLogError) as info:
        read_rig_log(path)
    assert info.value.line == first_row_line + 12_345
    assert info.value.column == "phi_deg"
