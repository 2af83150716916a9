"""The returns table in docs/env.md is what its script makes today: a cell of a plain
policy and one of a controller recomputed (a stale table fails here)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

DOCS = Path(__file__).resolve().parents[2] / "docs"


def _script():
    spec = importlib.util.spec_from_file_location("make_env_table", DOCS / "make_env_table.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


# the zero policy (the environment alone), and lqr through the controller interface (the
# controllers' cells, stale if a controller or that interface changed): each in
# attitude_hold, the shortest task (500 steps), about 7 s and 10 s on 2 cores
@pytest.mark.slow  # 20 episodes of 500 steps on the randomised rig per cell
@pytest.mark.parametrize("policy", ["zero", "lqr"])
def test_the_docs_returns_table_is_what_its_script_gives(policy):
    make = _script()
    text = (DOCS / "env.md").read_text()
    rows = text.split(make.BEGIN, 1)[1].split(make.END, 1)[0].strip().splitlines()
    header = [c.strip() for c in rows[0].strip("|").split("|")]
    row = next(r for r in rows[2:] if r.startswith("| attitude_hold |"))
    cells = dict(zip(header, (c.strip() for c in row.strip("|").split("|")), strict=True))
    shown, steps = make.cell("attitude_hold", policy, make.EPISODES)
    # the table's episodes, seeds and rounding: the text is the same to the letter
    assert (cells[policy], int(cells["steps"])) == (shown, steps)
