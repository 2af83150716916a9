"""Replay a rig log: its commands into the linear and nonlinear models, compared with it.

The log's commanded fins are fed to both models on the log's own time base: each command
is held from its row's time to the next row's (zero-order hold), and uneven sample times
are handled because the models advance to every row's time in whole physics steps
(`model_bank.ModelBank`, the same code the live `drive` loop runs, so a replay of a drive log
reproduces its model columns bit for bit). The log is the reference of the comparison.
"""

from __future__ import annotations

from pathlib import Path

from finrocket_sim.compare.entries import Entry, rig_log_trajectory
from finrocket_sim.io.riglog import read_rig_log
from finrocket_sim.params import ParamError, load_preset
from finrocket_sim.rig.model_bank import replay_inputs, replay_models


def replay(log_path: str | Path, *, preset: str | None = None, config: str | None = None,
           seed: int | None = None) -> tuple[list[Entry], str, list[str]]:
    """Replay a rig log; returns (entries, reference label, notes) ready for `compare`.

    preset, config, seed: the models' preset, nonlinear configuration and IMU-noise seed;
    by default those the log's metadata records (a `drive` log does), else ``paper``,
    ``rig`` and 0. The models run at the log's air speed.
    """
    path = Path(log_path)
    data, meta = read_rig_log(path, allow_truncated_tail=True)
    notes = []
    preset = preset or meta.get("preset") or "paper"
    try:
        params = load_preset(preset)
    except ParamError as exc:
        raise ParamError(f"{path}: the log's preset: {exc}") from None
    config = config or meta.get("nonlinear_config")
    if config in (None, "", "none"):
        config = "rig"
        notes.append("the log names no nonlinear configuration: replayed on 'rig'")
    seed = int(meta.get("model_seed", 0)) if seed is None else seed
    air = meta.get("model_air_speed_m_s") or meta.get("air_speed_m_s")
    t, fins = replay_inputs(data)
    cols = replay_models(t, fins, params, linear=True, nonlinear_config=config, seed=seed,
                         air_speed_m_s=float(air) if air else None)
    replayed = {**data, **cols}  # the replay's model columns replace any logged ones
    synthetic = bool(meta.get("synthetic"))
    ref_label = "rig (synthetic)" if synthetic else "rig"
    entries = [
        Entry(label=ref_label, traj=rig_log_trajectory(data, meta, label=ref_label),
              kind="rig-log", source=str(path), synthetic=synthetic,
              notes=("rig log: body rates p, q, r compared as the Euler rates (first order)",)),
        Entry(label="linear", traj=rig_log_trajectory(replayed, meta, prefix="linear",
                                                      label="linear"),
              kind="simulation", source=f"replay of {path.name}: the paper's linear model"),
        Entry(label="nonlinear", traj=rig_log_trajectory(replayed, meta, prefix="nonlinear",
                                                         label="nonlinear"),
              kind="simulation",
              source=f"replay of {path.name}: MuJoCo rig, config {config}, seed {seed}"),
    ]
    notes.append(f"replayed {t.size} rows on the log's time base (commands held between "
                 f"rows) at {air} m/s; models: linear, nonlinear ({config})")
    return entries, ref_label, notes
