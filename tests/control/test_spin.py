"""The pitch/yaw loops about a steady spin (finrocket_sim/control/spin.py, design --spin)
against independent truth: the plain design at zero spin, the symmetries of a rocket that is
the same about every roll angle, the resolver's lag in closed form, and a brute-force disk
margin of the loop design.json dumps."""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest

from finrocket_sim.cli.entry import main
from finrocket_sim.control import design, spin
from finrocket_sim.control.files import load_controller
from finrocket_sim.params import load_preset

ROOT = __import__("pathlib").Path(__file__).resolve().parents[2]
P = load_preset("paper")
DEG = math.pi / 180
RATES = (0.0, 720 * DEG, 1200 * DEG, -720 * DEG)


@pytest.fixture(scope="module")
def lqr():
    return load_controller(ROOT / "controllers" / "lqr.yaml", P)


@pytest.fixture(scope="module")
def grid(lqr):
    # a 1500-point grid (design's is 6000): the same grid on both sides of every comparison
    return design.frequency_grid(lqr.dt, 1500)


@pytest.fixture(scope="module")
def analytic(lqr, grid):
    """{(rate [deg/s], lead): entry} on the analytic plant."""
    entries = spin.spin_margins(lqr, P, "analytic", RATES, w=grid)
    return {(round(e["roll_rate_deg_s"]), e["resolver_lead"]): e for e in entries}


def test_no_spin_gives_the_plain_designs_margins(lqr, grid, analytic):
    """At 0 deg/s every rotation is by 0: R(0) and T(0) are made of cos 0, sin 0 and the
    mixing patterns' entries (+-1, 1/2, 1/4), all exact in binary, so the spin plant is the
    plain design's ZOH plant number for number. 1e-12 (relative) leaves room only for a
    different summation order of the products; the margins come out of the same functions."""
    a, b, c, _ = design.plant_model(P, "analytic", roll_mode=lqr.law.roll_mode)
    pd = design.discrete_plant(a, b, c, lqr.dt)
    k = lqr.law.lti()
    for lead in (False, True):
        e = analytic[(0, lead)]
        for ch, axis in enumerate(("pitch", "yaw")):
            plain = design.siso_margins(design.broken_loop(pd, k, ch), grid)
            for key in spin.LOOP_KEYS:
                assert e["loops"][axis][key] == pytest.approx(plain[key], rel=1e-12), key
        disk = design.disk_margin(design.broken_loop(pd, k, (0, 1)), grid)
        assert e["disk"]["alpha"] == pytest.approx(disk["alpha"], rel=1e-12)
        # with the loops decoupled, pitch and yaw delayed together is each one's margin
        # (1e-4: the interpolation of the crossover on the grid, linear in the eigenvalue
        # against siso_margins' in the FRD)
        assert e["common_delay"]["dm_ms"] == pytest.approx(e["loops"]["pitch"]["dm_ms"],
                                                           rel=1e-4)


def test_pitch_and_yaw_alike_and_a_spin_the_other_way_mirrors(lqr, grid, analytic):
    """The paper's rocket is the same about every roll angle (asymmetry ~1e-33): the pitch
    loop with yaw closed has the yaw loop's margins, and -p is the mirror image of +p
    (psi -> -psi): L(-p) = S L(p) S, S = diag(1, -1), so every margin is the same."""
    s = np.diag([1.0, -1.0])
    for lead in (False, True):
        e, m = analytic[(720, lead)], analytic[(-720, lead)]
        assert e["asymmetry"] < 1e-12
        for key in spin.LOOP_KEYS:
            # 1e-9: the same rational function evaluated through different state orders
            assert e["loops"]["pitch"][key] == pytest.approx(e["loops"]["yaw"][key], rel=1e-9)
            assert m["loops"]["pitch"][key] == pytest.approx(e["loops"]["pitch"][key],
                                                             rel=1e-9)
        assert m["disk"]["alpha"] == pytest.approx(e["disk"]["alpha"], rel=1e-9)
        lp = design.frequency_response(design.ss_from_dict(e["L_pitch_yaw"]), grid)
        lm = design.frequency_response(design.ss_from_dict(m["L_pitch_yaw"]), grid)
        np.testing.assert_allclose(lm, s @ lp @ s, rtol=0, atol=1e-9 * np.abs(lp).max())


def test_the_resolvers_lag_turns_the_loop_by_p_lag(lqr, grid, analytic):
    """Closed form. The lag enters as R(-p lag) at the plant input, so L_lag = L_lead R(-theta)
    with theta = p (delay + 1) dt = 720 deg/s x 20 ms = 14.4 deg. For the symmetric rocket
    L_lead = a I + b J commutes with R: its eigenvalues a -+ j b (the complex pitch/yaw loop
    at +-w) keep their moduli, so the crossovers stay, and turn by -+ theta: the phase lost
    (or won) at each crossover is exactly p lag."""
    theta = 720 * DEG * (lqr.law.delay + 1) * lqr.law.dt
    assert math.degrees(theta) == pytest.approx(14.4, rel=1e-12)
    lag, lead = analytic[(720, False)], analytic[(720, True)]
    assert lag["resolver_rotation_deg"] == pytest.approx(14.4, rel=1e-12)
    assert lead["resolver_rotation_deg"] == 0.0
    ll = spin.eigen_loops(design.ss_from_dict(lag["L_pitch_yaw"]), grid)
    l0 = spin.eigen_loops(design.ss_from_dict(lead["L_pitch_yaw"]), grid)
    np.testing.assert_allclose(np.abs(ll), np.abs(l0), rtol=1e-9)
    # one eigenvalue turned by -theta, the other by +theta, at every frequency (the pair
    # matched either way round: where their moduli are equal their order may swap); 1e-9
    # of the loop's size: round-off of two evaluations of the same rational function
    def misfit(angle: float) -> np.ndarray:
        err = [np.abs(ll - pair * np.exp(1j * np.array(signs) * angle)).max(axis=1)
               for pair in (l0, l0[:, ::-1]) for signs in ((-1, 1), (1, -1))]
        return np.min(err, axis=0) / np.abs(l0).max(axis=1)

    assert np.all(misfit(theta) <= 1e-9)
    # not by p delay dt (the delay alone, half of it here): that leaves 10 % at some w
    assert misfit(theta / 2).max() > 0.1
    # at the common delay margin's crossover, the delay margin moves by theta / w_c
    wc = lead["common_delay"]["wc_rad_s"]
    assert lag["common_delay"]["wc_rad_s"] == pytest.approx(wc, rel=1e-9)
    moved = abs(lag["common_delay"]["dm_ms"] - lead["common_delay"]["dm_ms"]) * 1e-3
    assert moved == pytest.approx(theta / wc, rel=1e-6)


def test_fast_spins_have_finite_figures_and_less_margin(analytic):
    """At 720 and 1200 deg/s every figure is finite and the loops stable; the disk margin
    and the margin to a delay of pitch and yaw together fall as the spin rises (the
    gyroscopic coupling splits the whirls, the resolver's lag turns the loop)."""
    for lead in (False, True):
        rows = [analytic[(r, lead)] for r in (0, 720, 1200)]
        for e in rows[1:]:
            assert e["stable"] and e["max_pole_magnitude"] < 1.0
            for axis in ("pitch", "yaw"):
                assert all(math.isfinite(e["loops"][axis][k]) for k in spin.LOOP_KEYS)
            assert all(math.isfinite(e["disk"][k]) for k in ("alpha", "gm_db", "pm_deg"))
        alpha = [e["disk"]["alpha"] for e in rows]
        dm = [e["common_delay"]["dm_ms"] for e in rows]
        assert alpha[0] > alpha[1] > alpha[2], alpha
        assert dm[0] > dm[1] > dm[2], dm
    # the lead wins disk margin back at every spin
    for r in (720, 1200):
        assert analytic[(r, True)]["disk"]["alpha"] > analytic[(r, False)]["disk"]["alpha"]


def _cli(capsys, *args):
    code = main(list(args))
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.parametrize(("spin_arg", "match"), [
    ("abc", r"'abc' is not a number"), ("-5", r"-5 deg/s is outside the range"),
    ("nan", r"nan deg/s is outside"), ("720,40000", r"40000 deg/s is outside"),
    (",", r"no roll rate"), ("inf", r"inf deg/s is outside")])
def test_bad_spin_values_are_one_line_exit_2(capsys, spin_arg, match):
    code, _, err = _cli(capsys, "design", "lqr", "--plant", "analytic", f"--spin={spin_arg}")
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and "Traceback" not in err, err
    assert re.search(match, lines[0]) and "36000 deg/s" in lines[0], lines[0]


@pytest.mark.parametrize(("extra", "match"), [
    (("--spin", "720", "--fin-zero-errors", "1,-1,-1"), r"four fin zero errors"),
    (("--spin", "720", "--fin-zero-errors", "1,-1,x,1"), r"not numbers"),
    (("--spin", "720", "--fin-zero-errors", "1,-1,-1,11"), r"from -10 to 10"),
    (("--spin", "720", "--fin-zero-errors", "1,-1,-1,nan"), r"from -10 to 10"),
    (("--fin-zero-errors", "1,-1,-1,1"), r"needs --spin")])
def test_bad_fin_zero_errors_are_one_line_exit_2(capsys, extra, match):
    code, _, err = _cli(capsys, "design", "lqr", "--plant", "analytic", *extra)
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and "Traceback" not in err, err
    assert re.search(match, lines[0]), lines[0]


def test_a_rate_whose_roll_period_is_no_whole_number_of_samples_has_no_floquet(capsys):
    # 700 deg/s at 100 Hz: a roll period of 51.43 samples, so no sampled period map; 0 deg/s
    # is not periodic at all. Both are said, not flown (no rig is built: quick).
    code, out, _ = _cli(capsys, "design", "lqr", "--plant", "analytic", "--spin", "0,700",
                        "--fin-zero-errors", "1,-1,-1,1", "--json")
    floquet = json.loads(out)["floquet"]
    assert code == 0 and [e["roll_rate_deg_s"] for e in floquet] == [pytest.approx(700.0)]
    assert "skipped" in floquet[0] and "whole number" in floquet[0]["skipped"]


def brute_force_disk_alpha(loop, w: np.ndarray, n_radius: int = 800,
                           n_angle: int = 720) -> float:
    """The balanced disk margin of a 2 x 2 loop by brute force, independent of the mu bound:
    input gains f_i = (1 + d_i / 2) / (1 - d_i / 2); for each frequency and each d_2 on a
    polar grid of the disk |d_2| <= 2, det(I + L diag(f_1, f_2)) = 0 is solved for f_1
    exactly (1 + L11 f1 + L22 f2 + det L f1 f2 = 0), and alpha = min max(|d_1|, |d_2|)."""
    radius = np.linspace(0.0, 2.0, n_radius + 1)[1:-1]  # |d| = 2 is an infinite gain
    angle = np.linspace(-math.pi, math.pi, n_angle + 1)
    d2 = (radius[:, None] * np.exp(1j * angle[None])).ravel()
    f2 = (1 + d2 / 2) / (1 - d2 / 2)
    best = math.inf
    for r in design.frequency_response(loop, w):  # one frequency at a time: memory
        f1 = -(1 + r[1, 1] * f2) / (r[0, 0] + (r[0, 0] * r[1, 1] - r[0, 1] * r[1, 0]) * f2)
        d1 = 2 * (f1 - 1) / (f1 + 1)
        best = min(best, float(np.nanmin(np.maximum(np.abs(d1), np.abs(d2)))))
    return best


@pytest.mark.slow
def test_design_spin_cli_and_the_dumped_loop_recomputed(spin_design):
    """design lqr --spin 0,720,1200 (a bare name: the shipped file; tests/conftest.py): the
    table, design.json's "spin" section and its trend figure; at 0 deg/s the plain design's
    margins in the same report; the disk margin recomputed from the dumped loop by brute
    force."""
    out, text = spin_design
    assert "roll_rate_deg_s" in text and "dm_ms" in text
    assert (out / "spin_margins.png").stat().st_size > 10_000
    report = json.loads((out / "design.json").read_text())
    section = report["spin"]
    assert section["roll_rates_deg_s"] == [0.0, 720.0, 1200.0]
    entries = section["plants"]["analytic"]
    assert [(e["roll_rate_deg_s"], e["resolver_lead"]) for e in entries] == [
        (r, lead) for r in (0.0, 720.0, 1200.0) for lead in (False, True)]
    plain = report["plants"]["analytic"]["loops"]
    for axis in ("pitch", "yaw"):
        for key in spin.LOOP_KEYS:  # exact rotations by 0 (test above); 1e-12: rounding
            assert entries[0]["loops"][axis][key] == pytest.approx(plain[axis][key],
                                                                   rel=1e-12)
    for e in entries[2:]:
        loop = design.ss_from_dict(e["L_pitch_yaw"])
        w0 = e["disk"]["w_rad_s"]
        w = np.linspace(0.8 * w0, 1.25 * w0, 91)  # around the worst frequency
        # the polar grid's radial step is 2.5e-3 (about 0.3 % of alpha) and its angular
        # step 0.5 deg; the frequency step 0.5 % of a smooth minimum: 1 %
        assert brute_force_disk_alpha(loop, w) == pytest.approx(e["disk"]["alpha"], rel=1e-2)
        # and nowhere on a wide grid is the disk smaller (a coarser polar grid: 2 %)
        wide = design.frequency_grid(loop.dt, 300)
        assert brute_force_disk_alpha(loop, wide, 200, 180) >= e["disk"]["alpha"] * (1 - 2e-2)


def test_an_unstable_spin_says_so_first_and_shows_no_margins(lqr, capsys):
    """At 3000 deg/s the LQR's loop on the analytic plant is unstable (a pole at |z| 1.004):
    the table says UNSTABLE before any figure and prints no margins for it; the JSON keeps
    the keys with nulls. 720 deg/s beside it keeps its figures."""
    from finrocket_sim.cli.design import print_spin_table

    w = design.frequency_grid(lqr.dt, 300)  # the loops' figures are not what is tested
    entries = spin.spin_margins(lqr, P, "analytic", (720 * DEG, 3000 * DEG), leads=(False,),
                                w=w)
    bad = entries[1]
    assert not bad["stable"] and bad["max_pole_magnitude"] > 1.0
    assert bad["disk"] == dict.fromkeys(("alpha", "gm_db", "pm_deg", "w_rad_s"))
    assert all(v is None for m in bad["loops"].values() for v in m.values())
    assert bad["common_delay"]["dm_ms"] is None
    print_spin_table({"resolver_lag_s": spin.resolver_lag(lqr), "plants": {"analytic": entries}})
    lines = capsys.readouterr().out.splitlines()
    first = next(i for i, line in enumerate(lines) if "UNSTABLE" in line)
    header = next(i for i, line in enumerate(lines) if "roll_rate_deg_s" in line)
    assert first < header and "3000 deg/s" in lines[first]
    rows = [line.split() for line in lines if line.split()[:2] == ["analytic", "3000"]]
    assert rows and all("-" in r for r in rows)  # no number where a margin would be
    assert all("unstable" in " ".join(r) or r[5] == "-" for r in rows)
    good = [line.split() for line in lines if line.split()[:2] == ["analytic", "720"]]
    assert good and all("-" not in r for r in good)


def test_resolver_lead_is_read_from_the_file_and_needs_resolve_roll():
    from finrocket_sim.control.files import controller_from_dict
    from finrocket_sim.control.interface import ControllerError
    from finrocket_sim.core.yamlio import read_yaml

    raw = read_yaml(ROOT / "controllers" / "lqr.yaml")
    plain = controller_from_dict(raw, params=P)
    led = controller_from_dict({**raw, "resolver_lead": True}, params=P)
    assert not plain.resolver_lead and plain.resolver_lead_s == 0.0
    # (delay + 1) periods: 2 x 10 ms for the shipped file
    assert led.resolver_lead and led.resolver_lead_s == pytest.approx(0.02, rel=1e-12)
    with pytest.raises(ControllerError, match="resolver_lead.*resolve_roll"):
        controller_from_dict({**raw, "resolver_lead": True, "resolve_roll": False}, params=P)
    # the lead turns the command by phidot x lag: a measurement spinning at 10 rad/s
    meas = np.array([0.3, 0.0, 0.0, 10.0, 0.0, 0.0])
    plain.update(meas, {"theta": 0.1})
    led.update(meas, {"theta": 0.1})
    assert plain.last["roll"][0] == pytest.approx(0.3, abs=1e-15)
    assert led.last["roll"][0] == pytest.approx(0.3 + 10.0 * 0.02, rel=1e-12)
