"""Matplotlib figures (Agg backend, PNG files). Presentation only: no physics here."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from finrocket_sim.linear import analysis  # noqa: E402
from finrocket_sim.linear.model import LinearModel  # noqa: E402
from finrocket_sim.report.figures import save_figure  # noqa: E402


def _save(fig, path: Path) -> Path:
    return save_figure(fig, path)


def step_figure(model: LinearModel, path: Path, *, t_end: float = 20.0) -> Path:
    """The paper's Fig. 3: unit-step responses of pitch/yaw (angle, rate) and roll."""
    fig, ax = plt.subplots(2, 2, figsize=(10, 7))
    for axis, style in (("pitch", "-"), ("yaw", "--")):
        t, y = analysis.step_response(model, axis, t_end=t_end)
        ax[0, 0].plot(t, y, style, label=axis)
        t, y = analysis.step_response(model, axis, t_end=t_end, output="rate")
        ax[0, 1].plot(t, y, style, label=axis)
    t, y = analysis.step_response(model, "roll", t_end=t_end)
    ax[1, 0].plot(t, y, label="roll")
    t, y = analysis.step_response(model, "roll", t_end=t_end, output="rate")
    ax[1, 1].plot(t, y, label="roll")
    titles = [["(a) pitch and yaw [rad per rad]", "(b) pitch and yaw rate [rad/s per rad]"],
              ["(c) roll [rad per rad]", "(d) roll rate [rad/s per rad]"]]
    for i in range(2):
        for j in range(2):
            ax[i, j].set_title(titles[i][j])
            ax[i, j].set_xlabel("t [s]")
            ax[i, j].grid(True)
            ax[i, j].legend()
    return _save(fig, path)


def bode_figure(model: LinearModel, path: Path) -> Path:
    """The paper's Fig. 4: Bode diagrams of the inverted channels, margins marked."""
    fig, ax = plt.subplots(2, 2, figsize=(10, 7), sharex="col")
    for col, axis in enumerate(("pitch", "roll")):
        g = model.channel(axis)
        w, mag, ph = analysis.bode_data(g, np.logspace(-2, 2, 1000), invert=True)
        mg = analysis.margins(g)
        ax[0, col].semilogx(w, mag)
        ax[0, col].axhline(0, color="k", lw=0.6)
        ax[1, col].semilogx(w, ph)
        ax[1, col].axhline(-180, color="k", lw=0.6)
        if mg.wc_rad_s:
            ax[1, col].axvline(mg.wc_rad_s, color="r", ls=":", lw=0.8)
            ax[0, col].axvline(mg.wc_rad_s, color="r", ls=":", lw=0.8)
        label = "pitch and yaw" if axis == "pitch" else "roll"
        ax[0, col].set_title(f"({'ab'[col]}) {label}: -G(s), PM {mg.pm_deg:.2f} deg at "
                             f"{mg.wc_rad_s:.2f} rad/s")
        ax[0, col].set_ylabel("magnitude [dB]")
        ax[1, col].set_ylabel("phase [deg]")
        ax[1, col].set_xlabel("frequency [rad/s]")
        for a in ax[:, col]:
            a.grid(True, which="both")
    return _save(fig, path)


def nyquist_figure(model: LinearModel, path: Path) -> Path:
    """The paper's Fig. 5: Nyquist plots of the inverted channels."""
    fig, ax = plt.subplots(1, 2, figsize=(10, 4.5))
    for col, axis in enumerate(("pitch", "roll")):
        w = np.logspace(-1.2 if axis == "roll" else -2, 2, 2000)
        _, re, im = analysis.nyquist_data(model.channel(axis), w, invert=True)
        ax[col].plot(re, im, label="w > 0")
        ax[col].plot(re, -im, "--", label="w < 0")
        ax[col].plot([-1], [0], "r+", ms=12, label="-1")
        ax[col].set_title(f"({'ab'[col]}) {'pitch and yaw' if axis == 'pitch' else 'roll'}")
        ax[col].set_xlabel("Re")
        ax[col].set_ylabel("Im")
        ax[col].grid(True)
        ax[col].legend()
    ax[1].set_xlim(-10, 2)
    ax[1].set_ylim(-15, 15)
    return _save(fig, path)
