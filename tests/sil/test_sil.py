"""Software in the loop: the shipped LQR written in C (finrocket_sim/sil/examples/lqr.c,
built here against finrocket_sim/sil/controller.h) flies like controllers/lqr.yaml.

The truth is the YAML law flown by the same loop: the same operations in the same order
give the same bits (every column but the channel commands, which a compiled controller does
not report: the loop shows the least-squares channels of its fins). Bad libraries and bad
commands are refused or faulted with one line.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml

from finrocket_sim.control.files import load_controller
from finrocket_sim.control.interface import ControllerError
from finrocket_sim.control.sil import build_example
from finrocket_sim.core.columns import CHANNEL_COMMANDS
from finrocket_sim.params.presets import load_preset
from finrocket_sim.runs.closed_loop import fly_scenario
from finrocket_sim.runs.scenario import load_scenario

REPO = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.skipif(shutil.which("cc") is None and shutil.which("gcc") is None,
                                reason="building the example needs a C compiler")


@pytest.fixture(scope="module")
def sil_file(tmp_path_factory) -> Path:
    """controllers/lqr.yaml's law compiled into the example, and its type: sil file."""
    out = tmp_path_factory.mktemp("sil")
    yaml_law = load_controller(REPO / "controllers" / "lqr.yaml", load_preset("paper"))
    lib = build_example(yaml_law, out)
    doc = {"name": "lqr_c", "type": "sil", "library": lib.name,
           "rate": {"value": 100, "unit": "Hz"}, "delay_samples": 1, "roll": "rate",
           "fin_limit": {"value": 25, "unit": "deg"}}
    path = out / "lqr_sil.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


def _scenario(controller: Path | None, duration: float = 2.0, config: str = "rig"):
    overrides = {"duration": {"value": duration, "unit": "s"}, "config": config}
    if controller is not None:
        overrides["controller"] = str(controller)
    return load_scenario(REPO / "scenarios" / "lqr_pitch_step.yaml", overrides=overrides)


def _same_bits(a, b) -> None:
    skip = set(CHANNEL_COMMANDS)
    assert a.columns.keys() == b.columns.keys()
    for k in a.columns:
        if k not in skip:
            assert np.asarray(a.columns[k]).tobytes() == np.asarray(b.columns[k]).tobytes(), k


@pytest.mark.parametrize("config", ["rig", "ideal"])
def test_the_compiled_lqr_flies_the_yaml_lqrs_bits_inside_the_engine(sil_file, config):
    yaml_run, _ = fly_scenario(_scenario(None, config=config), "nonlinear", engine=False)
    sil_run, _ = fly_scenario(_scenario(sil_file, config=config), "nonlinear", engine=True)
    _same_bits(yaml_run, sil_run)
    # and a step was tracked (not a run that stood still)
    assert np.max(np.asarray(sil_run.columns["theta_deg"])) > 8.0


def test_the_compiled_lqr_flies_the_linear_model_and_sample_by_sample_alike(sil_file):
    yaml_run, _ = fly_scenario(_scenario(None), "linear")
    sil_run, _ = fly_scenario(_scenario(sil_file), "linear")
    _same_bits(yaml_run, sil_run)
    per_sample, _ = fly_scenario(_scenario(sil_file), "nonlinear", engine=False)
    in_engine, _ = fly_scenario(_scenario(sil_file), "nonlinear", engine=True)
    for k in per_sample.columns:  # the same loop both ways: every column
        assert (np.asarray(per_sample.columns[k]).tobytes()
                == np.asarray(in_engine.columns[k]).tobytes()), k


def test_a_missing_library_or_one_without_the_symbols_is_refused_in_one_line(tmp_path):
    doc = {"type": "sil", "library": "nowhere.so", "rate": {"value": 100, "unit": "Hz"}}
    path = tmp_path / "fc.yaml"
    path.write_text(yaml.safe_dump(doc))
    with pytest.raises(ControllerError, match=r"fc.yaml: 'library' names .*nowhere.so") as e:
        load_controller(path)
    assert "\n" not in str(e.value)
    # a real shared library that is not a flight controller: the C library
    doc["library"] = "libm.so.6"
    Path(tmp_path / "libm.so.6").symlink_to(_libm())
    path.write_text(yaml.safe_dump(doc))
    with pytest.raises(ControllerError, match=r"lacks fc_state_size, fc_init, fc_reset, fc_step"):
        load_controller(path)


def _libm() -> str:
    import ctypes.util

    found = ctypes.util.find_library("m")
    for d in ("/lib/x86_64-linux-gnu", "/usr/lib/x86_64-linux-gnu", "/lib64", "/usr/lib64"):
        if found and (Path(d) / found).exists():
            return str(Path(d) / found)
    pytest.skip("no libm.so found to stand in for a library without the symbols")


def test_a_command_past_the_fin_limit_is_the_runs_fault_and_the_fins_go_neutral(
        sil_file, tmp_path):
    # the same library with a fin limit below what the 10 deg step asks for
    doc = yaml.safe_load(sil_file.read_text())
    doc["library"] = str(sil_file.parent / doc["library"])
    doc["fin_limit"] = {"value": 1, "unit": "deg"}
    path = tmp_path / "tight.yaml"
    path.write_text(yaml.safe_dump(doc))
    for engine in (True, False):
        run, _ = fly_scenario(_scenario(path), "nonlinear", engine=engine)
        fins = np.column_stack([run.columns[f"delta{i}_deg"] for i in range(1, 5)])
        t = np.asarray(run.columns["t_s"])
        # neutral from the step (0.5 s) on: the fault empties the delay line
        assert np.all(fins[t > 0.52] == 0.0)
        assert np.any(fins[t <= 0.5] != 0.0)  # the controller flew until then
        assert run.meta["closed_loop"]["faulted"] is True


@pytest.mark.skipif(os.name != "posix", reason="the emulator's pty link is POSIX only")
def test_rig_drive_flies_the_compiled_controller_and_a_fault_ends_it_neutral(
        sil_file, tmp_path, capsys):
    """`rig drive` samples the compiled LQR on its clock; with a fin limit below what the
    10 deg step asks for, the step at 0.5 s faults it: exit 1, one line, fins neutral."""
    from finrocket_sim.cli import main
    from tests.rig.test_rig_drive import (
        ROBUST_ARGS,
        _check_log,
        _last_row_neutral,
        emulator_process,
    )

    doc = yaml.safe_load(sil_file.read_text())
    doc["library"] = str(sil_file.parent / doc["library"])
    doc["fin_limit"] = {"value": 1, "unit": "deg"}
    ctl = tmp_path / "tight.yaml"
    ctl.write_text(yaml.safe_dump(doc))
    scen = yaml.safe_load((REPO / "scenarios" / "lqr_pitch_step.yaml").read_text())
    scen.update(controller=str(ctl), config="ideal")
    path = tmp_path / "pitch.yaml"
    path.write_text(yaml.safe_dump(scen))
    log = tmp_path / "sil.csv"
    with emulator_process(tmp_path, "--config", "ideal") as emu:
        rc = main(["rig", "drive", str(path), "--device", emu.device(), "--log", str(log),
                   "--quiet", "--no-nonlinear", *ROBUST_ARGS])
        emu.stop()
    assert rc == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert any("'lqr_c' faulted" in line for line in err), err
    data, _, _ = _check_log(log, nonlinear=False)
    _last_row_neutral(data)
    # it flew until the step: the fault came with the step, not at the start
    assert 0.45 < data["t_s"][-1] < 2.5


def test_design_refuses_a_compiled_controller_in_one_line(sil_file, capsys):
    from finrocket_sim.cli import main

    assert main(["design", str(sil_file)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "compiled flight code" in err[0]


def test_the_shipped_sil_file_flies_the_example_where_the_build_puts_it(tmp_path):
    """controllers/lqr_sil.yaml names build/sil/liblqr_fc.so beside controllers/, where
    `python -m finrocket_sim.control.sil` builds the example."""
    from finrocket_sim.control.sil import main

    (tmp_path / "controllers").mkdir()
    shipped = REPO / "controllers" / "lqr_sil.yaml"
    (tmp_path / "controllers" / "lqr_sil.yaml").write_text(shipped.read_text())
    with pytest.raises(ControllerError, match=r"'library' names .*liblqr_fc.so"):
        load_controller(tmp_path / "controllers" / "lqr_sil.yaml")  # not built yet
    assert main([str(tmp_path / "build" / "sil")]) == 0
    ctl = load_controller(tmp_path / "controllers" / "lqr_sil.yaml")
    assert ctl.law.kind == "sil" and ctl.dt == 0.01 and ctl.delay == 1
