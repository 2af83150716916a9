"""A closed loop's axis figure draws what it tracks: the reference beside the signal and
the tracking error in a panel of its own; an open-loop figure has neither."""

from __future__ import annotations

import numpy as np

from finrocket_sim.core.trajectory import Trajectory
from finrocket_sim.report import scenario_plots


def _trajectory(closed_loop: bool) -> Trajectory:
    t = np.linspace(0.0, 2.0, 201)
    theta = 10.0 * (1.0 - np.exp(-3.0 * t))
    cols = {"t_s": t, "theta_deg": theta, "thetadot_deg_s": np.gradient(theta, t)}
    if closed_loop:
        cols["ref_theta_deg"] = np.full_like(t, 10.0)
        cols["err_theta_deg"] = 10.0 - theta
    return Trajectory(backend="linear", scenario="s", columns=cols)


def _figure(monkeypatch, traj):
    drawn = {}
    monkeypatch.setattr(scenario_plots, "_save", lambda fig, path: drawn.setdefault("f", fig))
    scenario_plots.axis_figure({"linear": traj}, "pitch", "unused.png")
    return drawn["f"]


def test_a_closed_loop_figure_draws_its_reference_and_error(monkeypatch):
    traj = _trajectory(closed_loop=True)
    fig = _figure(monkeypatch, traj)
    assert len(fig.axes) == 3
    ref = [ln for ln in fig.axes[0].get_lines() if ln.get_label() == "reference"]
    assert len(ref) == 1 and np.array_equal(ref[0].get_ydata(), traj["ref_theta_deg"])
    (err,) = fig.axes[2].get_lines()
    assert np.array_equal(err.get_ydata(), traj["err_theta_deg"])


def test_an_open_loop_figure_has_no_reference(monkeypatch):
    fig = _figure(monkeypatch, _trajectory(closed_loop=False))
    assert len(fig.axes) == 2
    assert all(ln.get_label() != "reference" for a in fig.axes for ln in a.get_lines())
