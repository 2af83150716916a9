"""Figures of a finished sweep: metric histograms, metric against each sampled parameter
with its Spearman rank correlation, and the trajectory envelope (percentile bands).

Drawn so that they cost less than the simulation they show (docs/performance.md, "The
closed loop inside the engine"): Agg figures without pyplot's state, one artist per
histogram (its outline filled, `Axes.stairs`, the same area as one bar per bin), the
scatter's panels sharing the metric's axis (the same data, so the same limits: its tick
labels drawn once per row), margins fixed in inches instead of `tight_layout` (which lays
every text out once more to measure it), and the rank correlation in numpy (scipy.stats,
where nothing else has imported it, is 1.4 s of CPU to import); each file one figure, at
dpi 110.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

DPI = 110


def _read_results(path: Path) -> tuple[list[str], np.ndarray]:
    lines = path.read_text().splitlines()
    header = lines[0].split(",")
    rows = [[float(x) if x else np.nan for x in line.split(",")] for line in lines[1:]]
    return header, np.array(rows, dtype=float).reshape(len(rows), len(header))


def rank_average(x: np.ndarray) -> np.ndarray:
    """Ranks 1..n of x, ties given their average rank (scipy.stats.rankdata's default)."""
    x = np.asarray(x, dtype=float)
    order = np.argsort(x, kind="mergesort")
    xs = x[order]
    new = np.r_[True, xs[1:] != xs[:-1]]
    first = np.flatnonzero(new)  # where each run of equal values starts (sorted)
    bounds = np.r_[first, x.size]
    avg = 0.5 * (bounds[:-1] + 1 + bounds[1:])  # mean of ranks first+1 .. last
    ranks = np.empty(x.size)
    ranks[order] = avg[np.cumsum(new) - 1]
    return ranks


def spearman(x: np.ndarray, y: np.ndarray) -> float:
    """Spearman's rank correlation of x and y as scipy.stats.spearmanr gives it: Pearson's
    (np.corrcoef, on the same column layout) of their average ranks; NaN where either
    holds a NaN or is constant."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    if np.isnan(x).any() or np.isnan(y).any():
        return float("nan")
    with np.errstate(divide="ignore", invalid="ignore"):
        ranks = np.column_stack([rank_average(x), rank_average(y)])
        return float(np.corrcoef(ranks, rowvar=False)[1, 0])


def _figure(rows: int, cols: int, size: tuple[float, float], *, left=0.6, right=0.2,
            bottom=0.45, top=0.85, wspace=0.55, hspace=0.6, **kw):
    """A figure of size (inches) holding rows x cols panels, its margins and the gaps
    between panels fixed in inches (no layout pass)."""
    w, h = size
    width = (w - left - right - (cols - 1) * wspace) / cols
    height = (h - bottom - top - (rows - 1) * hspace) / rows
    fig = Figure(figsize=size)
    FigureCanvasAgg(fig)
    axs = fig.subplots(rows, cols, squeeze=False, **kw)
    fig.subplots_adjust(left=left / w, right=1 - right / w, bottom=bottom / h, top=1 - top / h,
                        wspace=wspace / width, hspace=hspace / height)
    return fig, axs


def _save(fig: Figure, path: Path) -> Path:
    fig.savefig(path, dpi=DPI)
    return path


def sweep_figures(sweep, out: str | Path) -> list[Path]:
    """Write hist.png, scatter.png and (with kept trajectories) envelope.png into out."""
    out = Path(out)
    header, data = _read_results(out / "results.csv")
    div = header.index("diverged")
    params = list(range(1, div))
    metrics = [j for j in range(div + 1, len(header)) if np.any(np.isfinite(data[:, j]))]
    paths = [_histograms(sweep, out, header, data, metrics)]
    if metrics and params:
        paths.append(_scatter(out, header, data, metrics[0], params))
    traj = out / "trajectories.npy"
    if traj.is_file():
        paths.append(_envelope(sweep, out, np.load(traj)))
    return paths


def _histograms(sweep, out: Path, header, data, metrics) -> Path:
    n = len(metrics)
    cols = min(3, max(n, 1))
    rows = (n + cols - 1) // cols or 1
    fig, axs = _figure(rows, cols, (4 * cols, 3 * rows), wspace=0.5, hspace=0.55)
    for ax, j in zip(axs.flat, metrics, strict=False):
        x = data[:, j][np.isfinite(data[:, j])]
        counts, edges = np.histogram(x, bins=min(40, max(5, x.size // 8)))
        ax.stairs(counts, edges, fill=True, color="tab:blue", alpha=0.8, lw=0)
        for q, ls in ((5, ":"), (50, "-"), (95, ":")):
            ax.axvline(np.percentile(x, q), color="k", ls=ls, lw=0.8)
        ax.set_title(header[j], fontsize=9)
    for ax in list(axs.flat)[n:]:
        ax.axis("off")
    fig.suptitle(f"{sweep.name}: {data.shape[0]} runs (lines: 5/50/95 %)")
    return _save(fig, out / "hist.png")


def _scatter(out: Path, header, data, j: int, params) -> Path:
    """Each parameter against metric j (the first that varies), with Spearman's rho."""
    cols = min(4, len(params))
    rows = (len(params) + cols - 1) // cols
    fig, axs = _figure(rows, cols, (3.6 * cols, 3 * rows), wspace=0.25, hspace=0.8,
                       sharey=True)
    ok = np.isfinite(data[:, j])
    for ax, i in zip(axs.flat, params, strict=False):
        rho = spearman(data[ok, i], data[ok, j]) if ok.sum() > 2 else np.nan
        ax.plot(data[ok, i], data[ok, j], ".", ms=3, alpha=0.6)
        ax.set_xlabel(header[i], fontsize=8)
        ax.set_title(f"rho = {rho:+.2f}", fontsize=9)
    for ax in list(axs.flat)[len(params):]:
        ax.axis("off")
    fig.suptitle(f"{header[j]} against each sampled parameter (Spearman rank correlation)")
    return _save(fig, out / "scatter.png")


def _envelope(sweep, out: Path, tr: np.ndarray) -> Path:
    from finrocket_sim.core.names import STEP_SIGNAL
    from finrocket_sim.runs.sweep import RECORDED

    t = np.arange(tr.shape[1]) * sweep.downsample / _rate(sweep)
    fig, axs = _figure(len(sweep.axes), 1, (7, 2.8 * len(sweep.axes)), left=0.75, top=0.5,
                       hspace=0.45)
    for ax, axis in zip(axs[:, 0], sweep.axes, strict=True):
        y = tr[:, :, RECORDED.index(STEP_SIGNAL[axis])]
        for lo, hi, a in ((5, 95, 0.25), (25, 75, 0.45)):
            band = np.nanpercentile(y, [lo, hi], axis=0)
            ax.fill_between(t, band[0], band[1], color="tab:blue", alpha=a, lw=0,
                            label=f"{lo}-{hi} %")
        ax.plot(t, np.nanmedian(y, axis=0), color="tab:blue", lw=1.2, label="median")
        loop = sweep.closed_loop
        if loop is not None and axis == loop.axis:
            r = np.where(t >= loop.start, np.degrees(loop.amplitude), 0.0)
            ax.plot(t, r, color="k", ls="--", lw=0.8, label="reference")
        ax.set_ylabel(STEP_SIGNAL[axis])
        ax.legend(fontsize=8)
    axs[-1, 0].set_xlabel("t [s]")
    fig.suptitle(f"{sweep.name}: envelope of {tr.shape[0]} runs")
    return _save(fig, out / "envelope.png")


def _rate(sweep) -> float:
    return sweep.scenario().sample_rate
