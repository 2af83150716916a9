"""Trajectories: named, unit-labelled sampled channels, and their CSV form.

A column's name carries its unit as a suffix (``theta_deg``, ``phidot_deg_s``, ``t_s``),
the way the CSV header spells it; `Trajectory.units` holds the unit itself and
`Trajectory.si` converts to SI (radians, rad/s). The CSV is plain: one header row, then
one row per sample, every number written with ``%.9g`` (the same run gives the same
bytes). The unit of a column read back from CSV is taken from its suffix. The columns
each backend writes are listed in `finrocket_sim.core.columns`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from finrocket_sim.core.columns import TIME
from finrocket_sim.core.units import UNITS, to_si

__all__ = ["FLOAT_FORMAT", "FrameRecord", "Trajectory", "unit_of"]

FLOAT_FORMAT = "%.9g"

# longest suffix first
_SUFFIXES = (("_deg_s", "deg/s"), ("_rad_s", "rad/s"), ("_m_s", "m/s"), ("_deg", "deg"),
             ("_rad", "rad"), ("_ms", "ms"), ("_s", "s"), ("_m", "m"), ("_pct", "%"))


def unit_of(name: str) -> str:
    """The unit a column name's suffix spells (``phidot_deg_s`` -> ``deg/s``; else ``-``)."""
    for suffix, unit in _SUFFIXES:
        if name.endswith(suffix):
            return unit
    return "-"


@dataclass(frozen=True)
class Trajectory:
    """Sampled outputs of one backend on one scenario.

    columns: ordered name -> (n,) values in the unit of the name's suffix; the first is
    ``t_s`` (sample times [s]). units: name -> unit. notes: what the backend ignored or
    changed (e.g. wind the linear model has no input for). meta: JSON-ready facts about
    the run (backend settings, air speed).
    """

    backend: str
    scenario: str
    columns: dict
    units: dict = field(default_factory=dict)
    notes: tuple = ()
    meta: dict = field(default_factory=dict)

    def __post_init__(self):
        cols = {k: np.asarray(v, dtype=float) for k, v in self.columns.items()}
        if TIME not in cols:
            raise ValueError(f"a trajectory needs a {TIME!r} column")
        cols = {TIME: cols.pop(TIME), **cols}
        n = cols[TIME].shape
        for k, v in cols.items():
            if v.ndim != 1 or v.shape != n:
                raise ValueError(f"column {k!r} has shape {v.shape}, expected {n}")
        units = {k: self.units.get(k, unit_of(k)) for k in cols}
        object.__setattr__(self, "columns", cols)
        object.__setattr__(self, "units", units)
        object.__setattr__(self, "notes", tuple(self.notes))

    # --- access ---------------------------------------------------------------------
    @property
    def t(self) -> np.ndarray:
        """(n,) sample times [s]."""
        return self.columns[TIME]

    @property
    def names(self) -> tuple:
        return tuple(self.columns)

    def __len__(self) -> int:
        return self.t.size

    def __contains__(self, name: str) -> bool:
        return name in self.columns

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.columns[name]
        except KeyError:
            raise KeyError(f"{self.backend} trajectory has no column {name!r}; it has "
                           f"{', '.join(self.columns)}") from None

    def unit(self, name: str) -> str:
        return self.units[name]

    def si(self, name: str) -> np.ndarray:
        """Column `name` in SI units (deg -> rad, deg/s -> rad/s, ms -> s; the factors of
        `finrocket_sim.core.units`); a unit not in that table is taken as SI."""
        unit = self.units[name]
        return self[name] * (to_si(unit) if unit in UNITS else 1.0)

    # --- CSV ------------------------------------------------------------------------
    def write_csv(self, path: str | Path) -> Path:
        """Write the CSV (header row, ``%.9g`` numbers, ``\\n`` line ends)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        data = np.column_stack(list(self.columns.values())) + 0.0  # no "-0"
        with path.open("w", newline="\n") as fh:
            np.savetxt(fh, data, fmt=FLOAT_FORMAT, delimiter=",",
                       header=",".join(self.columns), comments="")
        return path

    @classmethod
    def read_csv(cls, path: str | Path, *, backend: str | None = None,
                 scenario: str = "") -> Trajectory:
        """Read a CSV written by `write_csv` (units from the column suffixes)."""
        path = Path(path)
        with path.open() as fh:
            header = fh.readline().strip().split(",")
        data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
        if data.shape[1] != len(header):
            raise ValueError(f"{path}: {data.shape[1]} columns but {len(header)} names")
        return cls(backend=backend or path.stem, scenario=scenario,
                   columns={h: data[:, k] for k, h in enumerate(header)})


@dataclass(frozen=True)
class FrameRecord:
    """Rig poses recorded for rendering: frame k shows the state after steps[k] physics steps.

    fps [1/s]; times: (m,) t = steps * timestep [s], within half a step of k / fps;
    qpos: (m, nq) generalised positions [rad]; joints: the joint names, one qpos each
    (hinges), in qpos order; config: the rig configuration the poses belong to.
    """

    fps: float
    timestep: float
    frame_index: np.ndarray
    steps: np.ndarray
    times: np.ndarray
    qpos: np.ndarray
    joints: tuple
    config: str

    def __len__(self) -> int:
        return int(self.frame_index.size)
