"""One rig: only the rig's own modules step the engine or turn model names into indices.

Everything that runs the rig (runs, sweeps, the margin bisection, identification, the
envelope, the rig drive's model bank, the emulator, the dm_control physics) goes through the
rig
(`finrocket_sim.nonlinear.batch.RigBatch`, a run being a batch of one) and the one
sampled-data loop (`finrocket_sim.runs.loop`). A second copy of stepping or binding
would let one copy's promises (bits, fidelity options, divergence) drift from the other's.
"""

from __future__ import annotations

import re
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "finrocket_sim"

#: module -> why it may do what no other module does
ENGINE_STEPPERS = {
    "nonlinear/batch.py": "the rig, 1 or N simulations (the batch, or a live MjData)",
    "nonlinear/bench.py": "the bare engine's rate, the benchmarks' baseline",
}
INDEX_BINDERS = {
    "nonlinear/layout.py": "the one binding of the rig's names",
    "nonlinear/sensors.py": "walks the kinematic chain from the IMU to the world",
    "report/render.py": "maps a recording's joints onto the scene model, by name",
}
STEPPING = re.compile(r"\bmj_step\b|\bmj_step1\b|\brollout\b|\bRollout\b")
BINDING = re.compile(r"qposadr|dofadr")


def _code_lines(path: Path):
    """Lines of a module outside its docstrings and comments (what it runs)."""
    in_doc = False
    for line in path.read_text().splitlines():
        stripped = line.strip()
        quotes = stripped.count('"""')
        if in_doc:
            in_doc = quotes % 2 == 0
            continue
        if stripped.startswith('"""'):
            in_doc = quotes == 1
            continue
        code = line.split("#", 1)[0]
        if code.strip():
            yield code


def _offenders(pattern: re.Pattern, allowed: dict) -> list[str]:
    out = []
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE).as_posix()
        if rel in allowed:
            continue
        out += [f"{rel}: {line.strip()}" for line in _code_lines(path) if pattern.search(line)]
    return out


def test_only_the_rig_steps_the_engine():
    assert _offenders(STEPPING, ENGINE_STEPPERS) == []


def test_only_the_layout_binds_model_indices():
    assert _offenders(BINDING, INDEX_BINDERS) == []


def test_the_checks_see_what_they_look_for():
    """The scan finds the stepping and binding where they are allowed (it can fail)."""
    assert _offenders(STEPPING, {}) and _offenders(BINDING, {})
    found = {line.split(":")[0] for line in _offenders(STEPPING, {})}
    assert "nonlinear/batch.py" in found
