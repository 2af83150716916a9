"""Models against one reference, on one time grid: the paper's Table 1 and Fig. 7.

Any set of trajectories can be compared: run CSVs (`Trajectory.write_csv`, e.g.
``out/x/linear.csv``) and rig logs (``finrocket-rig-log``, recognised by their first line
and read with `finrocket_sim.io.riglog.read_rig_log`). One of them is the reference Y,
chosen explicitly (the experiment, when there is one); every other one is a model Ŷ.

Time grid. The comparison runs on the reference's own sample times, restricted to the span
every trajectory covers; the others are linearly interpolated onto it
(`metrics.to_common_grid`, no extrapolation). Trajectories whose time ranges do not
overlap are an error (`CompareError`).

Signals. Per axis the table is taken on the angle for pitch (``theta_deg``) and yaw
(``psi_deg``) and on the rate for roll (``phidot_deg_s``), as the paper does (the roll
angle grows without bound). A rig log's columns are mapped onto the trajectory names:
``phi_deg`` (unwrapped: the IMU wraps it to +-180 deg), ``theta_deg``, ``psi_deg``, and the
IMU body rates ``p, q, r`` as ``phidot, thetadot, psidot`` (equal to first order in the
gimbal angles); ``deltaN_cmd_deg`` as ``deltaN_deg``.

Figures per axis and model (`metrics`, paper Sec. V-B): e(t) = Ŷ(t) - Y(t); e_p = max |e|;
e_m = RMS of e over the samples; Y_p, Ŷ_p the signed peaks; Y_s, Ŷ_s the means over the
last 10 % of the common record; fit_low = 100 (1 - e_p/|Y_p|); fit_mean = 100 (1 -
e_m/|Y_s|) (reconstructions of the garbled Eqs. 49-50, see shared/paper/NOTES.md); the
NRMSE fit 100 (1 - ||Y - Ŷ|| / ||Y - mean Y||). A figure that is undefined (a zero
reference peak or steady state, a constant reference) is None.

The paper's experiment is public only as scalars (`finrocket_sim.params.paper.EXPERIMENT`): no
measured time series exists, so `paper_table` sets our models' peaks next to the measured
peaks (a peak-only score, not the paper's e_p) and recomputes the full Table 1 against the
nonlinear `rig` simulator as a stand-in reference.

Also here: the empirical frequency response of a chirp run (`empirical_frequency_response`)
next to the analytic one of the linear model (`linear_frequency_response`).
"""

from __future__ import annotations

import csv
import io
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from finrocket_sim.compare import metrics
from finrocket_sim.core import jsonio
from finrocket_sim.core.errors import UserError
from finrocket_sim.core.names import AXES as AXIS_COLUMNS
from finrocket_sim.core.names import CHANNELS, STEP_SIGNAL
from finrocket_sim.core.trajectory import FLOAT_FORMAT, Trajectory
from finrocket_sim.params import paper

__all__ = [
    "AXES", "TABLE_SIGNAL", "CompareError", "Comparison", "Entry", "FrequencyResponse",
    "channel_input", "commanded_axes", "compare", "empirical_frequency_response",
    "frequency_response_report", "is_rig_log", "linear_frequency_response", "load_entries",
    "paper_runs", "paper_scenario", "paper_table", "paper_table_markdown", "resolve_entries",
    "rig_log_trajectory", "table_csv", "table_markdown", "write_table",
]

AXES = ("pitch", "yaw", "roll")
#: the signal of each axis in the table: the angle for pitch and yaw, the rate for roll
TABLE_SIGNAL = dict(STEP_SIGNAL)
#: below this (in the signal's unit, deg or deg/s) an input or reference counts as still
EXCITED = 1e-6
_RIG_LOG_MAGIC = "# format: finrocket-rig-log"
_RIG_TO_TRAJ = {"phi_deg": "phi_deg", "theta_deg": "theta_deg", "psi_deg": "psi_deg",
                "p_deg_s": "phidot_deg_s", "q_deg_s": "thetadot_deg_s",
                "r_deg_s": "psidot_deg_s"}
_QUANTITIES = (  # key, Markdown label, CSV header
    ("Yhat_p", "model peak Ŷ_p", "Yhat_p"),
    ("Y_p", "reference peak Y_p", "Y_p"),
    ("Yhat_s", "model steady state Ŷ_s", "Yhat_s"),
    ("Y_s", "reference steady state Y_s", "Y_s"),
    ("e_p", "peak error e_p", "e_p"),
    ("e_m", "RMS error e_m", "e_m"),
    ("fit_mean_pct", "fit, mean [%]", "fit_mean_pct"),
    ("fit_low_pct", "fit, low [%]", "fit_low_pct"),
    ("nrmse_fit_pct", "NRMSE fit [%]", "nrmse_fit_pct"),
)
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
    "signals": "pitch: theta_deg, yaw: psi_deg (angles); roll: phidot_deg_s (rate)",
}


class CompareError(UserError, ValueError):
    """Trajectories that cannot be compared (no overlap, unknown reference, bad file)."""


# ---------------------------------------------------------------------------------------
# inputs
# ---------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Entry:
    """One trajectory in a comparison.

    label: its name in tables and plots; kind: ``run-csv``, ``rig-log``, ``rig-log-model``
    (a model column set stored in a rig log) or ``simulation`` (made in memory); source:
    the file (or a description); synthetic: True for simulator output posing as a
    measurement (a rig log with ``synthetic: true``).
    """

    label: str
    traj: Trajectory
    kind: str = "simulation"
    source: str = "<memory>"
    synthetic: bool = False
    notes: tuple = ()
    meta: dict = field(default_factory=dict)


def is_rig_log(path: str | Path) -> bool:
    """True when the file's first line is a ``finrocket-rig-log`` format line."""
    with open(path, "rb") as fh:
        first = fh.readline(200).decode("utf-8", "replace")
    return first.startswith(_RIG_LOG_MAGIC)


def rig_log_trajectory(data: dict, meta: dict, *, prefix: str | None = None,
                       label: str = "rig") -> Trajectory:
    """A rig log's measured columns (or a model's, with prefix) as a `Trajectory`.

    data, meta: as returned by `read_rig_log`. prefix: ``linear``/``nonlinear`` to take
    the model columns ``<prefix>_theta_deg`` ... a `rig drive` log carries. Roll is
    unwrapped (the log wraps angles to +-180 deg); body rates p, q, r become the Euler-rate
    columns (equal to first order in the gimbal angles).
    """
    pre = f"{prefix}_" if prefix else ""
    cols = {"t_s": np.asarray(data["t_s"], dtype=float)}
    for i in range(1, 5):
        cols[f"delta{i}_deg"] = np.asarray(data[f"delta{i}_cmd_deg"], dtype=float)
    for src, dst in _RIG_TO_TRAJ.items():
        name = pre + src
        if name not in data:
            raise CompareError(f"rig log has no column {name!r}")
        v = np.asarray(data[name], dtype=float)
        if src == "phi_deg":
            v = np.unwrap(v, period=360.0)
        cols[dst] = v
    meas = "nonlinear_" if prefix == "nonlinear" else ""
    for i in range(1, 5):
        name = f"{meas}delta{i}_meas_deg"
        if name in data and (prefix in (None, "nonlinear")):
            cols[f"fin{i}_deg"] = np.asarray(data[name], dtype=float)
    tmeta = {k: meta.get(k) for k in ("rig_id", "air_speed_m_s", "sample_rate_hz",
                                      "software_version", "synthetic") if k in meta}
    tmeta["air_speed_m_s"] = meta.get("air_speed_m_s")
    return Trajectory(backend=label, scenario=str(meta.get("scenario", "")), columns=cols,
                      meta=tmeta)


def _model_prefixes(meta: dict) -> list[str]:
    cols = meta.get("columns", [])
    return [p for p in ("linear", "nonlinear") if f"{p}_theta_deg" in cols]


def _summary_meta(path: Path) -> dict:
    """Facts from a `run` folder's summary.json next to a run CSV (or {})."""
    spath = path.parent / "summary.json"
    if not spath.is_file():
        return {}
    try:
        s = json.loads(spath.read_text())
    except (OSError, ValueError):
        return {}
    out = {k: s.get(k) for k in ("scenario", "config", "mean_air_speed_m_s", "preset")}
    b = s.get("backends", {}).get(path.stem, {})
    out["notes"] = list(b.get("notes", []))
    return out


def load_entries(spec: str, *, log_models: bool = False) -> list[Entry]:
    """Read ``PATH`` or ``LABEL=PATH``: a run CSV (one entry) or a rig log.

    A rig log gives its measured columns (label: the file's stem) and, with log_models,
    also the model columns it carries (labels ``<label>:linear``, ``<label>:nonlinear``).
    """
    from finrocket_sim.io.riglog import RigLogError, read_rig_log

    label, sep, rest = spec.partition("=")
    if sep and label and not Path(spec).exists():
        path = Path(rest)
    else:
        label, path = "", Path(spec)
    if not path.is_file():
        raise CompareError(f"{path}: no such trajectory file (a run CSV or a rig log)")
    if is_rig_log(path):
        try:
            data, meta = read_rig_log(path, allow_truncated_tail=True)
        except RigLogError as exc:
            raise CompareError(str(exc)) from None
        if data["t_s"].size < 2:
            raise CompareError(f"{path}: rig log has {data['t_s'].size} data rows; "
                               "a comparison needs at least 2")
        label = label or path.stem
        synthetic = bool(meta.get("synthetic"))
        notes = ["rig log: body rates p, q, r compared as the Euler rates (first order)"]
        out = [Entry(label=label, traj=rig_log_trajectory(data, meta, label=label),
                     kind="rig-log", source=str(path), synthetic=synthetic,
                     notes=tuple(notes), meta={"air_speed_m_s": meta.get("air_speed_m_s"),
                                               "rig_id": meta.get("rig_id")})]
        if log_models:
            for p in _model_prefixes(meta):
                lab = f"{label}:{p}"
                out.append(Entry(label=lab, traj=rig_log_trajectory(data, meta, prefix=p,
                                                                    label=lab),
                                 kind="rig-log-model", source=f"{path} ({p}_* columns)",
                                 notes=("model columns stored in the rig log: angles "
                                        "wrapped, rates clipped at +-5000 deg/s",),
                                 meta={"air_speed_m_s": meta.get("air_speed_m_s")}))
        return out
    try:
        traj = Trajectory.read_csv(path)
    except (ValueError, OSError) as exc:
        raise CompareError(f"{path}: cannot read as a run CSV: {exc}") from None
    if len(traj) < 2:
        raise CompareError(f"{path}: {len(traj)} samples; a comparison needs at least 2")
    if not np.all(np.diff(traj.t) > 0):
        raise CompareError(f"{path}: t_s is not strictly increasing")
    smeta = _summary_meta(path)
    return [Entry(label=label or path.stem, traj=traj, kind="run-csv", source=str(path),
                  notes=tuple(smeta.pop("notes", [])), meta=smeta)]


def _unique_labels(entries: list[Entry]) -> list[Entry]:
    """Make labels unique: clashing ones get their file's folder name in front."""
    out: list[Entry] = []
    counts: dict[str, int] = {}
    for e in entries:
        counts[e.label] = counts.get(e.label, 0) + 1
    seen: set[str] = set()
    for e in entries:
        lab = e.label
        if counts[lab] > 1 and e.source != "<memory>":
            lab = f"{Path(e.source.split(' (')[0]).parent.name}/{lab}"
        base, k = lab, 2
        while lab in seen:
            lab, k = f"{base}#{k}", k + 1
        seen.add(lab)
        out.append(e if lab == e.label else Entry(lab, e.traj, e.kind, e.source, e.synthetic,
                                                   e.notes, e.meta))
    return out


def resolve_entries(specs: list[str], reference: str, *,
                    log_models: bool = False) -> tuple[list[Entry], str]:
    """Load the trajectory files and pick the reference: (entries, reference label).

    reference: a label of one of them (``nonlinear``, a rig log's stem) or a file, which
    is added when it is not among specs.
    """
    entries: list[Entry] = []
    for s in specs:
        entries.extend(load_entries(s, log_models=log_models))
    entries = _unique_labels(entries)
    labels = [e.label for e in entries]
    if reference in labels:
        return entries, reference
    ref_path = Path(reference.partition("=")[2] if "=" in reference and
                    not Path(reference).exists() else reference)
    for e in entries:
        src = Path(e.source)
        if e.kind in ("run-csv", "rig-log") and src.exists() and ref_path.exists() \
                and src.resolve() == ref_path.resolve():
            return entries, e.label
    if ref_path.is_file():
        new = load_entries(reference, log_models=False)[0]
        entries = _unique_labels([new, *entries])
        return entries, entries[0].label
    raise CompareError(f"reference {reference!r} is neither a label of the trajectories "
                       f"({', '.join(labels)}) nor a file")


# ---------------------------------------------------------------------------------------
# inputs per axis
# ---------------------------------------------------------------------------------------
def channel_input(traj: Trajectory, axis: str) -> np.ndarray | None:
    """The paper's channel input u [deg] from the commanded fins (None without them).

    u is the least-squares projection of delta onto the channel's fin pattern (Eq. 45):
    pitch (d1 - d3)/2, yaw (d2 - d4)/2, roll (d1 + d2 + d3 + d4)/4.
    """
    names = [f"delta{i}_deg" for i in range(1, 5)]
    if not all(n in traj for n in names):
        return None
    d = np.column_stack([traj[n] for n in names])
    pattern = CHANNELS[axis][0]
    return d @ pattern / float(pattern @ pattern)


def commanded_axes(traj: Trajectory) -> list[str]:
    """Axes whose channel input is non-zero; without fin columns, axes whose signal moves."""
    out = []
    for axis in AXES:
        u = channel_input(traj, axis)
        if u is None:
            y = traj[TABLE_SIGNAL[axis]] if TABLE_SIGNAL[axis] in traj else None
            if y is not None and np.ptp(y) >= EXCITED:
                out.append(axis)
        elif np.max(np.abs(u)) >= EXCITED:
            out.append(axis)
    return out


# ---------------------------------------------------------------------------------------
# the comparison
# ---------------------------------------------------------------------------------------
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


def _grid(entries: list[Entry], ref: Entry) -> tuple[np.ndarray, list[str]]:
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
    return metrics.to_common_grid(t, traj.t, traj[name], atol_s=1e-9 * max(1.0, t[-1]))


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
    t, grid_notes = _grid(ordered, ref)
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
                signals[e.label][f"u_{axis}_deg"] = metrics.to_common_grid(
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


# ---------------------------------------------------------------------------------------
# table output
# ---------------------------------------------------------------------------------------
def _num(x, pct: bool = False) -> str:
    if x is None:
        return "—"
    if pct:
        return f"{round(x, 1) + 0.0:.1f}"  # no "-0.0"
    return f"{x:.4g}"


def _axis_head(axis: str, a: dict) -> str:
    sym = {"theta_deg": "θ", "psi_deg": "ψ", "phidot_deg_s": "φ̇"}.get(a["signal"], a["signal"])
    kind = "rate" if axis == "roll" else "angle"
    return f"{axis} ({kind} {sym}, {a['unit']})"


def table_markdown(table: dict) -> str:
    """The table as Markdown: one block per model, quantities down, axes across."""
    axes = table["axes"]
    lines = [f"### {table['title']}", ""]
    ref = table["reference"]
    lines.append(f"Reference Y: `{ref['label']}` ({ref['kind']}, {ref['source']})"
                 + (" — **synthetic**: simulator output, not a measurement"
                    if ref["synthetic"] else "") + ".")
    g = table["grid"]
    lines.append(f"Grid: the reference's {g['n_samples']} samples over "
                 f"[{g['t_start_s']:.6g}, {g['t_end_s']:.6g}] s.")
    lines.append("")
    for m in table["models"]:
        lab = m["label"]
        lines.append(f"**Model Ŷ: `{lab}`** ({m['kind']}, {m['source']})")
        lines.append("")
        lines.append("| quantity | " + " | ".join(_axis_head(a, axes[a]) for a in axes) + " |")
        lines.append("| --- |" + " ---: |" * len(axes))
        for key, text, _ in _QUANTITIES:
            pct = key.endswith("_pct")
            lines.append(f"| {text} | "
                         + " | ".join(_num(axes[a]["models"][lab][key], pct) for a in axes)
                         + " |")
        lines.append("")
    notes = list(table.get("notes", []))
    for a in axes.values():
        notes.extend(a.get("notes", []))
    if notes:
        lines.append("Notes:")
        lines.extend(f"- {n}" for n in notes)
        lines.append("")
    lines.append("e = Ŷ − Y; e_p = max|e|; e_m = RMS(e); fit_low = 100(1 − e_p/|Y_p|); "
                 "fit_mean = 100(1 − e_m/|Y_s|); NRMSE fit = 100(1 − ‖Y − Ŷ‖/‖Y − mean Y‖).")
    return "\n".join(lines) + "\n"


def table_csv(table: dict) -> str:
    """The table as CSV: one row per model and axis, full precision."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["model", "reference", "axis", "signal", "unit",
                *[q[2] for q in _QUANTITIES], "synthetic"])
    for m in table["models"]:
        for axis, a in table["axes"].items():
            row = a["models"][m["label"]]
            w.writerow([m["label"], table["reference"]["label"], axis, a["signal"], a["unit"],
                        *["" if row[q[0]] is None else FLOAT_FORMAT % row[q[0]]
                          for q in _QUANTITIES],
                        "true" if table["synthetic"] else "false"])
    return buf.getvalue()


def write_table(table: dict, out: str | Path, *, stem: str = "table") -> list[Path]:
    """Write ``<stem>.md``, ``<stem>.csv`` and ``<stem>.json`` into out."""
    return _write_md_csv_json(table, out, stem, table_markdown, table_csv)


def _write_md_csv_json(table: dict, out, stem: str, markdown, csv_text) -> list[Path]:
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / f"{stem}.md", out / f"{stem}.csv", out / f"{stem}.json"]
    paths[0].write_text(markdown(table))
    paths[1].write_text(csv_text(table))
    jsonio.write_json(paths[2], table)
    return paths


# ---------------------------------------------------------------------------------------
# the paper's experiment as a reference
# ---------------------------------------------------------------------------------------
_PAPER_DURATION_S = {"pitch": paper.PITCH_SETTLING_S, "yaw": paper.PITCH_SETTLING_S,
                     "roll": 30.0}
PAPER_MODELS = ("linear", "nonlinear-ideal", "nonlinear-rig")


def paper_scenario(axis: str, *, preset: str = "paper", config: str = "rig"):
    """The paper's experiment on one axis (Eq. 47 fin inputs, held from t = 0).

    Pitch and yaw are held 13 s (Sec. V-A), roll runs 30 s (the paper's roll figures are
    over 0-30 s); 100 Hz samples, still air at the preset's speed.
    """
    from finrocket_sim.runs.scenario import scenario_from_dict

    inputs = [{"fin": i + 1, "signal": "step", "amplitude": {"value": a, "unit": "deg"}}
              for i, a in enumerate(paper.EXPERIMENT_INPUTS_DEG[axis]) if a != 0.0]
    raw = {"name": f"paper_{axis}_experiment",
           "description": f"Eq. (47) {axis} input {paper.EXPERIMENT_INPUTS_DEG[axis]} deg",
           "preset": preset, "config": config,
           "duration": {"value": _PAPER_DURATION_S[axis], "unit": "s"},
           "sample_rate": {"value": 100, "unit": "Hz"}, "seed": 0, "inputs": inputs}
    return scenario_from_dict(raw, source=f"<paper {axis} experiment>")


def paper_runs(preset: str = "paper") -> dict[str, dict[str, Trajectory]]:
    """axis -> {linear, nonlinear-ideal, nonlinear-rig} trajectories of the Eq. 47 inputs."""
    from finrocket_sim.runs.runner import run_scenario

    out = {}
    for axis in AXES:
        rig = paper_scenario(axis, preset=preset, config="rig")
        ideal = paper_scenario(axis, preset=preset, config="ideal")
        out[axis] = {"linear": run_scenario(rig, "linear"),
                     "nonlinear-ideal": run_scenario(ideal, "nonlinear"),
                     "nonlinear-rig": run_scenario(rig, "nonlinear")}
    return out


def peak_score(yhat_p: float, y_p: float) -> float:
    """Peak-only score 100 (1 - ||Ŷ_p| - |Y_p|| / |Y_p|) [%] (unsigned: the paper's peaks
    are magnitudes). NOT the paper's fit_low, whose e_p is max_t |e(t)|."""
    return 100.0 * (1.0 - abs(abs(yhat_p) - abs(y_p)) / abs(y_p))


def paper_table(runs: dict[str, dict[str, Trajectory]], *, preset: str = "paper") -> dict:
    """Our models next to the paper's measured numbers, and Table 1 against the rig model.

    ``experiment``: per axis the published Y_p, e_p, e_m, fit_mean, fit_low (the paper's
    model against its rig) and, per model of ours, Ŷ_p, Ŷ_s and the peak-only score.
    ``vs_rig_simulator``: the full Table 1 of ``linear`` and ``nonlinear-ideal`` against
    ``nonlinear-rig`` (the simulated rig standing in for the experiment).
    """
    exp_axes = {}
    sim_axes = {}
    for axis in AXES:
        name = TABLE_SIGNAL[axis]
        measured = paper.EXPERIMENT[axis]
        models = {}
        for label, tr in runs[axis].items():
            yp = metrics.peak_value(tr[name])
            models[label] = {"Yhat_p": yp, "Yhat_s": metrics.steady_state(tr.t, tr[name]),
                             "peak_score_pct": peak_score(yp, measured["y_p"])}
        exp_axes[axis] = {
            "signal": name, "unit": measured["unit"],
            "input_deg": list(paper.EXPERIMENT_INPUTS_DEG[axis]),
            "duration_s": float(runs[axis]["linear"].t[-1]),
            "measured": {"Y_p": measured["y_p"], "e_p": measured["e_p"],
                         "e_m": measured["e_m"], "fit_mean_pct": measured["fit_mean"],
                         "fit_low_pct": measured["fit_low"]},
            "models": models}
        entries = [Entry(label=lab, traj=tr, source=f"<paper {axis} experiment, {lab}>")
                   for lab, tr in runs[axis].items()]
        comp = compare(entries, "nonlinear-rig", axes=[axis])
        sim_axes[axis] = comp.table["axes"][axis]
    note_series = ("No experimental time series of the paper is public: only the scalars "
                   "above (Sec. V-B; Table 1 itself is missing from the text). Nothing here "
                   "is a measured signal.")
    note_score = ("peak_score = 100 (1 - ||Ŷ_p| - |Y_p|| / |Y_p|) is a PEAK-ONLY comparison "
                  "of magnitudes; it is not the paper's e_p or fit_low, which take the "
                  "maximum over time of |e(t)| and need the measured series.")
    return {
        "title": "The paper's experiment (Sec. V-B) against our models",
        "preset": preset,
        "synthetic": False,
        "experiment_time_series_public": False,
        "experiment": {"axes": exp_axes,
                       "average_fit_pct": paper.AVERAGE_FIT_PCT,
                       "average_fit_without_roll_pct": paper.AVERAGE_FIT_WITHOUT_ROLL_PCT,
                       "roll_half_turn_s": paper.ROLL_HALF_TURN_S,
                       "roll_peak_error_0_to_0_6_s_deg": paper.ROLL_PEAK_ERROR_0_TO_0_6_S_DEG},
        "vs_rig_simulator": {
            "title": "Table 1 recomputed with the nonlinear rig simulator as the reference "
                     "(a stand-in for the experiment, not the experiment)",
            "reference": "nonlinear-rig", "axes": sim_axes},
        "notes": [note_series, note_score,
                  "Signs: the paper quotes unsigned peaks; ours keep their sign (a +8 deg "
                  "pitch command gives a negative pitch angle: the DC gain is -0.91).",
                  "Models: linear = the paper's analytic model at the preset's air speed; "
                  "nonlinear-ideal = MuJoCo rig under the linear model's assumptions; "
                  "nonlinear-rig = MuJoCo rig with friction, servo lag/slew, stall, gimbal "
                  "rings and stops."],
        "definitions": DEFINITIONS,
    }


def paper_table_markdown(t: dict) -> str:
    """The paper table as Markdown (experiment numbers, then Table 1 vs the rig model)."""
    ex = t["experiment"]["axes"]
    axes = list(ex)
    head = " | ".join(f"{a} ({'rate' if a == 'roll' else 'angle'}, {ex[a]['unit']})"
                      for a in axes)
    lines = [f"### {t['title']} (preset `{t['preset']}`)", "",
             "**No experimental time series of the paper is public.** The measured column is "
             "the paper's scalars; our models ran the paper's Eq. (47) inputs "
             "(pitch [8 0 −8 0], yaw [0 8 0 −8], roll [−20 −20 −20 −20] deg; "
             "13 s, 13 s, 30 s).", "",
             f"| quantity | {head} |", "| --- |" + " ---: |" * len(axes)]

    def row(text, vals):
        lines.append(f"| {text} | " + " | ".join(vals) + " |")

    row("input U [deg]", [" ".join(f"{x:g}" for x in ex[a]["input_deg"]) for a in axes])
    for key, text in (("Y_p", "measured peak Y_p (paper)"),
                      ("e_p", "paper model: peak error e_p"),
                      ("e_m", "paper model: RMS error e_m"),
                      ("fit_mean_pct", "paper model: fit, mean [%]"),
                      ("fit_low_pct", "paper model: fit, low [%]")):
        row(text, [_num(ex[a]["measured"][key], key.endswith("_pct")) for a in axes])
    for m in PAPER_MODELS:
        row(f"`{m}`: peak Ŷ_p", [_num(ex[a]["models"][m]["Yhat_p"]) for a in axes])
        row(f"`{m}`: steady state Ŷ_s", [_num(ex[a]["models"][m]["Yhat_s"]) for a in axes])
        row(f"`{m}`: peak-only score [%]",
            [_num(ex[a]["models"][m]["peak_score_pct"], True) for a in axes])
    lines += ["", "Peak-only score = 100 (1 − ||Ŷ_p| − |Y_p|| / |Y_p|): a comparison of peak "
              "magnitudes only, **not** the paper's e_p / fit_low (those take max_t |e(t)| "
              "and need the measured series). The paper quotes unsigned peaks; ours keep "
              "their sign.", ""]
    sim = t["vs_rig_simulator"]
    lines += [f"### {sim['title']}", "",
              "| model | quantity | " + " | ".join(
                  f"{a} ({'rate' if a == 'roll' else 'angle'}, {sim['axes'][a]['unit']})"
                  for a in sim["axes"]) + " |",
              "| --- | --- |" + " ---: |" * len(sim["axes"])]
    sim_models = [m for m in PAPER_MODELS if m != sim["reference"]]
    for m in sim_models:
        for key, text, _ in _QUANTITIES:
            pct = key.endswith("_pct")
            lines.append(f"| `{m}` | {text} | " + " | ".join(
                _num(sim["axes"][a]["models"][m][key], pct) for a in sim["axes"]) + " |")
    lines += ["", "e = Ŷ − Y with Y = `nonlinear-rig`; e_p = max|e|; e_m = RMS(e); "
              "fit_low = 100(1 − e_p/|Y_p|); fit_mean = 100(1 − e_m/|Y_s|); "
              "NRMSE fit = 100(1 − ‖Y − Ŷ‖/‖Y − mean Y‖)."]
    return "\n".join(lines) + "\n"


def paper_table_csv(t: dict) -> str:
    """Long CSV: source (paper / model), axis, quantity, value."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["table", "model", "axis", "quantity", "value", "unit"])
    for axis, a in t["experiment"]["axes"].items():
        for k, v in a["measured"].items():
            unit = "%" if k.endswith("_pct") else a["unit"]
            w.writerow(["experiment", "paper", axis, k, "" if v is None else FLOAT_FORMAT % v,
                        unit])
        for m, row in a["models"].items():
            for k, v in row.items():
                unit = "%" if k.endswith("_pct") else a["unit"]
                w.writerow(["experiment", m, axis, k, FLOAT_FORMAT % v, unit])
    for axis, a in t["vs_rig_simulator"]["axes"].items():
        for m, row in a["models"].items():
            for k, v in row.items():
                unit = "%" if k.endswith("_pct") else a["unit"]
                w.writerow(["vs_rig_simulator", m, axis, k,
                            "" if v is None else FLOAT_FORMAT % v, unit])
    return buf.getvalue()


def write_paper_table(t: dict, out: str | Path, *, stem: str = "paper_table") -> list[Path]:
    """Write ``<stem>.md``, ``.csv`` and ``.json`` into out."""
    return _write_md_csv_json(t, out, stem, paper_table_markdown, paper_table_csv)


def paper_comparison(runs: dict[str, dict[str, Trajectory]], axis: str) -> Comparison:
    """Fig. 7 data of one paper axis: the models against the nonlinear rig simulator."""
    entries = [Entry(label=lab, traj=tr, source=f"<paper {axis} experiment, {lab}>")
               for lab, tr in runs[axis].items()]
    return compare(entries, "nonlinear-rig", axes=[axis],
                   title=f"paper {axis} input (Eq. 47): models against the nonlinear rig "
                         "simulator (no measured series is public)")


# ---------------------------------------------------------------------------------------
# frequency response from a chirp run
# ---------------------------------------------------------------------------------------
@dataclass(frozen=True)
class FrequencyResponse:
    """A frequency response of one axis.

    w: (k,) [rad/s]; mag_db: (k,) 20 log10 |H| [dB]; phase_deg: (k,) [deg], unwrapped;
    H in [output unit per deg of channel input]; level: (k,) |U(w)| / max |U| (how well
    the input excites each frequency; 1 for an analytic response); end_activity: largest
    |y - y(0)| over the last 5 % of the record relative to the largest over the record
    (the estimate assumes the response has died out: above ~0.05 its truncation leaves a
    ripple; 0 for an analytic response).
    """

    label: str
    axis: str
    output: str
    w: np.ndarray
    mag_db: np.ndarray
    phase_deg: np.ndarray
    level: np.ndarray
    end_activity: float = 0.0


def empirical_frequency_response(traj: Trajectory, axis: str = "pitch", *,
                                 output: str = "angle", min_level: float = 0.05,
                                 label: str | None = None) -> FrequencyResponse:
    """Frequency response from one record whose input starts and ends at rest (a chirp).

    The ratio of the discrete Fourier transforms of the output and of the channel input
    over the whole record (empirical transfer function estimate, rectangular window):
    exact for a response that starts from rest and has died out by the record's end, as
    a chirp run's does; Welch averaging (`metrics.frequency_response_estimate`) smears the
    lightly damped pitch resonance (zeta ~ 0.1) at the segment lengths a 60 s chirp
    allows. The fin command is held over each sample (zero-order hold), i.e. delayed by
    half a sample on average: the phase is corrected by + w dt / 2. Only frequencies where
    |U| >= min_level max |U| are kept (where the chirp excites). A non-uniform record (a rig
    log) is first interpolated onto a uniform grid at its median spacing.

    Raises:
        CompareError: no fin commands, an input that does not return to its initial value
            (a step), or no frequency excited.
    """
    u = channel_input(traj, axis)
    if u is None:
        raise CompareError(f"{label or traj.backend}: no fin command columns, no input")
    col = AXIS_COLUMNS[axis][0 if output == "angle" else 1]
    y = traj[col]
    t = traj.t
    dt = float(np.median(np.diff(t)))
    if np.max(np.abs(np.diff(t) - dt)) > 1e-6 * dt:
        tu = np.arange(t[0], t[-1] + 0.5 * dt, dt)
        tu = tu[tu <= t[-1]]
        u, y, t = np.interp(tu, t, u), np.interp(tu, t, y), tu
    span = float(np.ptp(u))
    if span < EXCITED:
        raise CompareError(f"{label or traj.backend}: the {axis} input is constant (a step "
                           "from t = 0?); the frequency response needs a chirp run")
    if abs(u[-1] - u[0]) > 0.01 * span or abs(u[0]) > 0.01 * span:
        raise CompareError(f"{label or traj.backend}: the {axis} input does not start and "
                           "end at rest (a step?); the frequency response needs a chirp-like "
                           "input whose response has died out by the end of the record")
    uf = np.fft.rfft(u)
    yf = np.fft.rfft(y - y[0])
    w = 2 * np.pi * np.fft.rfftfreq(u.size, d=dt)
    level = np.abs(uf) / np.max(np.abs(uf[1:]))
    keep = (level >= min_level) & (w > 0)
    if not np.any(keep):
        raise CompareError(f"{label or traj.backend}: no frequency is excited")
    h = yf[keep] / uf[keep] * np.exp(1j * w[keep] * dt / 2)
    dev = np.abs(y - y[0])
    tail = dev[int(0.95 * dev.size):]
    end = float(np.max(tail) / np.max(dev)) if np.max(dev) > 0 else 0.0
    return FrequencyResponse(label=label or traj.backend, axis=axis, output=col, w=w[keep],
                             mag_db=20 * np.log10(np.abs(h)),
                             phase_deg=np.degrees(np.unwrap(np.angle(h))),
                             level=level[keep], end_activity=end)


def linear_frequency_response(params, axis: str, w: np.ndarray, *, speed: float | None = None,
                              output: str = "angle") -> FrequencyResponse:
    """The analytic linear model's channel response at w [rad/s] (per deg of input)."""
    import control

    from finrocket_sim.linear.model import linear_model

    model = linear_model(params, speed=speed)
    g = model.channel(axis, output=output)
    h = np.asarray(control.frequency_response(g, np.asarray(w, dtype=float)).complex).ravel()
    ph = np.degrees(np.unwrap(np.angle(h)))
    ph -= 360.0 * math.ceil(ph[0] / 360.0)  # first value in (-360, 0]
    col = AXIS_COLUMNS[axis][0 if output == "angle" else 1]
    return FrequencyResponse(label=f"linear model (analytic, {model.speed:.4g} m/s)",
                             axis=axis, output=col, w=np.asarray(w, dtype=float),
                             mag_db=20 * np.log10(np.abs(h)), phase_deg=ph,
                             level=np.ones_like(w, dtype=float))


def _align_phase(est: FrequencyResponse, ref: FrequencyResponse) -> FrequencyResponse:
    """Shift an estimate's phase by whole turns to sit on the analytic curve."""
    ref_ph = np.interp(est.w, ref.w, ref.phase_deg)
    k = round(float(np.median(ref_ph - est.phase_deg)) / 360.0)
    return FrequencyResponse(est.label, est.axis, est.output, est.w, est.mag_db,
                             est.phase_deg + 360.0 * k, est.level, est.end_activity)


def frequency_response_report(trajs: dict[str, Trajectory], params, *, axis: str = "pitch",
                              speed: float | None = None, min_level: float = 0.05
                              ) -> tuple[FrequencyResponse, list[FrequencyResponse], dict]:
    """Estimates of every trajectory against the analytic linear response.

    Returns (analytic on a dense grid, estimates, JSON-ready summary with the largest
    magnitude and phase deviation from the analytic curve and the estimated resonance).
    """
    ests = [empirical_frequency_response(tr, axis, min_level=min_level, label=lab)
            for lab, tr in trajs.items()]
    lo = min(float(e.w[0]) for e in ests)
    hi = max(float(e.w[-1]) for e in ests)
    w = np.logspace(math.log10(lo / 2), math.log10(hi * 2), 400)
    ana = linear_frequency_response(params, axis, w, speed=speed)
    ests = [_align_phase(e, ana) for e in ests]
    summary = {"axis": axis, "analytic": ana.label, "input": "channel input u [deg]",
               "output": ana.output, "min_level": min_level,
               "method": "DFT ratio over the whole record (ETFE), ZOH half-sample delay "
                         "corrected, frequencies with |U| >= min_level max|U|",
               "estimates": {}}
    for e in ests:
        ref = linear_frequency_response(params, axis, e.w, speed=speed)
        dm = e.mag_db - ref.mag_db
        dp = e.phase_deg - np.interp(e.w, ana.w, ana.phase_deg)
        i = int(np.argmax(e.mag_db))
        summary["estimates"][e.label] = {
            "w_min_rad_s": float(e.w[0]), "w_max_rad_s": float(e.w[-1]), "n": int(e.w.size),
            "max_abs_mag_diff_db": float(np.max(np.abs(dm))),
            "max_abs_phase_diff_deg": float(np.max(np.abs(dp))),
            "peak_w_rad_s": float(e.w[i]), "peak_mag_db": float(e.mag_db[i]),
            "end_activity": e.end_activity,
            "warning": (None if e.end_activity < 0.05 else
                        "the response has not died out at the end of the record: the "
                        "estimate carries a truncation ripple; extend the record")}
    j = int(np.argmax(ana.mag_db))
    summary["analytic_peak"] = {"w_rad_s": float(ana.w[j]), "mag_db": float(ana.mag_db[j])}
    return ana, ests, summary
