"""Where MuJoCo writes its warnings: the console and a log file outside the user's folder.

MuJoCo's default is ``MUJOCO_LOG.TXT`` in the current working folder, so a warning (a
model that cannot be saved, an unstable step) would leave a file among the user's own.
The project sends the file to ``<temp>/finrocket-sim-<user>/MUJOCO_LOG.TXT`` instead and
keeps the console line. Set once per process, when the rig's model module is imported
(every path to the engine passes there).
"""

from __future__ import annotations

import getpass
import os
import tempfile
from pathlib import Path

import mujoco


def engine_log_path() -> Path:
    """The engine's log file for this user (its folder is made when needed)."""
    try:
        user = getpass.getuser()
    except (KeyError, OSError):  # no name for this uid (a container)
        user = str(os.getuid())
    return Path(tempfile.gettempdir()) / f"finrocket-sim-{user}" / "MUJOCO_LOG.TXT"


def keep_engine_log_out_of_the_work_folder() -> None:
    """Point MuJoCo's log file at `engine_log_path`; the console keeps its line. Where the
    folder cannot be made, the file is turned off rather than written into the cwd."""
    config = mujoco.MjLogConfig()
    config.logto_console = True
    path = engine_log_path()
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        config.logfile = str(path)
        config.logto_file = True
    except OSError:
        config.logto_file = False
    config.set()
