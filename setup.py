"""Build of the finrocket MuJoCo engine-plugin library.

Project metadata lives in pyproject.toml; this file only adds the C plugin library
``finrocket_sim/_plugins*.so``. It is built like an extension module but never imported: it is
loaded with ``mujoco.mj_loadPluginLibrary`` (see ``finrocket_sim.nonlinear.plugins.load_plugins``),
and its IMU read-out is called through ctypes (``finrocket_sim.nonlinear.sensors``), as is the
registration of compiled flight controllers (``finrocket_sim.control.sil``).

It is compiled against the headers of the installed mujoco wheel (pinned in
``[build-system] requires``) and linked to that wheel's versioned ``libmujoco.so.<version>``.
At run time the library is found through the rpath: ``$ORIGIN/../mujoco`` (a regular install,
where ``finrocket_sim/`` and ``mujoco/`` are siblings in site-packages), then the absolute
directory of the mujoco package used for the build (editable installs, where the library stays
in the source tree).
"""

import glob
import os

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext
from setuptools.command.build_py import build_py

#: top-level folders of the checkout a build copies into the package (finrocket_sim/shipped/),
#: so a plain install finds them; finrocket_sim/core/shipped.py reads them (one copy in the tree)
SHIPPED_FOLDERS = ("models", "scenarios", "sweeps", "controllers", "baselines")
SHIPPED_SUFFIXES = (".xml", ".yaml", ".csv", ".json", ".md")


def _mujoco_dir() -> str:
    import mujoco

    return os.path.dirname(os.path.abspath(mujoco.__file__))


def _mujoco_library(mujoco_dir: str) -> str:
    import mujoco

    name = f"libmujoco.so.{mujoco.__version__}"
    if os.path.isfile(os.path.join(mujoco_dir, name)):
        return name
    found = sorted(glob.glob(os.path.join(mujoco_dir, "libmujoco.so.*")))
    if not found:
        raise RuntimeError(f"no libmujoco.so.* found in {mujoco_dir}")
    return os.path.basename(found[-1])


class _BuildPlugins(build_ext):
    """build_ext that resolves the mujoco paths only when the library is actually built."""

    def build_extensions(self):
        mujoco_dir = _mujoco_dir()
        include_dir = os.path.join(mujoco_dir, "include")
        library = _mujoco_library(mujoco_dir)
        for ext in self.extensions:
            ext.include_dirs.append(include_dir)
            ext.extra_link_args += [
                f"-L{mujoco_dir}",
                f"-l:{library}",
                "-Wl,-rpath,$ORIGIN/../mujoco",
                f"-Wl,-rpath,{mujoco_dir}",
                "-Wl,--no-undefined",
            ]
        super().build_extensions()

    def get_export_symbols(self, ext):
        # not a Python module: there is no PyInit_ symbol to export
        return []


class _BuildWithShippedFiles(build_py):
    """build_py that also copies the shipped folders into the built package."""

    def run(self):
        super().run()
        if self.editable_mode:  # an editable install reads the checkout itself
            return
        for folder in SHIPPED_FOLDERS:
            for src in sorted(glob.glob(os.path.join(folder, "**", "*"), recursive=True)):
                if os.path.isfile(src) and src.endswith(SHIPPED_SUFFIXES):
                    dst = os.path.join(self.build_lib, "finrocket_sim", "shipped", src)
                    self.mkpath(os.path.dirname(dst))
                    self.copy_file(src, dst)


setup(
    cmdclass={"build_ext": _BuildPlugins, "build_py": _BuildWithShippedFiles},
    ext_modules=[
        Extension(
            "finrocket_sim._plugins",
            # one file per plugin, their shared config code, the library's registration
            sources=sorted(glob.glob("src/plugins/*.c")),
            depends=sorted(glob.glob("src/plugins/*.h")),
            extra_compile_args=[
                "-std=c11",
                "-O2",
                "-fPIC",
                "-Wall",
                "-Wextra",
                "-ffp-contract=off",
                # it registers its plugins on load; it exports only the IMU read-out
                # (imu_kinematics.c), which nonlinear/sensors.py calls, and the flight
                # controllers' table (sil_table.c), which control/sil.py fills (marked
                # visible)
                "-fvisibility=hidden",
            ],
            libraries=["m"],
        )
    ],
)
