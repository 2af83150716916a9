"""The files the project ships beside the package: the MJCF models, scenarios, sweeps,
controller files and regression baselines.

They live once, at the top of the source checkout (``models/``, ``scenarios/``,
``sweeps/``, ``controllers/``, ``baselines/``). A build copies them into the package as
``finrocket_sim/shipped/<folder>/`` (setup.py), so that a plain ``pip install .`` runs
every command from any folder. At run time the checkout's folder is preferred when the
package runs from a checkout (a user's edits there count); else the installed copy.
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["SHIPPED_FOLDERS", "find_input", "runs_from_checkout", "shipped"]

PACKAGE = Path(__file__).resolve().parents[1]
CHECKOUT = PACKAGE.parent
#: the top-level folders a build copies into the package
SHIPPED_FOLDERS = ("models", "scenarios", "sweeps", "controllers", "baselines")


def runs_from_checkout() -> bool:
    """Whether the package is the source checkout's (an editable install or PYTHONPATH),
    not an installed copy."""
    return (CHECKOUT / "pyproject.toml").is_file() and (CHECKOUT / "models").is_dir()


def shipped(folder: str) -> Path:
    """The folder of shipped files: the checkout's, else the installed copy."""
    if folder not in SHIPPED_FOLDERS:
        raise ValueError(f"{folder!r} is not a shipped folder ({', '.join(SHIPPED_FOLDERS)})")
    return (CHECKOUT / folder) if runs_from_checkout() else (PACKAGE / "shipped" / folder)


def find_input(path: str | Path, folder: str) -> Path:
    """A user's input path; a bare name that is no file here (``lqr_pitch_step``,
    ``lqr.yaml``) is looked up among the shipped files of ``folder``. Anything else is
    returned as given, for its reader to report."""
    p = Path(path)
    if p.exists() or p.parent != Path("."):
        return p
    for name in (p.name, f"{p.name}.yaml"):
        candidate = shipped(folder) / name
        if candidate.is_file():
            return candidate
    return p
