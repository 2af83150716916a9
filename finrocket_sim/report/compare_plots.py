"""Figures of comparisons (Agg backend, PNG, about 100 dpi). Presentation only.

- `fig7_figure`: the paper's Fig. 7 layout for one axis: angle, angle error, rate, rate
  error against time, the reference in black and every model overlaid.
- `bode_overlay_figure`: empirical frequency responses (chirp runs) over the analytic
  Bode diagram of the linear model.
- `envelope_figure`: the linear-validity envelope (NRMSE fit over amplitude x air speed).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from finrocket_sim.core.names import AXES as AXIS_COLUMNS  # noqa: E402
from finrocket_sim.report.figures import save_figure  # noqa: E402

__all__ = ["bode_overlay_figure", "envelope_figure", "fig7_figure"]

DPI = 100
_SYM = {"pitch": ("θ", "θ̇"), "yaw": ("ψ", "ψ̇"), "roll": ("φ", "φ̇")}


def _save(fig, path: str | Path) -> Path:
    return save_figure(fig, path, dpi=DPI)


def _title(comparison) -> str:
    t = comparison.table["title"]
    return t if len(t) < 110 else t[:107] + "..."


def fig7_figure(comparison, axis: str, path: str | Path) -> Path:
    """Angle, angle error, rate, rate error of one axis (Fig. 7), reference in black.

    comparison: a `finrocket_sim.compare.align.Comparison` that holds the axis.
    """
    angle, rate = AXIS_COLUMNS[axis]
    s_ang, s_rate = _SYM[axis]
    t = comparison.t
    ref = comparison.reference
    sig = comparison.signals
    fig, ax = plt.subplots(4, 1, figsize=(8, 8.5), sharex=True)
    ref_lab = ref + (" (SYNTHETIC)" if comparison.entries[ref].synthetic else "")
    ax[0].plot(t, sig[ref][angle], "k-", lw=1.6, label=f"{ref_lab} (reference)")
    ax[2].plot(t, sig[ref][rate], "k-", lw=1.6, label=f"{ref_lab} (reference)")
    for k, (label, e) in enumerate(comparison.entries.items()):
        if label == ref:
            continue
        c = f"C{k % 10}"
        lab = label + (" (SYNTHETIC)" if e.synthetic else "")
        ax[0].plot(t, sig[label][angle], "--", color=c, lw=1.2, label=lab)
        ax[1].plot(t, sig[label][angle] - sig[ref][angle], "-", color=c, lw=1.0, label=lab)
        ax[2].plot(t, sig[label][rate], "--", color=c, lw=1.2, label=lab)
        ax[3].plot(t, sig[label][rate] - sig[ref][rate], "-", color=c, lw=1.0, label=lab)
    ax[0].set_ylabel(f"{s_ang} [deg]")
    ax[1].set_ylabel(f"e({s_ang}) = Ŷ − Y [deg]")
    ax[2].set_ylabel(f"{s_rate} [deg/s]")
    ax[3].set_ylabel(f"e({s_rate}) [deg/s]")
    ax[3].set_xlabel("t [s]")
    ax[0].set_title(f"{_title(comparison)}\n{axis}", fontsize=9)
    for a in ax:
        a.grid(True, alpha=0.5)
        a.legend(fontsize="x-small", loc="best")
    return _save(fig, path)


def bode_overlay_figure(analytic, estimates, path: str | Path, *, title: str = "") -> Path:
    """Magnitude and phase: the analytic linear curve, each estimate as markers.

    analytic: a `FrequencyResponse` on a dense grid; estimates: `FrequencyResponse`s.
    """
    fig, ax = plt.subplots(2, 1, figsize=(8, 6.5), sharex=True)
    ax[0].semilogx(analytic.w, analytic.mag_db, "k-", lw=1.8, label=analytic.label)
    ax[1].semilogx(analytic.w, analytic.phase_deg, "k-", lw=1.8, label=analytic.label)
    marks = ("o", "s", "^", "v", "D")
    for k, e in enumerate(estimates):
        step = max(1, e.w.size // 120)
        sl = slice(None, None, step)
        kw = dict(ls="none", marker=marks[k % len(marks)], ms=3.5, mfc="none",
                  color=f"C{k % 10}", label=f"{e.label} (chirp estimate)")
        ax[0].semilogx(e.w[sl], e.mag_db[sl], **kw)
        ax[1].semilogx(e.w[sl], e.phase_deg[sl], **kw)
    sym = {"theta_deg": "θ", "psi_deg": "ψ", "phi_deg": "φ"}.get(analytic.output,
                                                                 analytic.output)
    ax[0].set_ylabel(f"|{sym} / u| [dB]  (u: channel input)")
    ax[1].set_ylabel("phase [deg]")
    ax[1].set_xlabel("ω [rad/s]")
    ax[0].set_title(title or f"{analytic.axis}: frequency response", fontsize=9)
    for a in ax:
        a.grid(True, which="both", alpha=0.4)
        a.legend(fontsize="x-small")
    return _save(fig, path)


def envelope_figure(env: dict, path: str | Path) -> Path:
    """NRMSE fit [%] of linear vs nonlinear over step amplitude x air speed.

    One panel per (channel, configuration); the 90 % contour in white; cells where
    friction holds roll still are hatched and marked 'stuck'. env: `envelope.run_envelope`.
    """
    amps = env["amplitudes_deg"]
    speeds = env["speeds_m_s"]
    configs = env["configs"]
    channels = env["channels"]
    thr = env["threshold_pct"]
    fig, axes = plt.subplots(len(channels), len(configs), layout="constrained",
                             figsize=(4.8 * len(configs) + 1.0, 3.6 * len(channels)),
                             squeeze=False)
    cmap = plt.get_cmap("viridis").with_extremes(bad="0.85")
    im = None
    for i, ch in enumerate(channels):
        for j, cfg in enumerate(configs):
            ax = axes[i][j]
            res = env["results"][cfg][ch]
            fit = np.array([[np.nan if v is None else v for v in row] for row in res["fit_pct"]])
            stuck = np.array(res["stuck"], dtype=bool)
            shown = np.clip(fit, 50.0, 100.0)
            im = ax.imshow(np.ma.masked_invalid(shown), origin="lower", aspect="auto",
                           cmap=cmap, vmin=50.0, vmax=100.0)
            for si in range(len(speeds)):
                for ai in range(len(amps)):
                    if stuck[si, ai]:
                        ax.text(ai, si, "stuck", ha="center", va="center", fontsize=6,
                                color="0.2")
                    elif np.isfinite(fit[si, ai]):
                        col = "w" if fit[si, ai] < 80 else "k"
                        ax.text(ai, si, f"{fit[si, ai]:.0f}", ha="center", va="center",
                                fontsize=6, color=col)
            if len(amps) > 1 and len(speeds) > 1 and np.any(np.isfinite(fit)):
                # undefined cells (stuck roll) are masked: no contour runs through them
                ax.contour(np.arange(len(amps)), np.arange(len(speeds)),
                           np.ma.masked_invalid(fit), levels=[thr], colors="red",
                           linewidths=1.5)
            ax.set_xticks(range(len(amps)), [f"{a:g}" for a in amps], fontsize=7)
            ax.set_yticks(range(len(speeds)), [f"{v:g}" for v in speeds], fontsize=7)
            ax.set_xlabel("step amplitude [deg]", fontsize=8)
            ax.set_ylabel("air speed [m/s]", fontsize=8)
            sig = "pitch angle θ" if ch == "pitch" else "roll rate φ̇"
            ax.set_title(f"{cfg}: {sig}", fontsize=9)
    fig.suptitle(f"NRMSE fit of the linear model against the nonlinear one [%] "
                 f"(red: {thr:g} % contour; grey 'stuck': friction holds roll still, "
                 f"fit undefined)\n{env['duration_s']:g} s steps, linear model rebuilt at "
                 "each air speed", fontsize=9)
    if im is not None:
        fig.colorbar(im, ax=axes, shrink=0.8, label="fit [%] (colour clipped at 50)")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path
