"""The ``finrocket-sim model`` sub-command: write the rig's complete MJCF to a file.

    finrocket-sim model [--preset paper] [--config ideal|rig] [--scene] --out rig.xml

The file is `finrocket_sim.nonlinear.model.model_xml`: every number of the preset filled
in at full precision (it loads into the very model the simulator builds) and the
``finrocket.aero`` / ``finrocket.stribeck`` plugins declared. MuJoCo (its viewer, simulate,
a user's script) compiles it only after loading the finrocket plugin library, whose path
the command prints. The file is written under a temporary name in the same folder and
then renamed, so an existing file is replaced whole or not at all.

Exit codes: 0 written; 2 a user mistake (unknown preset, an --out that is a folder or
cannot be written).
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from finrocket_sim.cli.common import UserError, add_config_option, add_preset_option, with_examples
from finrocket_sim.core.outputs import check_replaceable

__all__ = ["register", "run", "write_atomically"]


def register(subparsers):
    """Add the ``model`` sub-command to the CLI's sub-parsers."""
    sp = subparsers.add_parser(
        "model", help="write the rig's complete MJCF (MuJoCo XML) to a file",
        description="Write the complete MJCF of the rig for a preset and configuration: "
                    "every number filled in, the finrocket plugins declared. MuJoCo's viewer "
                    "must load the finrocket plugin library before it can open the file "
                    "(the command prints the library's path), e.g. python -c \"import "
                    "mujoco, mujoco.viewer; mujoco.mj_loadPluginLibrary('LIB'); "
                    "mujoco.viewer.launch_from_path('rig.xml')\".")
    add_preset_option(sp)
    add_config_option(sp, "rig")
    sp.add_argument("--scene", action="store_true",
                    help="with the tunnel's lights and cameras (for viewing; same physics)")
    sp.add_argument("--out", required=True, help="the .xml file to write (replaced if it "
                                                 "exists)")
    return with_examples(
        sp,
        "finrocket-sim model --out rig.xml",
        "finrocket-sim model --config ideal --scene --out scene.xml")


def write_atomically(path: Path, text: str) -> None:
    """Write text to path through a temporary file in the same folder and a rename.

    UserError (one line) for a path that is a folder or cannot be written; no temporary
    file is left behind either way.
    """
    if path.is_dir():
        raise UserError(f"--out {path} is a folder; give the path of the .xml file to write")
    check_replaceable(path)
    folder = path.parent
    try:
        folder.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=folder, prefix=f".{path.name}.", suffix=".tmp")
    except OSError as exc:
        raise UserError(f"--out {path}: cannot write in {folder} ({exc.strerror}); choose a "
                        "writable location") from None
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp's 0600 -> what a plain open would give
        os.replace(tmp, path)
    except OSError as exc:
        os.unlink(tmp)
        raise UserError(f"--out {path}: cannot write it ({exc.strerror}); choose a writable "
                        "location") from None
    except BaseException:
        os.unlink(tmp)
        raise


def run(args) -> int:
    """Run the sub-command; returns the exit code (errors are mapped by the entry point)."""
    # the model builder loads MuJoCo and the plugins: only this command needs them
    from finrocket_sim.nonlinear.model import model_xml
    from finrocket_sim.nonlinear.plugins import plugin_library_path
    from finrocket_sim.params import load_preset

    out = Path(args.out)
    if out.is_dir():  # before the work: the model is built only for a usable path
        raise UserError(f"--out {out} is a folder; give the path of the .xml file to write")
    xml = model_xml(load_preset(args.preset), args.config, scene=args.scene)
    write_atomically(out, xml)
    print(f"wrote {out} (preset {args.preset}, config {args.config}"
          f"{', scene' if args.scene else ''})")
    print(f"plugin library: {plugin_library_path()} (load it before opening the file: "
          "mujoco.mj_loadPluginLibrary(path), or put it in the viewer's plugin folder)")
    return 0
