"""Compiled flight controllers that break the interface (finrocket_sim/sil/controller.h):
a state larger than the interface allows or an fc_init that refuses the period is refused
when the controller file is read, in one line; a NaN command or a nonzero fc_step is the
run's fault from that sample on, with the fins neutral, inside the engine and sample by
sample alike.

Each library is one small C file built here with the macros below; until its fault it
commands a small constant deflection, so the fault shows as the moment the fins go to
neutral."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
import yaml

from finrocket_sim.cli import main
from finrocket_sim.control.files import load_controller
from finrocket_sim.control.interface import ControllerError
from finrocket_sim.control.sil import MAX_STATE_BYTES, SIL_DIR
from finrocket_sim.runs.closed_loop import fly_scenario
from finrocket_sim.runs.scenario import load_scenario
from tests.cli.messages import one_message

REPO = Path(__file__).resolve().parents[2]
CC = shutil.which("cc") or shutil.which("gcc")
pytestmark = pytest.mark.skipif(CC is None, reason="building the libraries needs a C compiler")

RATE_HZ = 100.0
#: the sample at which a faulty library's step goes wrong: 0.3 s into the run
BAD_SAMPLE = 30

SOURCE = r"""
#include <math.h>
#include <string.h>
#include "controller.h"
typedef struct { long samples; char pad[STATE_BYTES]; } state_t;
size_t fc_state_size(void) { return sizeof(state_t); }
int fc_init(void* s, double period) { memset(s, 0, sizeof(state_t)); (void)period;
                                      return INIT_RESULT; }
void fc_reset(void* s) { memset(s, 0, sizeof(state_t)); }
int fc_step(void* s, const double m[6], const double r[3], double fins[4]) {
    state_t* st = (state_t*)s; (void)m; (void)r;
    long k = st->samples++;
    for (int i = 0; i < 4; ++i) fins[i] = 0.01;  /* rad, inside any fin limit */
    if (k >= BAD_SAMPLE && NAN_FIN) fins[1] = NAN;
    if (k >= BAD_SAMPLE && STEP_FAILS) return 1;
    return 0;
}
"""


def _library(tmp_path: Path, name: str, *, state_bytes: int = 8, init_result: int = 0,
             nan_fin: bool = False, step_fails: bool = False) -> Path:
    """A controller file naming a library built from SOURCE with these faults."""
    src = tmp_path / f"{name}.c"
    src.write_text(SOURCE)
    lib = tmp_path / f"lib{name}.so"
    subprocess.run([CC, "-std=c99", "-O2", "-fPIC", "-shared", f"-I{SIL_DIR}",
                    f"-DSTATE_BYTES={state_bytes}", f"-DINIT_RESULT={init_result}",
                    f"-DNAN_FIN={int(nan_fin)}", f"-DSTEP_FAILS={int(step_fails)}",
                    f"-DBAD_SAMPLE={BAD_SAMPLE}", str(src), "-lm", "-o", str(lib)],
                   check=True, capture_output=True, text=True)
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump({
        "name": name, "type": "sil", "library": lib.name,
        "rate": {"value": RATE_HZ, "unit": "Hz"}, "delay_samples": 1, "roll": "rate",
        "fin_limit": {"value": 25, "unit": "deg"}}))
    return path


@pytest.mark.parametrize("faults, says", [
    ({"state_bytes": MAX_STATE_BYTES}, r"asks for a state of \d+ bytes; the interface "
                                       rf"allows 1 to {MAX_STATE_BYTES}"),
    ({"init_result": 1}, r"refuses a sample period of 10 ms \(fc_init returned nonzero\)"),
])
def test_a_library_the_interface_does_not_allow_is_refused_when_read(tmp_path, capsys,
                                                                       faults, says):
    path = _library(tmp_path, "bad", **faults)
    with pytest.raises(ControllerError, match=says) as e:
        load_controller(path)
    assert "\n" not in str(e.value) and "bad.yaml" in str(e.value)
    # through the command line: exit 2 before any run, one line naming the file
    scen = yaml.safe_load((REPO / "scenarios" / "lqr_pitch_step.yaml").read_text())
    scen["controller"] = str(path)
    (tmp_path / "s.yaml").write_text(yaml.safe_dump(scen))
    code = main(["run", str(tmp_path / "s.yaml"), "--backend", "nonlinear",
                 "--out", str(tmp_path / "out")])
    assert "bad.yaml" in one_message(capsys.readouterr().err, code, 2)
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("faults", [{"nan_fin": True}, {"step_fails": True}],
                         ids=["nan-command", "step-returns-nonzero"])
@pytest.mark.parametrize("engine", [True, False], ids=["in-engine", "per-sample"])
def test_a_bad_command_is_the_runs_fault_and_the_fins_go_neutral(tmp_path, faults, engine):
    path = _library(tmp_path, "faulty", **faults)
    scen = load_scenario(REPO / "scenarios" / "lqr_pitch_step.yaml", overrides={
        "duration": {"value": 1.0, "unit": "s"}, "config": "rig", "controller": str(path)})
    run, _ = fly_scenario(scen, "nonlinear", engine=engine)
    assert run.meta["closed_loop"]["faulted"] is True
    t = np.asarray(run.columns["t_s"])
    fins = np.column_stack([run.columns[f"delta{i}_deg"] for i in range(1, 5)])
    assert np.all(np.isfinite(fins))  # the NaN never reached a servo
    fault_t = BAD_SAMPLE / RATE_HZ
    # the record's fins are the commands applied: the first sample's from one sample on
    # (delay_samples 1), every sample's until the bad one, and neutral from the bad sample
    # on (the fault empties the delay line); 1e-9 s: the time column's rounding
    flown = (t > 1.0 / RATE_HZ - 1e-9) & (t < fault_t - 1e-9)
    assert flown.sum() >= 0.9 * (BAD_SAMPLE - 1) and np.all(fins[flown] != 0.0)
    assert np.all(fins[t > fault_t - 1e-9] == 0.0)
    # the record goes on to the end: the fault stops the controller, not the run
    assert t[-1] == pytest.approx(1.0, abs=1e-9)
