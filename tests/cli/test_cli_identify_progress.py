"""``identify LOG`` reports its fit's evaluations as it goes, through the one reporter
(cli/progress.py), also when piped."""

from __future__ import annotations

import re

import pytest

from finrocket_sim.cli import main
from tests.cli.test_cli_progress import _first_progress_line
from tests.ident.logs import synthetic_log


def _synth(folder, seconds: float, rate_hz: float):
    """synth-log's log of a pitch doublet (+-8 deg from 0.5 s, 1 s a side)."""
    return synthetic_log(folder / "doublet.csv", seconds=seconds, rate_hz=rate_hz,
                         start_s=0.5, signal="doublet", width_s=1.0, seed=1)


def test_the_fit_reports_its_evaluations_from_start_to_done(tmp_path, capsys, monkeypatch):
    # every report passed to the reporter: the fit announces the most evaluations it
    # takes, counts them up, and says when it is done
    from finrocket_sim.cli import identify as identify_cli

    log = _synth(tmp_path, 2.0, 100.0)
    calls = []
    real = identify_cli._fit_progress

    def recording(keys, logs):
        report = real(keys, logs)
        return lambda done, most: (calls.append((done, most)), report(done, most))

    monkeypatch.setattr(identify_cli, "_fit_progress", recording)
    capsys.readouterr()
    assert main(["identify", str(log), "--params", "fins.lift_slope", "--out",
                 str(tmp_path / "o"), "--no-plots"]) == 0
    err = capsys.readouterr().err
    (most,) = {m for _, m in calls}
    done = [d for d, _ in calls]
    assert done[0] == 0 and done[-1] == most and done == sorted(done) and len(done) > 2
    assert most == 42  # the start, at most 40 of the optimiser's, the starts' batch
    assert re.search(rf"^identify: fitting fins.lift_slope to 201 rows of 1 log\(s\): at most "
                     rf"{most} evaluations of the model", err, re.M), err


@pytest.mark.slow  # makes a 20 s log at 1 kHz, then runs until the fit's first line
def test_identify_piped_shows_its_fit_within_10_s(tmp_path):
    # the fit of a 20 s log at 1 kHz takes about 10 s of CPU: a real count, not a start
    log = _synth(tmp_path, 20.0, 1000.0)
    line, seconds = _first_progress_line(
        ("identify", log, "--params", "fins.lift_slope", "--out", tmp_path / "o",
         "--no-plots"))
    assert line is not None and seconds < 10.0, (line, seconds)
    assert re.match(r"^identify: +\d+ %  [1-9]\d*/42 evaluations, about .* left", line), line
