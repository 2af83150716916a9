"""The ``model`` sub-command: the MJCF file it writes is the simulator's model.

Bit for bit, as tests/nonlinear/test_model_xml.py checks model_xml itself: the file loads (after the
plugins are registered) into a model with the same arrays, and one second of simulation under
swept fin commands and a gust gives exactly the trajectory of the model build_model builds.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from finrocket_sim.cli import main
from finrocket_sim.nonlinear.model import build_model
from finrocket_sim.nonlinear.plugins import load_plugins, plugin_library_path
from finrocket_sim.params import load_preset
from tests.nonlinear.test_model_xml import (  # the same 1 s run and field list
    _model_arrays,
    _run_one_second,
)


@pytest.mark.parametrize("config, scene", [("rig", False), ("ideal", True)])
def test_written_file_simulates_as_the_built_model(tmp_path, capsys, config, scene):
    out = tmp_path / "sub" / "rig.xml"  # a missing folder is created
    argv = ["model", "--config", config, "--out", str(out)] + (["--scene"] if scene else [])
    assert main(argv) == 0
    printed = capsys.readouterr().out
    assert plugin_library_path() in printed  # the viewer needs it: the command says where
    assert [p.name for p in out.parent.iterdir()] == ["rig.xml"]  # no temporary file left

    load_plugins()
    loaded = mujoco.MjModel.from_xml_path(str(out))
    direct = build_model(load_preset("paper"), config, scene=scene)
    a, b = _model_arrays(direct), _model_arrays(loaded)
    assert a.keys() == b.keys()
    assert [k for k in a if a[k].shape != b[k].shape or not np.array_equal(a[k], b[k])] == []
    for k, (x, y) in enumerate(zip(_run_one_second(direct), _run_one_second(loaded),
                                   strict=True)):
        assert np.array_equal(x, y), f"step {k}: max difference {np.max(np.abs(x - y))}"


def test_an_existing_file_is_replaced(tmp_path, capsys):
    out = tmp_path / "rig.xml"
    out.write_text("old")
    assert main(["model", "--config", "ideal", "--out", str(out)]) == 0
    assert out.read_text().startswith("<mujoco")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rig.xml"]


def test_bad_out_is_one_line_and_exit_2(tmp_path, capsys):
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    for bad in (tmp_path, blocker / "rig.xml"):  # a folder; a path below a file
        assert main(["model", "--out", str(bad)]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "--out" in err and "Traceback" not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a_file"]  # nothing written
    assert main(["model", "--preset", "no_such_preset", "--out",
                 str(tmp_path / "x.xml")]) == 2
    assert "unknown preset" in capsys.readouterr().err
