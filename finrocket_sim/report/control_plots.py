"""Figures of a controller design (Agg backend, PNG): Bode and Nyquist of each loop broken
at the plant input, its margins marked. Presentation only: the numbers come from
`finrocket_sim.control.design.analyse`."""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from finrocket_sim.control.design import (  # noqa: E402
    frequency_grid,
    frequency_response,
    ss_from_dict,
)
from finrocket_sim.control.mixing import CHANNEL_ORDER  # noqa: E402
from finrocket_sim.report.figures import save_figure  # noqa: E402


def _save(fig, path: Path) -> Path:
    return save_figure(fig, path)


def _loop_response(entry: dict):
    sys = ss_from_dict(entry["L"])
    w = frequency_grid(sys.dt, 2000)
    return w, frequency_response(sys, w)[:, 0, 0]


def bode_figure(report: dict, path: Path) -> Path:
    """Bode diagram of L_pitch, L_yaw, L_roll; crossover and phase-margin marked."""
    fig, ax = plt.subplots(2, 3, figsize=(13, 6.5), sharex="col")
    for col, axis in enumerate(CHANNEL_ORDER):
        entry = report["loops"][axis]
        w, resp = _loop_response(entry)
        mag = 20 * np.log10(np.maximum(np.abs(resp), 1e-12))  # an open channel: L = 0
        ph = np.degrees(np.unwrap(np.angle(resp)))
        ax[0, col].semilogx(w, mag)
        ax[0, col].axhline(0, color="k", lw=0.6)
        ax[1, col].semilogx(w, ph)
        for k in range(-3, 2):
            ax[1, col].axhline(-180 + 360 * k, color="k", lw=0.4, ls=":")
        pm, wc, gm, wpc = (entry[k] for k in ("pm_deg", "wc_rad_s", "gm_db", "wpc_rad_s"))
        if wc:
            for a in ax[:, col]:
                a.axvline(wc, color="r", ls="--", lw=0.8)
        if wpc:
            for a in ax[:, col]:
                a.axvline(wpc, color="g", ls="--", lw=0.8)
        title = f"{axis}: PM {pm:.1f} deg @ {wc:.2f} rad/s" if pm is not None else axis
        if gm is not None:
            title += f"\nGM {gm:.1f} dB @ {wpc:.1f} rad/s"
        if entry.get("dm_ms") is not None:
            title += f", DM {entry['dm_ms']:.0f} ms"
        ax[0, col].set_title(title, fontsize=9)
        ax[0, col].set_ylabel("|L| [dB]")
        ax[1, col].set_ylabel("phase of L [deg]")
        ax[1, col].set_xlabel("w [rad/s] (Nyquist at the right edge)")
        for a in ax[:, col]:
            a.grid(True, which="both", lw=0.3)
    c, p = report["controller"], report["plant"]
    fig.suptitle(f"{c['name']} at {c['rate_hz']:g} Hz, delay {c['delay_samples']} sample(s), "
                 f"on the {p['name']} plant: loops broken at the plant input", fontsize=10)
    return _save(fig, path)


def nyquist_figure(report: dict, path: Path, *, radius: float = 3.0) -> Path:
    """Nyquist plot of each broken loop near -1, with the unit circle and the PM point."""
    fig, ax = plt.subplots(1, 3, figsize=(13, 4.6))
    for col, axis in enumerate(CHANNEL_ORDER):
        entry = report["loops"][axis]
        _, resp = _loop_response(entry)
        a = ax[col]
        a.plot(resp.real, resp.imag, lw=1.0, label="w > 0")
        a.plot(resp.real, -resp.imag, lw=0.6, ls="--", label="w < 0")
        t = np.linspace(0, 2 * math.pi, 300)
        a.plot(np.cos(t), np.sin(t), color="0.6", lw=0.6)
        a.plot([-1], [0], "r+", ms=12)
        if entry["pm_deg"] is not None:
            ang = math.radians(180.0 + entry["pm_deg"])
            a.plot([0, math.cos(ang)], [0, math.sin(ang)], "r", lw=0.8,
                   label=f"PM {entry['pm_deg']:.1f} deg")
        if entry["gm_db"] is not None:
            x = -(10 ** (-entry["gm_db"] / 20))
            a.plot([x], [0], "go", ms=5, label=f"GM {entry['gm_db']:.1f} dB")
        a.set_xlim(-radius, radius)
        a.set_ylim(-radius, radius)
        a.set_aspect("equal")
        a.grid(True, lw=0.3)
        a.set_title(f"L_{axis}", fontsize=10)
        a.legend(fontsize=8, loc="lower right")
    return _save(fig, path)


def spin_figure(spin: dict, path: Path) -> Path:
    """The pitch/yaw margins against the roll rate (design.json's "spin"): the 2 x 2 disk
    margin and the delay margins (each loop alone, the others closed; pitch and yaw
    together), per plant, with and without the resolver's lead.
    An unstable loop has no point at its rate."""
    fig, ax = plt.subplots(1, 2, figsize=(12, 4.4))
    styles = {False: "-", True: "--"}
    for k, (name, entries) in enumerate(spin["plants"].items()):
        color = f"C{k}"
        for lead in (False, True):
            rows = sorted((e for e in entries if e["resolver_lead"] == lead),
                          key=lambda e: e["roll_rate_deg_s"])
            if not rows:
                continue
            rate = [e["roll_rate_deg_s"] for e in rows]
            tag = f"{name}, {'with' if lead else 'without'} lead"
            alpha = [np.nan if e["disk"]["alpha"] is None else e["disk"]["alpha"]
                     for e in rows]
            ax[0].plot(rate, alpha, styles[lead], marker="o", color=color, label=tag)
            for axis, marker in (("pitch", "o"), ("yaw", "s")):
                dm = [np.nan if e["loops"][axis]["dm_ms"] is None else e["loops"][axis]["dm_ms"]
                      for e in rows]
                ax[1].plot(rate, dm, styles[lead], marker=marker, color=color, ms=4,
                           label=f"{tag}, {axis} alone")
            both = [np.nan if e["common_delay"]["dm_ms"] is None else e["common_delay"]["dm_ms"]
                    for e in rows]
            ax[1].plot(rate, both, styles[lead], marker="^", color=color, ms=6, lw=2,
                       label=f"{tag}, pitch and yaw together")
    ax[0].set_ylabel("disk margin alpha (pitch/yaw, plant input) [-]")
    ax[1].set_ylabel("delay margin [ms]")
    for a in ax:
        a.set_xlabel("roll rate [deg/s]")
        a.grid(True, lw=0.3)
    ax[0].legend(fontsize=7)
    ax[1].legend(fontsize=6, ncol=2, loc="lower left", framealpha=0.6)
    fig.suptitle("pitch/yaw loops about a steady spin (roll-resolved frame; resolver lag "
                 f"{spin['resolver_lag_s'] * 1e3:g} ms)", fontsize=10)
    return _save(fig, path)
