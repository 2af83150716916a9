"""What `envelope`, `regress` and `identify` print is what their files hold (envelope.json,
summary.json, identify.json), each figure under the file's name for it, to the precision
printed.

A printed figure is the file's value rounded for the terminal: it may differ from it by
half a unit in its last printed digit, no more (`close`). Counts are compared exactly.
"""

from __future__ import annotations

import json
import re

from finrocket_sim.cli import main
from finrocket_sim.runs import regress as R
from tests.cli.figures import close
from tests.cli.messages import message_lines

CASE = "pitch_step_30deg"  # one ideal 13 s case, about a second
#: moved by 1 % in the drifted check: a nonlinear and a linear figure
MOVED = (f"{CASE}/nonlinear/pitch/steady_state", f"{CASE}/linear/pitch/peak")


def test_close_is_half_a_unit_of_the_last_digit_shown():
    assert close("2.5", 2.549) and close("2.5", 2.45) and not close("2.5", 2.56)
    assert close("-26.74747496", -26.747474957755) and not close("-26.74747496", -26.7474749)
    assert close("1.5e-05", 1.54e-5) and not close("1.5e-05", 1.56e-5)
    assert close("4", 4.0)


# ---------------------------------------------------------------------------------------
# envelope
# ---------------------------------------------------------------------------------------
HEADLINE = re.compile(
    r"^envelope: (\d+) runs \((\d+) amplitudes_deg x (\d+) speeds_m_s x (\d+) channels x "
    r"(\d+) configs, duration_s (\S+) each\), elapsed_s (\S+) on the batch engine with "
    r"jobs (\d+) \(threads\)$", re.M)
BELOW = re.compile(r"(\S+) m/s: below (\S+) % at ([\d., ]+) deg \(min (\S+) %\)")
EVERYWHERE = re.compile(r"fit >= (\S+) % everywhere \(min (\S+) %\)")
STUCK = re.compile(r"(\S+) m/s: <= (\S+) deg")


def _amplitudes(text: str) -> list[float]:
    return [float(a) for a in text.split(", ")]


def test_envelope_prints_the_figures_of_its_json(tmp_path, capsys):
    assert main(["envelope", "--quick", "--jobs", "2", "--out", str(tmp_path)]) == 0
    text = capsys.readouterr().out
    env = json.loads((tmp_path / "envelope.json").read_text())
    m = HEADLINE.search(text)
    assert m is not None, text
    runs, amps, speeds, channels, configs, duration, elapsed, jobs = m.groups()
    assert (int(runs), int(amps), int(speeds), int(channels), int(configs), int(jobs)) == (
        env["runs"], len(env["amplitudes_deg"]), len(env["speeds_m_s"]),
        len(env["channels"]), len(env["configs"]), env["jobs"])
    assert close(duration, env["duration_s"]) and close(elapsed, env["elapsed_s"])
    # the findings: the file's lines, in order, right after the headline ...
    lines = text[m.end():].strip().splitlines()
    assert [ln.strip() for ln in lines[:len(env["findings"])]] == env["findings"]
    # ... and each of their figures the boundary's (threshold_pct, amplitudes_below_deg,
    # min_fit_pct, stuck_amplitudes_deg), one line per config and channel
    pairs = [(cfg, ch) for cfg in env["boundary"] for ch in env["boundary"][cfg]]
    assert len(pairs) == len(env["findings"])
    seen = 0
    for (cfg, ch), line in zip(pairs, env["findings"], strict=True):
        assert line.startswith(f"{cfg}, {ch} "), line
        per = env["boundary"][cfg][ch]
        for speed, thr, below, least in BELOW.findall(line):
            assert close(thr, env["threshold_pct"]), line
            assert _amplitudes(below) == per[speed]["amplitudes_below_deg"], line
            assert close(least, per[speed]["min_fit_pct"]), line
            seen += 1
        for thr, least in EVERYWHERE.findall(line):
            assert close(thr, env["threshold_pct"]), line
            assert close(least, min(b["min_fit_pct"] for b in per.values()
                                    if b["min_fit_pct"] is not None)), line
            seen += 1
        for speed, most in STUCK.findall(line):
            assert close(most, max(per[speed]["stuck_amplitudes_deg"])), line
            seen += 1
    assert seen >= len(pairs)  # every line had figures to check


# ---------------------------------------------------------------------------------------
# regress
# ---------------------------------------------------------------------------------------
def _check(tmp_path, capsys, moved: tuple[str, ...]):
    """regress of CASE against a copy of the shipped baselines with the `moved` metrics
    1 % off: (exit code, stdout, stderr without progress, summary.json)."""
    base = tmp_path / "baselines" / "regress.json"
    base.parent.mkdir()
    doc = json.loads(R.default_baselines().read_text())
    for k in moved:
        doc["metrics"][k] *= 1.01
    base.write_text(json.dumps(doc))
    out = tmp_path / "out"
    code = main(["regress", "--baselines", str(base), "--only", CASE, "--out", str(out)])
    text, err = capsys.readouterr()
    return code, text, message_lines(err), json.loads((out / "summary.json").read_text())


def _case_seconds(text: str, summary: dict) -> None:
    """Each case's line: its seconds, summary.json's case_seconds."""
    for case, seconds in summary["case_seconds"].items():
        m = re.search(rf"^  {re.escape(case)} +(\S+) s$", text, re.M)
        assert m is not None and close(m.group(1), seconds), (case, text)


def test_a_passing_regress_prints_the_figures_of_its_summary(tmp_path, capsys):
    code, text, err, summary = _check(tmp_path, capsys, ())
    assert code == 0 and not err, err
    _case_seconds(text, summary)
    m = re.search(r"^regress: (\d+) metrics checked, of (\d+) case\(s\), within tolerance "
                  r"of (.+) \(elapsed_s (\S+)\)$", text, re.M)
    assert m is not None, text
    checked, cases, baselines, elapsed = m.groups()
    assert (int(checked), int(cases), baselines) == (
        summary["checked"], len(summary["cases"]), summary["baselines"])
    assert summary["passed"] and close(elapsed, summary["elapsed_s"])


def test_a_drifted_regress_prints_the_figures_of_its_summary(tmp_path, capsys):
    code, text, err, summary = _check(tmp_path, capsys, MOVED)
    assert code == 1 and len(err) == 1, err
    _case_seconds(text, summary)
    # the table of drifts: its headings the keys of a metric in summary.json
    lines = text.splitlines()
    head = next(i for i, ln in enumerate(lines) if ln.startswith("metric "))
    assert lines[head].split() == ["metric", "baseline", "value", "tolerance;", "reason"]
    rows = lines[head + 1:head + 1 + len(summary["drifted"])]
    assert sorted(r.split()[0] for r in rows) == sorted(MOVED) == sorted(summary["drifted"])
    for row in rows:
        path, baseline, value, rest = row.split(None, 3)
        m = summary["metrics"][path]
        assert close(baseline, m["baseline"]) and close(value, m["value"]), row
        assert rest == f"{m['tolerance']}; {m['reason']}", row
    # the verdict: drifted, checked, the baselines file and elapsed_s
    v = re.fullmatch(r"finrocket-sim: check failed: (\d+) of (\d+) metrics checked drifted "
                     r"from (.+) \(elapsed_s (\S+)\); (.*)", err[0])
    assert v is not None, err[0]
    drifted, checked, baselines, elapsed, hint = v.groups()
    assert (int(drifted), int(checked), baselines) == (
        len(summary["drifted"]), summary["checked"], summary["baselines"])
    assert close(elapsed, summary["elapsed_s"]) and not summary["passed"]
    # the update it suggests rewrites the file checked, not the checkout's own
    assert hint.endswith(f"`finrocket-sim regress --update --baselines {baselines}`"), hint


# ---------------------------------------------------------------------------------------
# identify
# ---------------------------------------------------------------------------------------
def test_identify_prints_the_figures_of_its_json(tmp_path, capsys):
    from tests.cli.test_cli_identify_progress import _synth

    log = _synth(tmp_path, 2.0, 100.0)
    capsys.readouterr()  # synth-log's own lines
    keys = ["fins.lift_slope", "gimbal.pitch.damping"]
    assert main(["identify", str(log), "--params", ",".join(keys), "--no-plots",
                 "--out", str(tmp_path / "id")]) == 0
    lines = capsys.readouterr().out.splitlines()
    doc = json.loads((tmp_path / "id" / "identify.json").read_text())
    # the estimates table: its header names an estimate's keys, a row per parameter
    header = lines[0].split()
    assert header == ["parameter", "initial", "value", "ci95_half_width",
                      "white_ci95_half_width", "effective_samples", "unit"]
    rows = {cells[0]: dict(zip(header, cells, strict=True))
            for cells in (ln.split(maxsplit=6) for ln in lines[1:1 + len(keys)])}  # a unit: words
    assert sorted(rows) == sorted(keys) == sorted(doc["estimates"])
    for key, row in rows.items():
        e = doc["estimates"][key]
        assert row["unit"] == e["unit"]
        for name in header[1:-1]:
            assert close(row[name], e[name]), (key, name, row[name], e[name])
    text = "\n".join(lines)
    u = doc["uncertainty"]
    m = re.search(r"uncertainty: method (\S+), samples (\d+) \(bandwidth_rows per log: "
                  r"(\S+) (\d+)\)", text)
    assert m and m[1] == u["method"] and int(m[2]) == u["samples"]
    assert int(m[4]) == u["per_log"][m[3]]["bandwidth_rows"]
    m = re.search(r"cost_before (\S+) -> cost_after (\S+) \(s2 (\S+), nfev (\d+) ", text)
    assert m and int(m[4]) == doc["nfev"]
    for printed, key in zip(m.groups()[:3], ("cost_before", "cost_after", "s2"), strict=True):
        assert close(printed, doc[key]), key
    fits = re.search(r"(\S+): NRMSE fit_before -> fit_after \[%\] (.+)$", text, re.M)
    shown = re.findall(r"(\w+) (\S+) -> (\S+)", fits[2])
    excited = {a: v for a, v in doc["fit_before"][fits[1]].items() if v is not None}
    assert [a for a, _, _ in shown] == list(excited)
    for axis, before, after in shown:
        assert close(before, doc["fit_before"][fits[1]][axis])
        assert close(after, doc["fit_after"][fits[1]][axis])


# ---------------------------------------------------------------------------------------
# linearize
# ---------------------------------------------------------------------------------------
_MARGINS = re.compile(r"PM (\S+) @ (\S+), DM (\S+), GM (\S+)")


def test_linearize_prints_the_figures_of_its_summary(tmp_path, capsys):
    assert main(["linearize", "--out", str(tmp_path / "lin")]) == 0
    text = capsys.readouterr().out
    doc = json.loads((tmp_path / "lin" / "summary.json").read_text())
    m = re.search(r"max relative difference A: (\S+), B: (\S+)", text)
    assert close(m[1], doc["max_rel_diff_A"]) and close(m[2], doc["max_rel_diff_B"])
    # every entry row of the table: FD, analytic and their relative difference
    entries = {(e["row"], e["col"]): e for e in doc["entries_A"] + doc["entries_B"]}
    rows = re.findall(r"^  (\w+) +(\w+) +(\S+) +(\S+) +(\S+)  \S", text, re.M)
    shown = [r for r in rows if (r[0], r[1]) in entries]
    assert len(shown) == sum(e["term"] != "kinematic" for e in entries.values()) > 10
    for row, col, fd, analytic, rel in shown:
        e = entries[row, col]
        assert close(fd, e["fd"]) and close(analytic, e["analytic"])
        assert close(rel, e["rel_diff"])
    # the margins, finite-difference and analytic, per axis
    for axis, m in doc["margins"].items():
        line = re.search(rf"^   {axis} .*$", text, re.M)[0]
        for printed, side in zip(_MARGINS.findall(line)[:2], ("fd", "analytic"), strict=True):
            for value, key in zip(printed, ("pm_deg", "wc_rad_s", "dm_ms", "gm_db"),
                                  strict=True):
                want = m[side][key]
                assert (value == "none") if want is None else close(value, want), (axis, key)
