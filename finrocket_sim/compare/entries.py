"""The trajectories of a comparison: run CSVs and rig logs read as labelled entries.

Any set of trajectories can be compared: run CSVs (`Trajectory.write_csv`, e.g.
``out/x/linear.csv``) and rig logs (``finrocket-rig-log``, recognised by their first line
and read with `finrocket_sim.io.riglog.read_rig_log`). One of them is the reference Y,
chosen explicitly (the experiment, when there is one); every other one is a model Ŷ.

A rig log's columns are read as the trajectory columns of the column table
(`finrocket_sim.core.columns.RIG_LOG_READ_AS`): ``phi_deg`` (unwrapped: the IMU wraps it to
+-180 deg), ``theta_deg``, ``psi_deg``, and the IMU body rates ``p, q, r`` as ``phidot,
thetadot, psidot`` (equal to first order in the gimbal angles); ``delta*_cmd_deg`` as
``delta*_deg``, ``delta*_meas_deg`` as ``fin*_deg``.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from finrocket_sim.core.columns import (
    LOG_ATTITUDE,
    LOG_FIN_COMMANDS,
    LOG_FIN_MEASURED,
    LOG_RATES,
    MODEL_PREFIXES,
    RIG_LOG_READ_AS,
    TIME,
    model_column,
)
from finrocket_sim.core.errors import UserError
from finrocket_sim.core.trajectory import Trajectory
from finrocket_sim.io.riglog import FORMAT_NAME, RigLogError, read_rig_log

__all__ = ["CompareError", "Entry", "is_rig_log", "load_entries", "resolve_entries",
           "rig_log_trajectory"]

_RIG_LOG_MAGIC = f"# format: {FORMAT_NAME}"
_ROLL, _PITCH, _ = LOG_ATTITUDE


class CompareError(UserError, ValueError):
    """Trajectories that cannot be compared (no overlap, unknown reference, bad file)."""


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
    def log_name(name: str) -> str:  # the model's copy of a standard column
        return model_column(prefix, name) if prefix else name

    cols = {TIME: np.asarray(data[TIME], dtype=float)}
    for name in LOG_FIN_COMMANDS:  # the command sent, the same for every model
        cols[RIG_LOG_READ_AS[name]] = np.asarray(data[name], dtype=float)
    for name in (*LOG_ATTITUDE, *LOG_RATES):
        if log_name(name) not in data:
            raise CompareError(f"rig log has no column {log_name(name)!r}")
        v = np.asarray(data[log_name(name)], dtype=float)
        if name == _ROLL:
            v = np.unwrap(v, period=360.0)
        cols[RIG_LOG_READ_AS[name]] = v
    if prefix in (None, "nonlinear"):  # the linear model has no servos
        for name in LOG_FIN_MEASURED:
            if log_name(name) in data:
                cols[RIG_LOG_READ_AS[name]] = np.asarray(data[log_name(name)], dtype=float)
    tmeta = {k: meta.get(k) for k in ("rig_id", "air_speed_m_s", "sample_rate_hz",
                                      "software_version", "synthetic") if k in meta}
    tmeta["air_speed_m_s"] = meta.get("air_speed_m_s")
    return Trajectory(backend=label, scenario=str(meta.get("scenario", "")), columns=cols,
                      meta=tmeta)


def _model_prefixes(meta: dict) -> list[str]:
    cols = meta.get("columns", [])
    # a model's pitch angle marks its column set
    return [p for p in MODEL_PREFIXES if model_column(p, _PITCH) in cols]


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
        if data[TIME].size < 2:
            raise CompareError(f"{path}: rig log has {data[TIME].size} data rows; "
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
