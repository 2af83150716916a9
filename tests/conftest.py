"""Shared helpers: the paper preset as a mutable document, presets written to tmp files, and
one spinning-rocket design run shared by the tests that read it."""

from __future__ import annotations

import contextlib
import copy
import io
import resource
import time

import pytest
import yaml

from finrocket_sim.params import params_from_dict, preset_path


def paper_doc() -> dict:
    """The shipped paper preset as a fresh, mutable mapping."""
    return copy.deepcopy(yaml.safe_load(preset_path("paper").read_text()))


def set_value(doc: dict, dotted: str, value) -> dict:
    """Set doc[a][b]['value'] (or a plain setting) for a dotted key path; returns doc."""
    *path, last = dotted.split(".")
    node = doc
    for k in path:
        node = node[k]
    if isinstance(node.get(last), dict) and "value" in node[last]:
        node[last]["value"] = value
    else:
        node[last] = value
    return doc


def params_with(changes: dict, *, recentre: bool = False):
    """Paper parameters with some values changed: params_with({"air.speed": 20.0}).

    recentre: after a geometry change, re-solve the nose ballast mass so that the CM is
    on the pivot again (the loader insists on it).
    """
    doc = paper_doc()
    for k, v in changes.items():
        set_value(doc, k, v)
    if recentre:
        set_value(doc, "parts.ballast_mass", 1e-9)
        p = params_from_dict(doc, source="<test>", check=False)
        moment = p.cm[0] * p.mass
        set_value(doc, "parts.ballast_mass", 1e-9 - moment / p.parts.ballast_x)
    return params_from_dict(doc, source="<test>")


@pytest.fixture
def write_preset(tmp_path):
    def _write(doc, name="preset.yaml"):
        path = tmp_path / name
        path.write_text(yaml.safe_dump(doc, sort_keys=False))
        return path

    return _write


# -- what a bad input or a fault may cost ------------------------------------------------
#: a refusal or a fault ends the command well before this; the bound is the one the
#: project promises for every class of bad input (docs/reliability.md), far above the
#: seconds these cases take, so load on the machine cannot reach it
TRUST_WALL_S = 60.0
TRUST_PEAK_BYTES = 1.5e9


def _peak_rss_bytes() -> int:
    """This process's resident high-water mark (Linux /proc; 0 elsewhere)."""
    try:
        with open("/proc/self/status", encoding="ascii") as f:
            for line in f:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return 0


@pytest.fixture
def within_trust_bounds():
    """The case ends within TRUST_WALL_S and neither this process nor a command it started
    passes TRUST_PEAK_BYTES while it runs. The high-water mark is reset first (writing 5 to
    /proc/self/clear_refs), so it is this case's peak; where it cannot be reset the
    process's whole-life peak stands in, which can only be larger."""
    try:
        with open("/proc/self/clear_refs", "w", encoding="ascii") as f:
            f.write("5")
    except OSError:
        pass
    children_before = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    t0 = time.monotonic()
    yield
    wall = time.monotonic() - t0
    assert wall < TRUST_WALL_S, f"{wall:.1f} s"
    assert _peak_rss_bytes() < TRUST_PEAK_BYTES, _peak_rss_bytes()
    # the largest child waited for: counted only when one of this case's children raised it
    children = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    if children > children_before:
        assert children * 1024 < TRUST_PEAK_BYTES, children * 1024


@pytest.fixture(scope="session")
def spin_design(tmp_path_factory):
    """(folder, what it printed) of ``design lqr --plant analytic --spin 0,720,1200`` (a
    bare name: the shipped file), run once for the tests that read its table, design.json
    and report page: about 10 s idle."""
    from finrocket_sim.cli.entry import main

    out = tmp_path_factory.mktemp("spin_design") / "d"
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        code = main(["design", "lqr", "--plant", "analytic", "--spin", "0,720,1200",
                     "--out", str(out)])
    assert code == 0
    return out, printed.getvalue()
