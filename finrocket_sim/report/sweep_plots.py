"""Figures of a finished sweep: metric histograms, metric against each sampled parameter
with its Spearman rank correlation, and the trajectory envelope (percentile bands)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from scipy.stats import spearmanr  # noqa: E402


def _read_results(path: Path) -> tuple[list[str], np.ndarray]:
    lines = path.read_text().splitlines()
    header = lines[0].split(",")
    rows = [[float(x) if x else np.nan for x in line.split(",")] for line in lines[1:]]
    return header, np.array(rows, dtype=float).reshape(len(rows), len(header))


def sweep_figures(sweep, out: str | Path) -> list[Path]:
    """Write hist.png, scatter.png and (with kept trajectories) envelope.png into out."""
    out = Path(out)
    header, data = _read_results(out / "results.csv")
    div = header.index("diverged")
    params = list(range(1, div))
    metrics = [j for j in range(div + 1, len(header)) if np.any(np.isfinite(data[:, j]))]
    paths = []

    n = len(metrics)
    cols = min(3, max(n, 1))
    rows = (n + cols - 1) // cols or 1
    fig, axs = plt.subplots(rows, cols, figsize=(4 * cols, 3 * rows), squeeze=False)
    for ax, j in zip(axs.flat, metrics, strict=False):
        x = data[:, j][np.isfinite(data[:, j])]
        ax.hist(x, bins=min(40, max(5, x.size // 8)), color="tab:blue", alpha=0.8)
        for q, ls in ((5, ":"), (50, "-"), (95, ":")):
            ax.axvline(np.percentile(x, q), color="k", ls=ls, lw=0.8)
        ax.set_title(header[j], fontsize=9)
    for ax in list(axs.flat)[n:]:
        ax.axis("off")
    fig.suptitle(f"{sweep.name}: {data.shape[0]} runs (lines: 5/50/95 %)")
    fig.tight_layout()
    paths.append(out / "hist.png")
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)

    # each parameter against the first metric that varies, with Spearman's rho
    if metrics and params:
        j = metrics[0]
        cols = min(4, len(params))
        rows = (len(params) + cols - 1) // cols
        fig, axs = plt.subplots(rows, cols, figsize=(3.6 * cols, 3 * rows), squeeze=False)
        for ax, i in zip(axs.flat, params, strict=False):
            ok = np.isfinite(data[:, j])
            rho = spearmanr(data[ok, i], data[ok, j]).statistic if ok.sum() > 2 else np.nan
            ax.plot(data[ok, i], data[ok, j], ".", ms=3, alpha=0.6)
            ax.set_xlabel(header[i], fontsize=8)
            ax.set_title(f"rho = {rho:+.2f}", fontsize=9)
        for ax in list(axs.flat)[len(params):]:
            ax.axis("off")
        fig.suptitle(f"{header[j]} against each sampled parameter (Spearman rank correlation)")
        fig.tight_layout()
        paths.append(out / "scatter.png")
        fig.savefig(paths[-1], dpi=110)
        plt.close(fig)

    traj = out / "trajectories.npy"
    if traj.is_file():
        from finrocket_sim.core.names import STEP_SIGNAL
        from finrocket_sim.runs.sweep import RECORDED

        tr = np.load(traj)
        t = np.arange(tr.shape[1]) * sweep.downsample / _rate(sweep)
        fig, axs = plt.subplots(len(sweep.axes), 1, figsize=(7, 2.8 * len(sweep.axes)),
                                squeeze=False)
        for ax, axis in zip(axs[:, 0], sweep.axes, strict=True):
            k = RECORDED.index(STEP_SIGNAL[axis])
            y = tr[:, :, k]
            for lo, hi, a in ((5, 95, 0.25), (25, 75, 0.45)):
                ax.fill_between(t, np.nanpercentile(y, lo, axis=0),
                                np.nanpercentile(y, hi, axis=0), color="tab:blue", alpha=a,
                                lw=0, label=f"{lo}-{hi} %")
            ax.plot(t, np.nanmedian(y, axis=0), color="tab:blue", lw=1.2, label="median")
            loop = sweep.closed_loop
            if loop is not None and axis == loop.axis:
                r = np.where(t >= loop.start, np.degrees(loop.amplitude), 0.0)
                ax.plot(t, r, color="k", ls="--", lw=0.8, label="reference")
            ax.set_ylabel(STEP_SIGNAL[axis])
            ax.legend(fontsize=8)
        axs[-1, 0].set_xlabel("t [s]")
        fig.suptitle(f"{sweep.name}: envelope of {tr.shape[0]} runs")
        fig.tight_layout()
        paths.append(out / "envelope.png")
        fig.savefig(paths[-1], dpi=110)
        plt.close(fig)
    return paths


def _rate(sweep) -> float:
    return sweep.scenario().sample_rate
