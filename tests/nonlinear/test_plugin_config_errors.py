"""A bad config attribute of either C plugin fails the model with a message, never the process.

The models are compiled in a child Python process: a plugin that ended the process (mju_error
under MuJoCo's default handler, a crash) would show there as a lost child, not as a failed
test of this one. The child prints, per model, the exception's type and message as JSON.

The plugins follow MuJoCo's protocol for a refused configuration: init warns with the reason
and returns -1. MuJoCo then fails the compile (quoting the warning) or, for an mjData made
outside the compiler, raises its own "plugin->init failed" error after the warning.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

import pytest

from finrocket_sim.nonlinear.plugins import (
    AERO_PLUGIN,
    STRIBECK_PLUGIN,
    aero_config_attributes,
    stribeck_config_attributes,
)

sys.path.insert(0, os.path.dirname(__file__))
import aero_oracle as oracle  # noqa: E402

_ACTUATORS = "".join(f'<general name="fin{i}" joint="roll" gear="0"/>' for i in range(1, 5))


def _aero_xml(**change) -> str:
    """Aero instance on a rocket body with ctrl deflections; None in `change` drops a key."""
    items = dict(oracle.AeroConfig().config_items())
    items.update(change)
    conf = "".join(f'<config key="{k}" value="{v}"/>' for k, v in items.items() if v is not None)
    return f"""<mujoco><extension><plugin plugin="{AERO_PLUGIN}"><instance name="aero">{conf}
      </instance></plugin></extension><worldbody><body name="rocket"><plugin instance="aero"/>
      <joint name="roll" axis="1 0 0"/><geom size="0.1"/></body></worldbody>
      <actuator>{_ACTUATORS}</actuator></mujoco>"""


def _stribeck_xml(**change) -> str:
    """Stribeck instance on two joints with frictionloss 0.02, 0.01; None drops a key."""
    items = {"joints": "roll pitch", "static": "0.02 0.01", "coulomb": "0.01 0.005",
             "stribeck_velocity": "0.1 0.1"}
    items.update(change)
    conf = "".join(f'<config key="{k}" value="{v}"/>' for k, v in items.items() if v is not None)
    return f"""<mujoco><extension><plugin plugin="{STRIBECK_PLUGIN}"><instance name="bearings">
      {conf}</instance></plugin></extension><worldbody><body>
      <joint name="roll" axis="1 0 0" frictionloss="0.02"/>
      <joint name="pitch" axis="0 1 0" frictionloss="0.01"/><geom size="0.1"/>
      </body></worldbody></mujoco>"""


# (model, plugin, attribute named in the message): missing, unparsable, out of range
CASES = {
    "aero missing": (_aero_xml(rho=None), AERO_PLUGIN, "rho"),
    "aero unparsable": (_aero_xml(fin_cla="fast"), AERO_PLUGIN, "fin_cla"),
    "aero out of range": (_aero_xml(body_length="-1"), AERO_PLUGIN, "body_length"),
    "aero bad keyword": (_aero_xml(drag_mode="sideways"), AERO_PLUGIN, "drag_mode"),
    "aero table": (_aero_xml(fin_alpha="0.2 0.1", fin_cl="0.7 0.3"), AERO_PLUGIN, "fin_alpha"),
    "stribeck missing": (_stribeck_xml(coulomb=None), STRIBECK_PLUGIN, "coulomb"),
    "stribeck unparsable": (_stribeck_xml(stribeck_velocity="0.1 slow"), STRIBECK_PLUGIN,
                            "stribeck_velocity"),
    "stribeck out of range": (_stribeck_xml(coulomb="0.01 0.02"), STRIBECK_PLUGIN, "coulomb"),
    "stribeck not the frictionloss": (_stribeck_xml(static="0.02 0.011"), STRIBECK_PLUGIN,
                                      "static"),
    "stribeck unknown joint": (_stribeck_xml(joints="roll wobble"), STRIBECK_PLUGIN, "joints"),
}

_CHILD = textwrap.dedent("""
    import json, sys
    import mujoco
    from finrocket_sim.nonlinear.plugins import load_plugins
    load_plugins()
    for name, xml in json.load(sys.stdin).items():
        try:
            mujoco.MjModel.from_xml_string(xml)
            result = None
        except Exception as exc:
            result = [type(exc).__name__, str(exc)]
        print(json.dumps([name, result]), flush=True)
""")


_REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def _compile_in_child(models: dict[str, str]) -> dict:
    """{name: None (compiled) or [exception type, message]} from a child process."""
    path = os.pathsep.join(p for p in (_REPO, os.environ.get("PYTHONPATH")) if p)
    proc = subprocess.run([sys.executable, "-c", _CHILD], input=json.dumps(models),
                          capture_output=True, text=True, timeout=120,
                          env={**os.environ, "PYTHONPATH": path})
    assert proc.returncode == 0, f"the child process died (rc {proc.returncode}):\n{proc.stderr}"
    return dict(json.loads(line) for line in proc.stdout.splitlines())


@pytest.fixture(scope="module")
def child_results() -> dict:
    return _compile_in_child({name: xml for name, (xml, _, _) in CASES.items()})


@pytest.mark.parametrize("case", sorted(CASES))
def test_bad_config_fails_the_model_with_a_clear_message(child_results, case):
    _, plugin, attribute = CASES[case]
    assert case in child_results, "the child stopped before this model"
    result = child_results[case]
    assert result is not None, "the model compiled"
    kind, message = result
    assert kind == "ValueError"
    assert plugin in message
    assert f"'{attribute}'" in message
    instance = "aero" if plugin == AERO_PLUGIN else "bearings"
    assert f"plugin instance '{instance}'" in message


def test_good_configs_compile():
    """The unchanged configurations compile: the failures above come from the one change."""
    results = _compile_in_child({"aero": _aero_xml(), "stribeck": _stribeck_xml()})
    assert results == {"aero": None, "stribeck": None}


_CHILD_MAKEDATA = textwrap.dedent("""
    import json, sys
    import mujoco
    from finrocket_sim.nonlinear.plugins import load_plugins
    load_plugins()
    warnings = []
    mujoco.set_mju_user_warning(warnings.append)
    out = {}
    for name, (xml, index, bad) in json.load(sys.stdin).items():
        m = mujoco.MjModel.from_xml_string(xml)
        # plugin_attr: the config values in attribute order, each ended by a NUL byte
        values = m.plugin_attr.tobytes().split(b"\\0")
        at = sum(len(v) + 1 for v in values[:index])
        value = bad.encode().ljust(len(values[index]))  # trailing blanks are allowed
        m.plugin_attr[at:at + len(value)] = list(value)
        del warnings[:]
        try:
            mujoco.MjData(m)
            error = None
        except Exception as exc:
            error = type(exc).__name__
        out[name] = [error, list(warnings)]
    print(json.dumps(out))
""")


def test_refused_config_reaches_the_warning_channel_when_data_is_made():
    """A compiled model whose config is then made bad: mjData creation is refused.

    The reason goes out as a MuJoCo warning (what a host's warning handler shows) and MuJoCo
    raises its error (FatalError in Python) instead of the plugin ending the process.
    """
    aero_keys = aero_config_attributes()
    strib_keys = stribeck_config_attributes()
    models = {  # name: (model, index of the attribute to spoil, its new value)
        "aero": (_aero_xml(), aero_keys.index("body_length"), "-0.7"),
        "stribeck": (_stribeck_xml(), strib_keys.index("stribeck_velocity"), "0.1 -.1"),
    }
    path = os.pathsep.join(p for p in (_REPO, os.environ.get("PYTHONPATH")) if p)
    proc = subprocess.run([sys.executable, "-c", _CHILD_MAKEDATA], input=json.dumps(models),
                          capture_output=True, text=True, timeout=120,
                          env={**os.environ, "PYTHONPATH": path})
    assert proc.returncode == 0, f"the child process died (rc {proc.returncode}):\n{proc.stderr}"
    results = json.loads(proc.stdout)
    for name, plugin, attribute in (("aero", AERO_PLUGIN, "body_length"),
                                    ("stribeck", STRIBECK_PLUGIN, "stribeck_velocity")):
        error, warnings = results[name]
        assert error == "FatalError"
        assert any(plugin in w and f"'{attribute}'" in w for w in warnings), warnings
