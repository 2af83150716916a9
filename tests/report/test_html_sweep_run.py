"""A sweep's table of runs names, per row, the command that flies that run alone
(``sweep FILE --runs N --only I``), and that command gives run I of the sweep: the same
results row and the same recorded trajectory, bit for bit; its page is a run's."""

from __future__ import annotations

import csv
import json
import re
import shlex
from html import unescape

import numpy as np
import pytest

from finrocket_sim.cli.entry import main
from finrocket_sim.report.html import REPORT
from tests.report.html_pages import REPO, page_cells, plot_specs, value_at

SWEEP = REPO / "sweeps" / "lqr_pitch_robustness.yaml"


@pytest.fixture(scope="module")
def sweep(tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep") / "out" / "sweep" / "lqr"
    assert main(["sweep", str(SWEEP), "--runs", "4", "--no-plots", "--out", str(out)]) == 0
    return out


def test_every_row_names_the_command_of_its_run(sweep):
    text = (sweep / REPORT).read_text()
    runs = text[text.index('id="runs"'):]
    commands = [unescape(c) for c in re.findall(r"<td><code>([^<]+)</code></td>", runs)]
    assert commands == [shlex.join(["finrocket-sim", "sweep", str(SWEEP), "--runs", "4",
                                    "--only", str(i)]) for i in range(4)]


def test_the_command_of_a_row_flies_that_run_bit_for_bit(sweep, tmp_path):
    text = (sweep / REPORT).read_text()
    runs = text[text.index('id="runs"'):]
    command = unescape(re.findall(r"<td><code>([^<]+)</code></td>", runs)[2])
    one = tmp_path / "one"
    assert main([*shlex.split(command)[1:], "--out", str(one)]) == 0
    row = json.loads((one / "summary.json").read_text())["sweep_run"]["results_row"]
    with (sweep / "results.csv").open() as fh:
        table = list(csv.DictReader(fh))
    assert list(row) == list(table[2])
    assert all((None if table[2][k] == "" else float(table[2][k])) == v
               for k, v in row.items())
    kept = np.load(sweep / "trajectories.npy")  # downsampled by 5 in the sweep file
    alone = np.load(one / "trajectory.npy")
    assert kept[2].tobytes() == alone[::5].tobytes()
    # its page: a run's, with the sweep's row of run 2 from summary.json
    cells = [c for c in page_cells(one / REPORT) if "/sweep_run/" in c[0]]
    assert len(cells) == len(row)
    for key, exact, _ in cells:
        value = value_at(one, key)
        assert (exact is None) if value is None else float(exact) == value, key
    man = json.loads((one / "manifest.json").read_text())
    assert man["command"] == "sweep --only" and man["settings"] == {"run": 2, "runs": 4}


def test_the_histograms_are_binned_on_the_python_side(sweep):
    # one histogram per metric, its bars the counts of results.csv's finite values in bins
    # computed here (the browser bins nothing), a target's limit a dashed vertical line
    summary = json.loads((sweep / "summary.json").read_text())
    with (sweep / "results.csv").open() as fh:
        table = list(csv.DictReader(fh))
    specs = plot_specs(sweep / REPORT)
    metrics = [m for m in summary["metrics"] if m in table[0]]
    assert [s["x"]["title"] for s in specs] == metrics
    targets = (summary.get("targets") or {}).get("targets") or {}
    for spec, m in zip(specs, metrics, strict=True):
        (bars,) = spec["series"]
        assert bars["kind"] == "histogram" and bars["name"] == m
        values = np.array([float(r[m]) if r[m] != "" else np.nan for r in table])
        values = values[np.isfinite(values)]
        edges = np.array(bars["edges"])
        assert len(edges) == len(bars["counts"]) + 1 and np.all(np.diff(edges) > 0)
        assert sum(bars["counts"]) == len(values)
        assert edges[0] <= values.min() * (1 + 1e-5) + 1e-12
        assert edges[-1] >= values.max() * (1 - 1e-5) - 1e-12
        if m in targets:
            assert spec["vlines"] == [{"x": targets[m]["limit"], "color": "#a01010",
                                       "dash": "dash"}]
        else:
            assert "vlines" not in spec


@pytest.mark.parametrize("args", [["--only", "4"], ["--only", "-1"], ["--only", "x"],
                                  ["--only", "1", "--resume"]])
def test_a_run_outside_the_sweep_is_one_line_exit_2(tmp_path, capsys, args):
    try:  # the parser's own refusals exit from inside it
        code = main(["sweep", str(SWEEP), "--runs", "4", *args, "--out", str(tmp_path / "o")])
    except SystemExit as exc:
        code = exc.code
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "error" in err[0] and "--only" in err[0], err
    assert not (tmp_path / "o").exists()
