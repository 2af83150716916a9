"""Figures of an identification (Agg backend, PNG). Presentation only.

- `overlay_figure`: one log's six outputs (attitude, body rates), the log in black, the
  model before (initial parameters) and after the fit overlaid, with the per-axis fits.
- `correlation_figure`: the estimates' correlation matrix.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from finrocket_sim.report.figures import save_figure  # noqa: E402

__all__ = ["correlation_figure", "overlay_figure"]

DPI = 100
_LABELS = ("φ [deg]", "θ [deg]", "ψ [deg]", "p [deg/s]", "q [deg/s]", "r [deg/s]")


def _save(fig, path: str | Path) -> Path:
    return save_figure(fig, path, dpi=DPI)


def _fits(fits: dict) -> str:
    return ", ".join(f"{a} {v:.1f} %" for a, v in fits.items() if v is not None) or "—"


def overlay_figure(log_fit, path: str | Path, *, title: str = "") -> Path:
    """The log and the model before and after the fit (a `finrocket_sim.ident.LogFit`)."""
    log = log_fit.log
    t = log.t
    fig, ax = plt.subplots(3, 2, figsize=(11, 7.5), sharex=True)
    for c in range(6):
        a = ax[c % 3, c // 3]
        a.plot(t, np.degrees(log.outputs[:, c]), "k-", lw=1.0, label="log"
               + (" (SYNTHETIC)" if log.synthetic else ""))
        a.plot(t, np.degrees(log_fit.before[:, c]), "--", color="C3", lw=1.0, label="before")
        a.plot(t, np.degrees(log_fit.after[:, c]), "-", color="C0", lw=1.0, alpha=0.8,
               label="after")
        a.set_ylabel(_LABELS[c])
        a.grid(True, alpha=0.5)
    ax[0, 0].legend(fontsize="x-small", loc="best")
    ax[2, 0].set_xlabel("t [s]")
    ax[2, 1].set_xlabel("t [s]")
    head = title or f"identification: {log.name}"
    fig.suptitle(f"{head}\nNRMSE fit before: {_fits(log_fit.fit_before)}; after: "
                 f"{_fits(log_fit.fit_after)}", fontsize=9)
    return _save(fig, path)


def correlation_figure(keys, corr: np.ndarray, path: str | Path) -> Path:
    """The correlation matrix of the estimates, |corr| > 0.95 marked."""
    n = len(keys)
    fig, ax = plt.subplots(figsize=(1.2 + 0.9 * n, 1.0 + 0.8 * n))
    im = ax.imshow(corr, vmin=-1, vmax=1, cmap="coolwarm")
    ax.set_xticks(range(n), keys, rotation=45, ha="right", fontsize=8)
    ax.set_yticks(range(n), keys, fontsize=8)
    for i in range(n):
        for j in range(n):
            mark = "!" if i != j and abs(corr[i, j]) > 0.95 else ""
            ax.text(j, i, f"{corr[i, j]:+.2f}{mark}", ha="center", va="center", fontsize=8)
    fig.colorbar(im, ax=ax, shrink=0.8)
    ax.set_title("correlation of the estimates (! : |corr| > 0.95)", fontsize=9)
    return _save(fig, path)
