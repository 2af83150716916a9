"""The pages of an identification, a linearization, a rig replay and the paper comparison,
as their commands write them: every number in a data-key cell is its file's value (the same
float), and each page holds the numbers it is for. (In a browser: test_html_browser.py.)"""

from __future__ import annotations

import pytest

from finrocket_sim.cli.entry import main
from finrocket_sim.report.html import REPORT
from tests.report.html_pages import assert_cells_show_files, page_cells, short_scenario


@pytest.fixture(scope="module")
def synthetic_log(tmp_path_factory):
    """synth-log's log of a 2 s pitch step on the rig."""
    tmp = tmp_path_factory.mktemp("log")
    log = tmp / "pitch.csv"
    assert main(["synth-log", str(short_scenario(tmp)), "--out", str(log)]) == 0
    return log


def _keys(folder) -> set[str]:
    return {c[0] for c in page_cells(folder / REPORT)}


def test_the_identify_page_shows_the_estimates_and_their_intervals(synthetic_log, tmp_path):
    out = tmp_path / "out" / "identify" / "pitch"
    assert main(["identify", str(synthetic_log), "--params", "fins.lift_slope",
                 "--no-plots", "--out", str(out)]) == 0
    assert_cells_show_files(out, page_cells(out / REPORT), 6)
    keys = _keys(out)
    for field in ("value", "ci95_half_width"):
        assert f"identify.json#/estimates/fins.lift_slope/{field}" in keys, field


def test_the_linearize_page_shows_the_audit(tmp_path):
    out = tmp_path / "out" / "linearize" / "paper-ideal"
    assert main(["linearize", "--out", str(out)]) == 0
    assert_cells_show_files(out, page_cells(out / REPORT), 5)
    assert "summary.json#/max_rel_diff_A" in _keys(out)


def test_the_rig_replay_page_shows_its_comparison(synthetic_log, tmp_path):
    out = tmp_path / "out" / "rig" / "replay" / "pitch"
    assert main(["rig", "replay", str(synthetic_log), "--no-plots", "--out", str(out)]) == 0
    cells = assert_cells_show_files(out, page_cells(out / REPORT), 9)
    assert any(k.startswith("table.json#/") for k, _, _ in cells)


def test_the_paper_comparison_page_shows_the_papers_table(tmp_path):
    out = tmp_path / "out" / "compare" / "paper_table"
    assert main(["compare", "--paper", "--no-plots", "--out", str(out)]) == 0
    cells = assert_cells_show_files(out, page_cells(out / REPORT), 20)
    assert any(k.startswith("paper_table.json#/") for k, _, _ in cells)
