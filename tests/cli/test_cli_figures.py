"""What `design` and `compare` print are the figures of their files, under the files' names:
every printed figure is parsed back and found, by its name, in design.json / table.json /
paper_table.json / frequency_response.json, equal to the printed precision."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

from finrocket_sim.cli import main
from tests.cli.figures import close
from tests.cli.messages import PROGRESS_LINE

REPO = Path(__file__).resolve().parents[2]


def check_figure(text: str, value, name: str) -> None:
    """A printed cell against the file's value: '-' for none, words as they are, and a
    number printed with k decimals is the file's value rounded to k decimals (`close`)."""
    if text in ("-", "—"):
        assert value is None, (name, text, value)
    elif isinstance(value, bool) or isinstance(value, str):
        assert text == str(value), (name, text, value)
    else:
        assert value is not None and math.isfinite(value), (name, text, value)
        assert close(text, value), (name, text, value)


def _at(entry: dict, path: str):
    """The value under a dotted column name (``disk.alpha``) of a JSON entry."""
    for key in path.split("."):
        entry = entry[key]
    return entry


def _last_progress_line(err: str) -> str:
    return [ln for ln in err.splitlines() if PROGRESS_LINE.match(ln)][-1]


# --- design -------------------------------------------------------------------------------
#: the columns that say which entry a row is (the others are its figures)
_ROW_KEYS = ("plant", "loop", "axis", "roll_rate_deg_s", "resolver_lead")


def design_tables(text: str) -> list[tuple[list[str], list[list[str]]]]:
    """The printed tables of `design`: (header, rows), each a list of its cells."""
    tables = []
    for line in text.splitlines():
        cells = line.split()
        if cells[:1] == ["plant"]:
            tables.append((cells, []))
        elif tables and cells[:1] in (["analytic"], ["rig"]):
            assert len(cells) == len(tables[-1][0]), line  # one cell a column
            tables[-1][1].append(cells)
    return tables


def _design_entry(report: dict, row: dict):
    """The design.json entry a printed row is of (its plant, loop, axis, roll rate)."""
    plant = row["plant"]
    if "roll_rate_deg_s" in row:
        entries = [e for e in report["spin"]["plants"][plant]
                   if f"{e['roll_rate_deg_s']:g}" == row["roll_rate_deg_s"]
                   and str(e["resolver_lead"]) == row["resolver_lead"]]
        assert len(entries) == 1, row
        return entries[0]["loops"][row["loop"]] if "loop" in row else entries[0]
    if "loop" in row:
        return report["plants"][plant]["loops"][row["loop"]]
    if "axis" in row:
        return report["plants"][plant]["step"][row["axis"]]
    return report["plants"][plant]


def test_design_prints_the_figures_of_its_design_json(tmp_path, capsys):
    # the smallest report with every table: one plant, one roll rate (about 8 s)
    out = tmp_path / "d"
    assert main(["design", "lqr", "--plant", "analytic", "--spin", "720",
                 "--out", str(out)]) == 0
    text, err = capsys.readouterr()
    report = json.loads((out / "design.json").read_text())
    c = report["controller"]
    m = re.search(r"controller (\S+) \((\S+)\) at (\S+) Hz, delay (\d+) sample\(s\), roll "
                  r"tracks the (\S+); preset (\S+)", text)
    assert m is not None, text
    for printed, value in zip(m.groups(), (c["name"], c["kind"], c["rate_hz"],
                                           c["delay_samples"], c["roll_mode"],
                                           report["preset"]), strict=True):
        check_figure(printed, value, "controller")
    m = re.search(r"resolver_lag_s (\S+) ", text)
    assert m is not None, text
    check_figure(m.group(1), report["spin"]["resolver_lag_s"], "resolver_lag_s")

    tables = design_tables(text)
    # loops, the loop as a whole, the steps; about the spin: the whole loop, the loops
    assert [len(rows) for _, rows in tables] == [3, 1, 3, 2, 4], tables
    for header, rows in tables:
        for cells in rows:
            row = dict(zip(header, cells, strict=True))
            entry = _design_entry(report, row)
            for name, cell in row.items():
                if name not in _ROW_KEYS:  # those found the entry (the roll rate as printed)
                    check_figure(cell, _at(entry, name), name)
    # the progress counted every loop: three, and pitch and yaw without and with the lead
    assert _last_progress_line(err).startswith("design: 100 %  7/7 loops, done")


# --- compare ------------------------------------------------------------------------------
def compare_rows(text: str):
    """The printed figures of `compare`'s table: (section, block, key, {axis: cell}), and
    the axes' (signal, unit) per block as its header names them."""
    rows, heads = [], {}
    section = block = None
    axes: list[tuple[str, str, str]] = []
    for line in text.splitlines():
        if line.startswith(("experiment:", "vs_rig_simulator:")):
            section, block = line.split(":")[0], None
        elif line.startswith("measured:"):
            block = "measured"
        elif line.startswith("model "):
            block = line.split()[1]
        elif line.startswith("  quantity "):
            axes = re.findall(r"(\w+) \((\w+), ([^)]+)\)", line)
            heads[section, block] = axes
        elif line.startswith("  ") and axes:
            cells = line.split()
            n = len(axes)
            assert len(cells) > n, line
            rows.append((section, block, cells[-n - 1],
                         dict(zip([a for a, _, _ in axes], cells[-n:], strict=True))))
        else:
            axes = []
    return rows, heads


def _check_estimates(text: str, pattern: str, estimates_of) -> int:
    """Lines `pattern` matches (groups: where, label, the figures): each figure named as
    the JSON names it and equal to it; how many lines."""
    lines = 0
    for line in text.splitlines():
        m = re.match(pattern, line)
        if m is None:
            continue
        where, label, rest = m.groups()
        estimate = estimates_of(where)[label]
        pairs = re.findall(r"\b([a-z_]+) ([-+]?\d[\d.e+-]*)", rest)
        assert pairs, line
        for name, cell in pairs:
            check_figure(cell, estimate[name], name)
        lines += 1
    return lines


def test_compare_of_two_csvs_prints_the_figures_of_its_table_json(tmp_path, capsys):
    # the chirp (linear and the rig ideal, 70 s each): Table 1 and the frequency response
    run = tmp_path / "run"
    assert main(["run", str(REPO / "scenarios" / "pitch_chirp.yaml"), "--backend",
                 "linear,nonlinear", "--config", "ideal", "--no-plots",
                 "--out", str(run)]) == 0
    capsys.readouterr()
    out = tmp_path / "c"
    assert main(["compare", str(run / "linear.csv"), str(run / "nonlinear.csv"),
                 "--reference", "nonlinear", "--bode", "--no-plots", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    table = json.loads((out / "table.json").read_text())
    axes = table["axes"]
    g = table["grid"]
    m = re.search(r"n_samples (\S+), t_start_s (\S+), t_end_s (\S+)", text)
    assert m is not None, text
    for printed, key in zip(m.groups(), ("n_samples", "t_start_s", "t_end_s"), strict=True):
        check_figure(printed, g[key], key)
    rows, heads = compare_rows(text)
    assert rows
    for (_, block), found in heads.items():
        assert found == [(a, axes[a]["signal"], axes[a]["unit"]) for a in axes], block
    printed = {}
    for _, block, key, cells in rows:
        for axis, cell in cells.items():
            check_figure(cell, axes[axis]["models"][block][key], f"{block} {axis} {key}")
        printed.setdefault(block, []).append(key)
    # every model's every figure, and nothing else
    first = next(iter(axes.values()))
    assert printed == {m["label"]: list(first["models"][m["label"]]) for m in table["models"]}
    fr = json.loads((out / "frequency_response.json").read_text())
    n = _check_estimates(text, r"^(\w+) frequency response (.+?): (.*)$",
                         lambda axis: fr["axes"][axis]["estimates"])
    assert n == len(table["models"]) + 1  # every trajectory, the reference's too


def test_compare_paper_prints_the_figures_of_its_paper_table_json(tmp_path, capsys):
    # the command's own runs (about 9 s without the plots)
    out = tmp_path / "p"
    assert main(["compare", "--paper", "--no-plots", "--out", str(out)]) == 0
    text, err = capsys.readouterr()
    t = json.loads((out / "paper_table.json").read_text())
    ex, sim = t["experiment"]["axes"], t["vs_rig_simulator"]["axes"]
    rows, heads = compare_rows(text)
    for (section, block), found in heads.items():
        axes = ex if section == "experiment" else sim
        assert found == [(a, axes[a]["signal"], axes[a]["unit"]) for a in axes], block
    printed = {}
    for section, block, key, cells in rows:
        for axis, cell in cells.items():
            if section == "vs_rig_simulator":
                value = sim[axis]["models"][block][key]
            elif block is None:  # the inputs and durations
                value = ex[axis][key]
            elif block == "measured":
                value = ex[axis]["measured"][key]
            else:
                value = ex[axis]["models"][block][key]
            if key == "input_deg":  # each fin's, comma-separated
                assert cell.split(",") == [f"{x:g}" for x in value], (axis, cell)
            else:
                check_figure(cell, value, f"{section} {block} {axis} {key}")
        printed.setdefault((section, block), []).append(key)
    first = next(iter(ex.values()))
    assert printed == {
        ("experiment", None): ["input_deg", "duration_s"],
        ("experiment", "measured"): list(first["measured"]),
        **{("experiment", m): list(row) for m, row in first["models"].items()},
        **{("vs_rig_simulator", m): list(row)
           for m, row in next(iter(sim.values()))["models"].items()}}
    n = _check_estimates(text, r"^(pitch) chirp (.+?): (.*)$",
                         lambda _: t["frequency_response"]["estimates"])
    assert n == len(t["frequency_response"]["estimates"]) == 3
    # the progress counted every run: the paper's nine and the chirp's three
    assert _last_progress_line(err).startswith("compare --paper: 100 %  12/12 runs, done")
