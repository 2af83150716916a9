"""Models against one reference on one time grid: the paper's Table 1 figures per axis.

Time grid. The comparison runs on the reference's own sample times, restricted to the span
every trajectory covers; the others are linearly interpolated onto it
(`resample.to_common_grid`, no extrapolation). Trajectories whose time ranges do not
overlap are an error (`CompareError`).

Figures per axis and model (`metrics`, paper Sec. V-B): e(t) = Ŷ(t) - Y(t); e_p = max |e|;
e_m = RMS of e over the samples; Y_p, Ŷ_p the signed peaks; Y_s, Ŷ_s the means over the
last 10 % of the common record; fit_low = 100 (1 - e_p/|Y_p|); fit_mean = 100 (1 -
e_m/|Y_s|) (reconstructions of the garbled Eqs. 49-50, see `metrics`); the
NRMSE fit 100 (1 - ||Y - Ŷ|| / ||Y - mean Y||). A figure that is undefined (a zero
reference peak or steady state, a constant reference) is None. The signal of each axis is
`axes.TABLE_SIGNAL`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from finrocket_sim.compare import metrics
from finrocket_sim.compare.axes import AXES, EXCITED, TABLE_SIGNAL, channel_input, commanded_axes
from finrocket_sim.compare.entries import CompareError, Entry
from finrocket_sim.compare.resample import to_common_grid
from finrocket_sim.core.names import AXES as AXIS_COLUMNS
from finrocket_sim.core.trajectory import Trajectory

__all__ = ["DEFINITIONS", "Comparison", "axis_figures", "common_grid", "compare"]

DEFINITIONS = {
    "e": "e(t) = Yhat(t) - Y(t) on the reference's sample times (model interpolated)",
    "e_p": "max_t |e(t)|",
    "e_m": "sqrt(mean(e^2)) over the samples",
    "Y_p": "signed sample of largest magnitude of the reference (Yhat_p: of the model)",
    "Y_s": "mean of the reference over the last 10 % of the common record (Yhat_s: model)",
    "fit_low_pct": "100 (1 - e_p/|Y_p|) (reconstruction of the paper's Eq. 49)",
    "fit_mean_pct": "100 (1 - e_m/|Y_s|) (plausible reconstruction of Eq. 50, unverifiable)",
    "nrmse_fit_pct": "100 (1 - ||Y - Yhat|| / ||Y - mean(Y)||), MATLAB compare's fit, "
                     "no initial-condition estimation",
    "signals": f"pitch: {TABLE_SIGNAL['pitch']}, yaw: {TABLE_SIGNAL['yaw']} (angles); "
               f"roll: {TABLE_SIGNAL['roll']} (rate)",
}


@dataclass(frozen=True)
class Comparison:
    """A finished comparison.

    t: (n,) the common grid [s] (reference samples); reference: its label; entries: label
    -> Entry, reference first; signals: label -> column -> (n,) values on t (angle and rate
    of every compared axis); table: the JSON-ready Table 1 (see `compare`).
    """

    t: np.ndarray
    reference: str
    entries: dict
    signals: dict
    table: dict


def _opt(fn, *args):
    try:
        v = float(fn(*args))
    except ValueError:
        return None
    return v if math.isfinite(v) else None


def axis_figures(t: np.ndarray, y_ref: np.ndarray, y_model: np.ndarray) -> dict:
    """Table-1 figures of one model against the reference on one grid (see module doc)."""
    e = metrics.error(y_model, y_ref)
    e_p = metrics.peak_error(e)
    e_m = metrics.rms_error(e)
    y_p = metrics.peak_value(y_ref)
    y_s = metrics.steady_state(t, y_ref)
    still = np.ptp(y_ref) < EXCITED
    return {
        "Yhat_p": metrics.peak_value(y_model), "Y_p": y_p,
        "Yhat_s": metrics.steady_state(t, y_model), "Y_s": y_s,
        "e_p": e_p, "e_m": e_m,
        "fit_mean_pct": None if abs(y_s) < EXCITED else _opt(metrics.fit_mean, e_m, y_s),
        "fit_low_pct": None if abs(y_p) < EXCITED else _opt(metrics.fit_low, e_p, y_p),
        "nrmse_fit_pct": None if still else _opt(metrics.nrmse_fit, y_ref, y_model),
    }


def common_grid(entries: list[Entry], ref: Entry) -> tuple[np.ndarray, list[str]]:
    """The reference's samples inside the span every entry covers, and a note if cut.

    Raises:
        CompareError: fewer than two reference samples in the common span.
    """
    t_ref = ref.traj.t
    lo = max(float(e.traj.t[0]) for e in entries)
    hi = min(float(e.traj.t[-1]) for e in entries)
    tol = 1e-9 * max(1.0, abs(hi))
    keep = (t_ref >= lo - tol) & (t_ref <= hi + tol)
    if hi <= lo or np.count_nonzero(keep) < 2:
        spans = "; ".join(f"{e.label} [{e.traj.t[0]:.6g}, {e.traj.t[-1]:.6g}] s"
                          for e in entries)
        raise CompareError("the time ranges do not overlap on two or more reference samples "
                           f"({spans}); compare records of the same run, or shift t_s")
    notes = []
    t = t_ref[keep]
    if t.size < t_ref.size:
        frac = (t[-1] - t[0]) / (t_ref[-1] - t_ref[0])
        notes.append(f"compared over the overlap [{t[0]:.6g}, {t[-1]:.6g}] s only "
                     f"({100 * frac:.1f} % of the reference record)")
    return t, notes


def _on_grid(t: np.ndarray, traj: Trajectory, name: str) -> np.ndarray:
    if traj.t.shape == t.shape and np.array_equal(traj.t, t):
        return traj[name]
    return to_common_grid(t, traj.t, traj[name], atol_s=1e-9 * max(1.0, t[-1]))


def compare(entries: list[Entry], reference: str, *, axes: list[str] | None = None,
            title: str = "") -> Comparison:
    """Compare every entry with the reference on the reference's grid.

    axes: the axes to tabulate; default the axes the reference's fin commands excite
    (`commanded_axes`). Returns a `Comparison`; its ``table`` holds per axis the signal,
    unit, Y_p, Y_s and per model the figures of `axis_figures`, plus the reference, the
    grid, whether any trajectory is synthetic, notes and definitions.
    """
    by_label = {e.label: e for e in entries}
    if len(by_label) != len(entries):
        raise CompareError("trajectory labels must be unique: "
                           f"{', '.join(e.label for e in entries)}")
    if reference not in by_label:
        raise CompareError(f"reference {reference!r} is not among {', '.join(by_label)}")
    if len(entries) < 2:
        raise CompareError("a comparison needs the reference and at least one model")
    ref = by_label[reference]
    ordered = [ref] + [e for e in entries if e.label != reference]
    axes = list(axes) if axes else commanded_axes(ref.traj)
    bad = [a for a in axes if a not in AXES]
    if bad:
        raise CompareError(f"unknown axis {bad[0]!r}; choose from {', '.join(AXES)}")
    notes: list[str] = []
    if not axes:
        axes = ["pitch", "yaw", "roll"]
        notes.append("the reference commands no axis: every axis is tabulated")
    t, grid_notes = common_grid(ordered, ref)
    notes.extend(grid_notes)

    signals: dict[str, dict[str, np.ndarray]] = {e.label: {} for e in ordered}
    for e in ordered:
        for axis in axes:
            for name in AXIS_COLUMNS[axis]:
                if name not in e.traj:
                    raise CompareError(f"{e.label} ({e.source}) has no column {name!r}")
                if e.traj.unit(name) != ref.traj.unit(name):
                    raise CompareError(f"{e.label}: {name} is in {e.traj.unit(name)}, the "
                                       f"reference's in {ref.traj.unit(name)}")
                signals[e.label][name] = _on_grid(t, e.traj, name)
        u = [channel_input(e.traj, a) for a in axes]
        if all(x is not None for x in u):
            for axis, x in zip(axes, u, strict=True):
                signals[e.label][f"u_{axis}_deg"] = to_common_grid(
                    t, e.traj.t, x, atol_s=1e-9 * max(1.0, t[-1]))

    table_axes = {}
    for axis in axes:
        name = TABLE_SIGNAL[axis]
        y_ref = signals[reference][name]
        rows = {e.label: axis_figures(t, y_ref, signals[e.label][name])
                for e in ordered[1:]}
        ax_notes = []
        if np.ptp(y_ref) < EXCITED:
            ax_notes.append(f"the reference's {name} is constant (below {EXCITED:g}): the "
                            "fits are undefined")
        table_axes[axis] = {"signal": name, "unit": ref.traj.unit(name),
                            "Y_p": metrics.peak_value(y_ref),
                            "Y_s": metrics.steady_state(t, y_ref),
                            "models": rows, "notes": ax_notes}
    for e in ordered:
        notes.extend(f"{e.label}: {n}" for n in e.notes)
    synthetic = [e.label for e in ordered if e.synthetic]
    if not title:
        title = f"Table 1: models against {reference!r}"
    if synthetic:
        title += (f" [SYNTHETIC: {', '.join(synthetic)} = simulator output, "
                  "not a measurement]")
    table = {
        "title": title,
        "synthetic": bool(synthetic),
        "synthetic_trajectories": synthetic,
        "reference": _entry_json(ref),
        "models": [_entry_json(e) for e in ordered[1:]],
        "grid": {"from": reference, "t_start_s": float(t[0]), "t_end_s": float(t[-1]),
                 "n_samples": int(t.size)},
        "axes": table_axes,
        "notes": notes,
        "definitions": DEFINITIONS,
    }
    return Comparison(t=t, reference=reference, entries={e.label: e for e in ordered},
                      signals=signals, table=table)


def _entry_json(e: Entry) -> dict:
    return {"label": e.label, "kind": e.kind, "source": e.source, "synthetic": e.synthetic,
            "t_start_s": float(e.traj.t[0]), "t_end_s": float(e.traj.t[-1]),
            "n_samples": len(e.traj), **{k: v for k, v in e.meta.items() if v is not None}}
