"""Bode overlay of the finite-difference and analytic channels (presentation only)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from finrocket_sim.linear.analysis import bode_data  # noqa: E402
from finrocket_sim.linear.model import LinearModel  # noqa: E402
from finrocket_sim.nonlinear.linearize import FDLinearization  # noqa: E402


def bode_overlay(report: dict, path: Path) -> Path:
    """Inverted pitch, yaw and roll channels: FD (solid) over analytic (dashed)."""
    an = LinearModel(A=np.array(report["A_analytic"]), B=np.array(report["B_analytic"]),
                     speed=float("nan"))
    fd = FDLinearization(A=np.array(report["A_fd_full"]), B=np.array(report["B_fd_full"]),
                         state_names=tuple(report["state_names"] + report["extra_states"]),
                         config=report["config"], input_meaning=report["input_meaning"],
                         rdot_columns=np.zeros((12, 3)))
    w = np.logspace(-2, 2, 600)
    fig, ax = plt.subplots(2, 3, figsize=(13, 6.5), sharex=True)
    for col, axis in enumerate(("pitch", "yaw", "roll")):
        fd_label = f"finite difference ({report['config']})"
        for sys, style, label in ((fd.channel(axis), "-", fd_label),
                                  (an.channel(axis), "--", "analytic (paper)")):
            _, mag, ph = bode_data(sys, w, invert=True)
            ax[0, col].semilogx(w, mag, style, label=label)
            ax[1, col].semilogx(w, ph, style, label=label)
        ax[0, col].set_title(f"{axis}: -G(s)")
        ax[0, col].axhline(0, color="k", lw=0.5)
        ax[1, col].axhline(-180, color="k", lw=0.5)
        ax[1, col].set_xlabel("frequency [rad/s]")
        for a in ax[:, col]:
            a.grid(True, which="both")
    ax[0, 0].set_ylabel("magnitude [dB]")
    ax[1, 0].set_ylabel("phase [deg]")
    ax[0, 0].legend()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
