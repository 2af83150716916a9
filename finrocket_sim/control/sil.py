"""Compiled flight controllers in the loop (software in the loop): ``type: sil`` files.

A flight controller written against ``finrocket_sim/sil/controller.h`` and built as a
shared library is flown by the same loops as a YAML law: on the rig inside the engine (the
plugin calls its ``fc_step`` from the engine's threads, one state block per run:
`finrocket_sim.runs.engine_loop`), and sample by sample from Python (`SilController.update`,
through ctypes) on the linear model and wherever a loop samples from Python. The loop
gives it the raw IMU measurement (attitude with roll wrapped, body rates) and the
references, and applies its four fin commands after ``delay_samples`` samples; the
channel commands the record shows are the least-squares channels of the fins applied
(`finrocket_sim.control.mixing.unmix`, body axes).

A command that is NaN or past the file's ``fin_limit``, or a step that returns nonzero,
is the controller's fault: its fins go neutral (the delay line emptied) for the rest of
the run, and the run's record says so (``LoopRecord.faulted``).

`write_gains_header` and `build_example` build the worked example
(``finrocket_sim/sil/examples/lqr.c``: the shipped LQR in C) from a designed law.
"""

from __future__ import annotations

import ctypes
import math
import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from finrocket_sim.control import mixing
from finrocket_sim.control.interface import ROLL_MODES, ControllerError, LinearLaw
from finrocket_sim.core.key_reader import KeyReader

#: the interface header and the worked example
SIL_DIR = Path(__file__).resolve().parents[1] / "sil"
HEADER = SIL_DIR / "controller.h"
EXAMPLE = SIL_DIR / "examples" / "lqr.c"
#: largest state a controller may ask for [bytes] (the header's promise)
MAX_STATE_BYTES = 65536
_SYMBOLS = ("fc_state_size", "fc_init", "fc_reset", "fc_step")


@dataclass(frozen=True)
class SilLaw:
    """What the loops read of a law, for a compiled controller: its references and timing
    (it has no matrices: its law is its own)."""

    dt: float
    delay: int
    roll_mode: str
    kind: str = "sil"
    nx: int = 0
    integrators: tuple = ()

    @property
    def reference_names(self) -> tuple:
        return ("theta", "psi", ROLL_MODES[self.roll_mode])


class SilController:
    """A compiled flight controller behind the loop's interface (`Controller`'s timing and
    batch methods): ``library`` the shared library, ``dt`` its sample period [s], ``delay``
    the loop's delay line [samples], ``roll_mode`` what its third reference is,
    ``fin_limit`` [rad] past which a command is a fault."""

    engine_side = True
    resolve_roll = False
    channel_limits = np.full(3, math.inf)

    def __init__(self, library: str | Path, *, dt: float, delay: int = 1,
                 roll_mode: str = "rate", fin_limit: float | None = None, name: str = "sil",
                 source: str = "<sil>", key: str = "library"):
        self._args = (library, dict(dt=dt, delay=delay, roll_mode=roll_mode,
                                    fin_limit=fin_limit, name=name, source=source, key=key))
        self.name = name
        self.library = Path(library)
        self.dt, self.delay = float(dt), int(delay)
        self.roll_mode = roll_mode
        self.law = SilLaw(dt=self.dt, delay=self.delay, roll_mode=roll_mode)
        self.fin_limit = math.inf if fin_limit is None else float(fin_limit)
        rd = KeyReader(source, ControllerError)
        try:
            lib = ctypes.CDLL(str(self.library))
        except OSError as exc:
            raise rd.err(key, f"cannot be loaded ({str(exc).splitlines()[0]}); build the "
                              "controller as a shared library against "
                              "finrocket_sim/sil/controller.h") from None
        missing = [s for s in _SYMBOLS if not hasattr(lib, s)]
        if missing:
            raise rd.err(key, f"'{self.library}' lacks {', '.join(missing)}; a flight "
                              "controller exports the four functions of "
                              "finrocket_sim/sil/controller.h")
        lib.fc_state_size.restype = ctypes.c_size_t
        lib.fc_init.restype = ctypes.c_int
        lib.fc_init.argtypes = [ctypes.c_void_p, ctypes.c_double]
        lib.fc_reset.restype = None
        lib.fc_reset.argtypes = [ctypes.c_void_p]
        lib.fc_step.restype = ctypes.c_int
        lib.fc_step.argtypes = [ctypes.c_void_p] * 4
        size = int(lib.fc_state_size())
        if not 0 < size <= MAX_STATE_BYTES:
            raise rd.err(key, f"'{self.library}' asks for a state of {size} bytes; the "
                              f"interface allows 1 to {MAX_STATE_BYTES}")
        self._lib = lib
        #: plugin_state entries (doubles) of one controller's state
        self.state_words = (size + 7) // 8
        probe = np.zeros(self.state_words)
        if lib.fc_init(probe.ctypes.data, self.dt) != 0:
            raise rd.err(key, f"'{self.library}' refuses a sample period of "
                              f"{self.dt * 1e3:g} ms (fc_init returned nonzero); give the "
                              "rate it was built for")
        self._slot = None
        self.reset()

    def __getstate__(self) -> tuple:  # a copy (a run's, a worker's) loads the library again
        return self._args

    def __setstate__(self, args: tuple) -> None:
        self.__init__(args[0], **args[1])

    # --- the loop's interface ----------------------------------------------------------
    @property
    def rate_hz(self) -> float:
        return 1.0 / self.dt

    @property
    def reference_names(self) -> tuple:
        return self.law.reference_names

    def check_references(self, refs) -> None:
        bad = [k for k in refs if k not in self.reference_names]
        if bad:
            raise ControllerError(
                f"controller '{self.name}' tracks {', '.join(self.reference_names)}; it has no "
                f"reference {', '.join(bad)} (roll mode '{self.roll_mode}')")

    def steps_per_sample(self, physics_step: float) -> int:
        return KeyReader(None, ControllerError).whole_steps(
            self.dt, physics_step, key=f"controller '{self.name}'", rate=True, unit="ms")

    @property
    def sil_slot(self) -> int:
        """The controller's slot in the plugin library's table (registered once)."""
        if self._slot is None:
            from finrocket_sim.nonlinear.plugins import plugin_library_path

            table = ctypes.CDLL(plugin_library_path()).finrocket_sil_register
            table.restype = ctypes.c_int
            table.argtypes = [ctypes.c_void_p]
            slot = table(ctypes.cast(self._lib.fc_step, ctypes.c_void_p).value)
            if slot < 0:
                raise ControllerError(f"controller '{self.name}': too many flight controllers "
                                      "loaded in one process (64)")
            self._slot = slot
        return self._slot

    def initial_states(self, n: int) -> np.ndarray:
        """(n, state_words) states as fc_init leaves them, one per run."""
        states = np.zeros((n, self.state_words))
        for row in states:
            self._lib.fc_init(row.ctypes.data, self.dt)
        return states

    def reset(self, batch: int | None = None) -> None:
        """Every run's state back to fc_init's, the delay line zeros, no fault."""
        n = 1 if batch is None else batch
        self._batch = batch
        self._states = self.initial_states(n)
        self._pending = np.zeros((n, self.delay, 4))
        self.faulted = np.zeros(n, dtype=bool)
        self.last = {}

    def update(self, measurement, references: dict | None = None) -> np.ndarray:
        """One sample of every run (N, nmeas), or of one (nmeas,): the fin commands (N, 4),
        or (4,), to apply now [rad]; a run whose controller faulted gets zeros."""
        meas = np.asarray(measurement, dtype=float)
        single = meas.ndim == 1
        meas = np.ascontiguousarray(np.atleast_2d(meas)[:, :6])
        n = meas.shape[0]
        if self._batch is None and n != self._states.shape[0]:
            self.reset(batch=n)
        refs = {} if references is None else references
        self.check_references(refs)
        r = np.zeros((n, 3))
        for i, k in enumerate(self.reference_names):
            if k in refs:
                r[:, i] = np.broadcast_to(np.asarray(refs[k], dtype=float), (n,))
        fins = np.zeros((n, 4))
        for i in range(n):
            if self.faulted[i]:
                continue
            ok = self._lib.fc_step(self._states[i].ctypes.data, meas[i].ctypes.data,
                                   r[i].ctypes.data, fins[i].ctypes.data) == 0
            if not ok or not np.all(np.abs(fins[i]) <= self.fin_limit):
                self.faulted[i] = True
        fins[self.faulted] = 0.0
        self._pending[self.faulted] = 0.0
        if self.delay == 0:
            applied = fins
        else:
            applied = self._pending[:, 0].copy()
            self._pending = np.concatenate([self._pending[:, 1:], fins[:, None]], axis=1)
        self.last = {"U": mixing.unmix(applied), "U_applied": mixing.unmix(applied)}
        return applied[0] if single else applied


# ---------------------------------------------------------------------------------------
def write_gains_header(law: LinearLaw, *, fin_limit: float, channel_limits, resolve_roll: bool,
                       path: Path) -> Path:
    """The example's lqr_gains.h from a designed law: every number in full (repr), so the
    compiled controller holds the law's own bits."""
    def row(values) -> str:
        return "{" + ", ".join(repr(float(v)) if math.isfinite(v) else
                               ("INFINITY" if v > 0 else "-INFINITY") for v in values) + "}"

    m = law.step_matrix
    ints = list(law.integrators) or [0]
    lines = ["/* written by finrocket_sim.control.sil.write_gains_header */",
             "#include <math.h>",
             f"#define LQR_NX {law.nx}", f"#define LQR_DELAY {law.delay}",
             f"#define LQR_NINT {len(law.integrators)}",
             f"#define LQR_PERIOD {law.dt!r}", f"#define LQR_FIN_LIMIT {fin_limit!r}"
             if math.isfinite(fin_limit) else "#define LQR_FIN_LIMIT INFINITY",
             f"#define LQR_RESOLVE_ROLL {int(bool(resolve_roll))}",
             f"static const double LQR_CHANNEL_LIMIT[3] = {row(channel_limits)};",
             f"static const int LQR_INTEGRATORS[{len(ints)}] = "
             "{" + ", ".join(map(str, ints)) + "};",
             f"static const double LQR_STEP[{m.shape[0]}][{m.shape[1]}] = "
             "{" + ", ".join(row(r) for r in m) + "};",
             "static const double LQR_MIX[4][3] = {" + ", ".join(row(r) for r in mixing.MIX)
             + "};",
             "static const double LQR_UNMIX[3][4] = {" + ", ".join(row(r) for r in mixing.UNMIX)
             + "};"]
    path.write_text("\n".join(lines) + "\n")
    return path


def build_example(controller, out_dir: Path) -> Path:
    """Compile the worked example (the LQR in C) for a designed `Controller` into out_dir:
    the shared library's path. Needs a C compiler (cc); built without fused multiply-adds
    so its products are the Python law's."""
    if getattr(controller, "resolver_lead", False):
        raise ValueError("the worked example resolves by the measured roll only: it has no "
                         "resolver lead (resolver_lead: true), so it would not fly this law")
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        raise RuntimeError("building the flight-controller example needs a C compiler (cc)")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    write_gains_header(controller.law, fin_limit=controller.fin_limit,
                       channel_limits=controller.channel_limits,
                       resolve_roll=controller.resolve_roll, path=out_dir / "lqr_gains.h")
    lib = out_dir / "liblqr_fc.so"
    subprocess.run([cc, "-std=c99", "-O2", "-fPIC", "-shared", "-ffp-contract=off",
                    f"-I{SIL_DIR}", f"-I{out_dir}", str(EXAMPLE), "-lm", "-o", str(lib)],
                   check=True, capture_output=True, text=True)
    return lib


def main(argv=None) -> int:
    """``python -m finrocket_sim.control.sil [FOLDER]``: build the worked example from
    controllers/lqr.yaml into FOLDER (default build/sil), where controllers/lqr_sil.yaml
    looks for it."""
    import sys

    from finrocket_sim.control.files import load_controller

    args = sys.argv[1:] if argv is None else argv
    out = Path(args[0]) if args else Path("build") / "sil"
    repo = SIL_DIR.parents[1]
    lib = build_example(load_controller(repo / "controllers" / "lqr.yaml"), out)
    print(lib)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
