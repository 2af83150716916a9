"""`regress` from an installed package (no checkout beside it) says where baselines come
from instead of suggesting --update into site-packages."""

from __future__ import annotations

from finrocket_sim.cli import main
from finrocket_sim.runs import regress as R


def test_regress_outside_a_checkout_asks_for_baselines(tmp_path, monkeypatch, capsys):
    site = tmp_path / "site-packages"  # what the package's parent is once installed
    site.mkdir()
    monkeypatch.setattr(R, "default_root", lambda: site)
    assert not R.in_checkout()
    assert main(["regress", "--only", "lqr_pitch_step"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "installed package" in err[0] and "--baselines PATH" in err[0]
    assert "--update` to create" not in err[0]
    assert main(["regress", "--update"]) == 2
    err = capsys.readouterr().err
    assert "would write into the installed package" in err
    assert list(site.iterdir()) == []  # nothing written there
