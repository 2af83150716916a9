"""The pages of a regression check and of the linear analysis: the numbers of their
summary.json in data-key cells (the same floats), the drifted metrics first with their
baselines. (The same pages in a browser: test_html_browser.py.)"""

from __future__ import annotations

import json
import re
import shutil

import pytest

from finrocket_sim.cli.entry import main
from finrocket_sim.report.html import REPORT
from finrocket_sim.runs import regress as R
from tests.report.html_pages import assert_cells_show_files, page_cells, plot_specs

CASE = "pitch_step_30deg"  # one ideal 13 s case, about a second
DRIFTED = f"{CASE}/nonlinear/pitch/steady_state"


def make_check(folder, drift: bool = True):
    """A regress check of CASE against a copy of the shipped baselines, one metric moved
    by 1 % (exit 1) or none (exit 0): its output folder."""
    base = folder / "baselines"
    base.mkdir()
    doc = json.loads(R.default_baselines().read_text())
    if drift:
        doc["metrics"][DRIFTED] *= 1.01
    (base / "regress.json").write_text(json.dumps(doc))
    out = folder / "out" / "regress" / "drift"
    assert main(["regress", "--baselines", str(base), "--only", CASE, "--out",
                 str(out)]) == (1 if drift else 0)
    return out


@pytest.fixture(scope="module")
def check(tmp_path_factory):
    return make_check(tmp_path_factory.mktemp("check"))


def _same_numbers(folder, least):
    return assert_cells_show_files(folder, page_cells(folder / REPORT), least)


def test_the_check_page_lists_the_drifted_metric_first_with_its_baseline(check):
    text = (check / REPORT).read_text()
    summary = json.loads((check / "summary.json").read_text())
    assert "1 of 18 metrics drifted from regress.json" in text
    cells = _same_numbers(check, 3 * len(summary["metrics"]))
    key = "summary.json#/metrics/" + DRIFTED.replace("/", "~1")
    # the drifted section's table: the moved metric alone, its baseline the file's
    drifted = text[text.index('id="drifted"'):text.index('id="cases"')]
    assert re.findall(r"<tr class=\"bad\"><td>([^<]+)</td>", drifted) == [DRIFTED]
    assert summary["metrics"][DRIFTED]["baseline"] == pytest.approx(
        json.loads(R.default_baselines().read_text())["metrics"][DRIFTED] * 1.01, rel=1e-15)
    assert [c for c in cells if c[0] == key + "/baseline"]
    # every metric compared, the drifted one first
    table = text[text.index('id="metrics"'):text.index('id="inputs"')]
    names = re.findall(r"<tr(?: class=\"bad\")?><td>([^<]+)</td>", table)
    assert names[0] == DRIFTED and sorted(names) == sorted(summary["metrics"])


def test_a_passing_check_says_so(tmp_path):
    out = make_check(tmp_path, drift=False)
    text = (out / REPORT).read_text()
    assert "18 metrics of 1 case within tolerance of regress.json" in text
    assert "None: every metric is within its tolerance" in text
    _same_numbers(out, 3 * 18)


def test_the_analyze_page_shows_its_summary(tmp_path):
    out = tmp_path / "analyze"
    assert main(["analyze", "--preset", "paper", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    cells = _same_numbers(out, 40)
    keys = {c[0] for c in cells}
    for axis in ("pitch", "yaw", "roll"):
        for m in ("pm_deg", "wc_rad_s", "gm_db", "dm_ms"):
            assert f"summary.json#/margins/{axis}/{m}" in keys
            assert f"summary.json#/paper_margins/{axis}/{m}" in keys
    assert "summary.json#/roll_rate_at_10deg_deg_s" in keys
    assert "summary.json#/A/4/1" in keys
    text = (out / REPORT).read_text()
    pm = summary["margins"]["pitch"]["pm_deg"]
    assert f"phase margins pitch {pm:.3g}" in text


def test_a_copy_of_the_check_elsewhere_rebuilds(check, tmp_path):
    # `finrocket-sim report` on a tree holding the check: its page and the index row
    tree = tmp_path / "out"
    shutil.copytree(check.parent.parent, tree)
    assert main(["report", str(tree)]) == 0
    index = (tree / "index.html").read_text()
    assert "regress/drift/report.html" in index and "1 of 18 metrics drifted" in index


@pytest.mark.slow  # design --spin on the analytic plant (tests/conftest.py): about 10 s idle
def test_the_design_page_shows_the_spin_section(spin_design):
    out, _ = spin_design
    design = json.loads((out / "design.json").read_text())
    cells = _same_numbers(out, 30)
    entries = design["spin"]["plants"]["analytic"]
    assert len(entries) == 6  # three rates, without and with the lead
    keys = {c[0] for c in cells}
    for i, e in enumerate(entries):
        at = f"design.json#/spin/plants/analytic/{i}"
        assert {f"{at}/roll_rate_deg_s", f"{at}/disk/alpha", f"{at}/common_delay/dm_ms",
                f"{at}/loops/pitch/pm_deg"} <= keys
        assert e["roll_rate_deg_s"] in (0.0, 720.0, 1200.0)
    text = (out / REPORT).read_text()
    assert text.count("over the roll rate") == 2  # the trend: disk margin, delay margin
    # the plots: the poles on the z-plane at equal aspect (x markers, the unit circle), the
    # two trends as lines with markers, dotted without the lead
    poles, *trends = plot_specs(out / REPORT)
    assert poles["equal"] is True and poles["series"][0]["name"] == "unit circle"
    assert [s["kind"] for s in poles["series"]] == ["line", "markers"]
    assert poles["series"][1]["marker"] == "x"
    assert len(poles["series"][1]["x"]) == len(design["plants"]["analytic"]
                                                 ["closed_loop_poles"])
    assert len(trends) == 2
    for spec in trends:
        assert [(s["dash"], s["markers"]) for s in spec["series"]] == [("dot", True),
                                                                       ("solid", True)]
