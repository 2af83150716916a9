"""The rig written as MJCF (model_xml) loads into the model build_model builds.

Bit for bit, not to a tolerance: model_xml writes every number with 17 significant digits, which
identify a double exactly, so the loaded model holds the same numbers and the same operations on
them give the same results. Any difference at all means a number was lost or changed on the way.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from finrocket_sim.nonlinear.model import build_model, build_spec, model_xml
from finrocket_sim.nonlinear.plugins import AERO_WIND, aero_state_slice, load_plugins
from finrocket_sim.params import load_preset

P = load_preset("paper")


def _model_arrays(m: mujoco.MjModel) -> dict[str, np.ndarray]:
    """Every array field of a model (sizes, numbers, names, plugin config text)."""
    out = {}
    for name in dir(m):
        if name.startswith("_"):
            continue
        try:
            value = getattr(m, name)
        except Exception:  # accessors that need arguments
            continue
        if isinstance(value, np.ndarray):
            out[name] = value
    return out


def _run_one_second(m: mujoco.MjModel) -> list[np.ndarray]:
    """1 s from a tilted, spinning start under swept fin commands and a gust; the trajectory."""
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, 0)
    d.qpos[:3] = [0.3, 0.1, -0.08]
    d.qvel[:3] = [2.0, -0.5, 0.4]
    wind = aero_state_slice(m, "aero")
    freq = np.array([1.0, 1.5, 2.0, 2.5])
    out = []
    for k in range(int(round(1.0 / m.opt.timestep))):
        t = k * m.opt.timestep
        d.ctrl[:] = 0.2 * np.sin(2 * np.pi * freq * t)
        if k == 500:  # a side gust: exercises the plugin state
            d.plugin_state[wind][AERO_WIND] += [0.0, 1.5, -0.5]
        mujoco.mj_step(m, d)
        out.append(np.concatenate([d.qpos, d.qvel, d.sensordata, d.qfrc_passive]))
    return out


@pytest.mark.parametrize("config", ["ideal", "rig"])
@pytest.mark.parametrize("scene", [False, True])
def test_model_xml_round_trip_simulates_bit_for_bit(config, scene):
    direct = build_model(P, config, scene=scene)
    xml = model_xml(P, config, scene=scene)
    load_plugins()
    loaded = mujoco.MjModel.from_xml_string(xml)

    a, b = _model_arrays(direct), _model_arrays(loaded)
    assert a.keys() == b.keys()
    differ = [k for k in a if a[k].shape != b[k].shape or not np.array_equal(a[k], b[k])]
    assert differ == []

    for k, (x, y) in enumerate(zip(_run_one_second(direct), _run_one_second(loaded),
                                   strict=True)):
        assert np.array_equal(x, y), f"step {k}: max difference {np.max(np.abs(x - y))}"


def test_model_xml_declares_both_plugins_in_rig():
    xml = model_xml(P, "rig")
    assert 'plugin="finrocket.aero"' in xml
    assert 'plugin="finrocket.stribeck"' in xml


def test_plain_to_xml_of_the_rig_loads_and_stays_close():
    """MuJoCo's own writer (6 significant digits) gives a rig that loads again.

    The joint frictionloss comes back rounded, while the Stribeck config keeps every digit; the
    plugin accepts the two as equal to the writer's precision. The rounded numbers (relative
    error <= 5e-6) move a 1 s run by about 1e-6 rad (measured); 1e-4 rad bounds that with room
    while a lost or wrong number (a sign, a missing term) moves it by far more.
    """
    direct = build_model(P, "rig")
    loaded = mujoco.MjModel.from_xml_string(build_spec(P, "rig").to_xml())
    np.testing.assert_array_equal(loaded.dof_frictionloss != 0, direct.dof_frictionloss != 0)
    x, y = _run_one_second(direct)[-1], _run_one_second(loaded)[-1]
    np.testing.assert_allclose(y[:loaded.nq], x[:direct.nq], rtol=0, atol=1e-4)
