"""Figures of scenario runs (Agg backend, PNG). Presentation only: no physics here.

`axis_figure` is the paper's Fig. 7 layout for one axis: the angle and its rate against
time, every backend overlaid (a closed loop adds its reference and the tracking error).
`input_figure` shows the commanded (and, where a backend
has servos, actual) fin deflections.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from finrocket_sim.core.columns import (  # noqa: E402
    FIN_ANGLES,
    FIN_COMMANDS,
    error_column,
    reference_column,
)
from finrocket_sim.core.names import AXES  # noqa: E402
from finrocket_sim.core.trajectory import Trajectory  # noqa: E402
from finrocket_sim.report.figures import save_figure  # noqa: E402

__all__ = ["AXIS_COLUMNS", "axis_figure", "input_figure", "scenario_figures"]

#: per axis: angle column, rate column, angle label, rate label
AXIS_COLUMNS = {"pitch": (*AXES["pitch"], "theta", "pitch rate"),
                "yaw": (*AXES["yaw"], "psi", "yaw rate"),
                "roll": (*AXES["roll"], "phi", "roll rate")}
_STYLE = {"linear": dict(ls="--", lw=1.4), "nonlinear": dict(ls="-", lw=1.2)}


def _no_roundoff_zoom(ax) -> None:
    """Show a signal that is zero to round-off (|y| < 1e-6) on a +-1 scale, not 1e-18."""
    ys = [abs(y) for line in ax.get_lines() for y in line.get_ydata()]
    if ys and max(ys) < 1e-6:
        ax.set_ylim(-1.0, 1.0)


def _save(fig, path: Path) -> Path:
    for ax in fig.axes:
        _no_roundoff_zoom(ax)
    return save_figure(fig, path)


def axis_figure(trajectories: dict[str, Trajectory], axis: str, path: str | Path, *,
                title: str = "") -> Path:
    """Angle [deg] and rate [deg/s] of one axis, every backend overlaid (Fig. 7 style);
    in closed loop also the reference of the tracked signal and, below, its error."""
    angle, rate, sym, rate_name = AXIS_COLUMNS[axis]
    first = next(iter(trajectories.values()))
    tracked = next((c for c in (angle, rate) if reference_column(c) in first), None)
    fig, ax = plt.subplots(3 if tracked else 2, 1, figsize=(8, 8 if tracked else 6),
                           sharex=True)
    for name, tr in trajectories.items():
        style = _STYLE.get(name, dict(ls="-.", lw=1.0))
        ax[0].plot(tr.t, tr[angle], label=name, **style)
        ax[1].plot(tr.t, tr[rate], label=name, **style)
        if tracked and error_column(tracked) in tr:
            ax[2].plot(tr.t, tr[error_column(tracked)], label=name, **style)
    ax[0].set_ylabel(f"{sym} [deg]")
    ax[1].set_ylabel(f"{rate_name} [deg/s]")
    if tracked:
        row = 0 if tracked == angle else 1
        ax[row].plot(first.t, first[reference_column(tracked)], "k:", lw=1.2,
                     label="reference")
        unit = "deg" if tracked == angle else "deg/s"
        label = sym if tracked == angle else rate_name
        ax[2].set_ylabel(f"{label} error [{unit}]\n(reference - value)")
    ax[-1].set_xlabel("t [s]")
    ax[0].set_title(f"{title}: {axis}" if title else axis)
    for a in ax:
        a.grid(True)
        a.legend()
    return _save(fig, path)


def input_figure(trajectories: dict[str, Trajectory], path: str | Path, *,
                 title: str = "") -> Path:
    """Commanded fin deflections (and the actual ones where a backend reports them)."""
    fig, ax = plt.subplots(4, 1, figsize=(8, 7), sharex=True)
    first = next(iter(trajectories.values()))
    for i, (command, actual) in enumerate(zip(FIN_COMMANDS, FIN_ANGLES, strict=True)):
        ax[i].plot(first.t, first[command], "k-", lw=1.0, label="command")
        for name, tr in trajectories.items():
            if actual in tr:
                ax[i].plot(tr.t, tr[actual], "--", lw=1.0, label=f"{name} actual")
        ax[i].set_ylabel(f"fin {i + 1} [deg]")
        ax[i].grid(True)
    ax[0].legend(loc="best", fontsize="small")
    ax[0].set_title(f"{title}: fin deflections" if title else "fin deflections")
    ax[-1].set_xlabel("t [s]")
    return _save(fig, path)


def scenario_figures(trajectories: dict[str, Trajectory], out: str | Path, *,
                     title: str = "") -> list[Path]:
    """Write ``pitch.png``, ``yaw.png``, ``roll.png`` and ``inputs.png`` into `out`."""
    out = Path(out)
    paths = [axis_figure(trajectories, axis, out / f"{axis}.png", title=title)
             for axis in AXIS_COLUMNS]
    paths.append(input_figure(trajectories, out / "inputs.png", title=title))
    return paths
