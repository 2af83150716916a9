"""`regress` from an installed package (no checkout beside it) never rewrites the
baselines installed with it, and says how to keep baselines of one's own."""

from __future__ import annotations

from finrocket_sim.cli import main
from finrocket_sim.runs import regress as R


def test_update_outside_a_checkout_is_refused_before_anything_is_written(monkeypatch,
                                                                          capsys):
    monkeypatch.setattr(R, "in_checkout", lambda: False)
    before = R.default_baselines().read_bytes()
    assert main(["regress", "--update", "--only", "lqr_pitch_step"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "would write into the installed package" in err[0]
    assert "--baselines PATH" in err[0]
    assert R.default_baselines().read_bytes() == before
