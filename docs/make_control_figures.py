"""Regenerate the closed-loop figure under docs/ that the README's "Closed loop" section shows.

    python docs/make_control_figures.py

Writes ``control_pitch_step.png`` (next to this file): the LQR's 10 deg pitch reference
step (``scenarios/lqr_pitch_step.yaml``) on the linear model (sampled-data loop), on the
nonlinear MuJoCo rig (``rig`` configuration) and on the emulated rig (``rig emulate``, a
subprocess on a pseudo-terminal, driven in real time by ``rig drive`` with the controller
in the loop on its telemetry; the log's IMU pitch). POSIX only (the pty); about 30 s.
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from finrocket_sim.io.riglog import read_rig_log  # noqa: E402
from finrocket_sim.params import load_preset  # noqa: E402
from finrocket_sim.rig.drive import DriveOptions, drive  # noqa: E402
from finrocket_sim.rig.schedule import schedule_from_scenario  # noqa: E402
from finrocket_sim.runs.runner import run_scenario  # noqa: E402
from finrocket_sim.runs.scenario import load_scenario  # noqa: E402

DOCS = Path(__file__).resolve().parent
ROOT = DOCS.parent
SCENARIO = ROOT / "scenarios" / "lqr_pitch_step.yaml"


def emulated_rig(log: Path) -> dict:
    """Drive the scenario against ``rig emulate --config rig``; the log's data."""
    emu = subprocess.Popen([sys.executable, "-m", "finrocket_sim", "rig", "emulate",
                            "--config", "rig", "--seed", "3", "--duration", "120", "--quiet"],
                           stdout=subprocess.PIPE, text=True, cwd=ROOT)
    try:
        device = emu.stdout.readline().strip()
        if not device:
            sys.exit(f"the emulator printed no device (exit {emu.poll()})")
        drive(schedule_from_scenario(SCENARIO), device, log, params=load_preset("paper"),
              options=DriveOptions(rate_hz=200.0, nonlinear_config=None, linear=False,
                                   telemetry_timeout_s=1.0, rig_watchdog_fault=False),
              out=lambda s: None)
    finally:
        emu.terminate()
        emu.wait(timeout=30)
    return read_rig_log(log)[0]


def make(out: Path = DOCS) -> Path:
    sc = load_scenario(SCENARIO)
    lin, nl = run_scenario(sc, "linear"), run_scenario(sc, "nonlinear")
    with tempfile.TemporaryDirectory() as tmp:
        rig = emulated_rig(Path(tmp) / "emulated.csv")
    keep = rig["t_s"] < rig["t_s"][-1]  # the last row is the stop cycle (neutral)
    fig, (ax, ax_u) = plt.subplots(2, 1, figsize=(7.0, 5.2), sharex=True,
                                   gridspec_kw={"height_ratios": [2, 1]})
    ax.plot(lin.t, lin["ref_theta_deg"], "k:", lw=1.2, label="reference")
    ax.plot(lin.t, lin["theta_deg"], lw=1.6, label="linear model (sampled-data loop)")
    ax.plot(nl.t, nl["theta_deg"], lw=1.4, label="nonlinear rig model (MuJoCo, rig)")
    ax.plot(rig["t_s"][keep], rig["theta_deg"][keep], lw=1.0, alpha=0.8,
            label="emulated rig, real time (IMU)")
    ax.set_ylabel("pitch theta [deg]")
    ax.set_title("LQR, 10 deg pitch reference step (scenarios/lqr_pitch_step.yaml)")
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)
    ax_u.plot(lin.t, lin["U_theta_deg"], lw=1.4, label="linear")
    ax_u.plot(nl.t, nl["U_theta_deg"], lw=1.2, label="nonlinear")
    ax_u.plot(rig["t_s"][keep], rig["U_theta_deg"][keep], lw=0.9, alpha=0.8,
              label="emulated rig")
    ax_u.set_ylabel("U_theta [deg]")
    ax_u.set_xlabel("t [s]")
    ax_u.grid(alpha=0.3)
    fig.tight_layout()
    path = out / "control_pitch_step.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


if __name__ == "__main__":
    print(f"wrote {make()}")
