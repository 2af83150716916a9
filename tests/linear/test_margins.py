"""Stability margins against python-control's own margin test suite and the paper.

The reference cases are those of python-control's test file control/tests/margin_test.py
(its `tsys` fixture, the "tricky systems" of Bavafi-Toosi's note on gain and phase margins,
the phase-crossover cases and the discrete-time cases), with the expected values printed
there. Our margins() has the paper's convention (phase and delay margins of -G, gain
margin of G as it is), so for a loop L the phase margin and its crossover are those of
margins(-L) and the gain margin and its phase crossover those of margins(L).
"""

from __future__ import annotations

import math
import warnings

import control
import numpy as np
import pytest

from finrocket_sim.linear import analysis
from finrocket_sim.linear.model import linear_model
from finrocket_sim.linear.rational import crossover_estimates, polish, rational, response
from finrocket_sim.params import load_preset, paper

s = control.tf("s")
inf, nan = math.inf, math.nan


def _db(gm_abs: float) -> float:
    return 20 * math.log10(gm_abs)


def _loop_margins(loop):
    """(GM [abs], PM [deg], w_pc, w_gc) of a loop L in python-control's sense, from ours."""
    phase = analysis.margins(-loop)
    gain = analysis.margins(loop)
    gm = inf if gain.gm_db is None else 10 ** (gain.gm_db / 20)
    wpc = nan if gain.wpc_rad_s is None else gain.wpc_rad_s
    pm = inf if phase.pm_deg is None else phase.pm_deg
    wgc = nan if phase.wc_rad_s is None else phase.wc_rad_s
    return gm, pm, wpc, wgc


# margin_test.py's `tsys` fixture: (loop, (GM, PM, w_pc, w_gc) of stability_margins,
# every phase margin and gain crossover of its returnall output). Its values are printed
# to 4 decimals and compared there within atol 1.5e-2 (one, 134.7359, is 3e-3 off
# python-control's own 134.7326), so the printed values are checked within that atol and
# python-control's live results, the same roots, to round-off.
TSYS = [
    ("no crossovers", control.tf([1, 2], [1, 2, 3]), (inf, inf, nan, nan), [], []),
    ("third order", control.tf([1], [1, 2, 3, 4]), (2.0, inf, 1.7321, nan), [], []),
    ("unstable ss", control.ss([[1.0, 4.0], [3.0, 2.0]], [[1.0], [-4.0]], [[1.0, 0.0]],
                               [[0.0]]),
     (inf, 147.0743, nan, 2.5483), [147.0743], [2.5483]),
    ("three gain crossovers",
     (8.75 * (4 * s**2 + 0.4 * s + 1)) / ((100 * s + 1) * (s**2 + 0.22 * s + 1))
     / (s**2 / 10.0**2 + 2 * 0.04 * s / 10.0 + 1),
     (2.2716, 97.5941, 10.0053, 0.0850), [97.5941, -157.7844, 134.7359],
     [0.0850, 0.9373, 1.0919]),
    ("first order", 1 / (1 + s), (inf, inf, nan, nan), [], []),
    ("lead", 3 * (10 + s) / (2 + s), (inf, inf, nan, nan), [], []),
    ("non-minimum phase", 0.01 * (10 - s) / (2 + s) / (1 + s), (300.0, inf, 5.6569, nan),
     [], []),
]


@pytest.mark.parametrize("name,loop,ref,pms,wgcs", TSYS, ids=[c[0] for c in TSYS])
def test_python_control_tsys_cases(name, loop, ref, pms, wgcs):
    gm, pm, wpc, wgc = _loop_margins(loop)
    phase = analysis.margins(-loop)
    # every crossover and its margin, as python-control's returnall lists them
    np.testing.assert_allclose(phase.crossovers_rad_s, wgcs, atol=1.5e-2)
    np.testing.assert_allclose(phase.pms_deg, pms, atol=1.5e-2)
    live = control.stability_margins(loop, returnall=True)
    np.testing.assert_allclose(phase.crossovers_rad_s, live[4], rtol=1e-12)
    np.testing.assert_allclose(phase.pms_deg, live[1], atol=1e-9)  # deg, round-off
    if len(pms) > 1:
        # several crossovers: ours is the smallest signed margin (MATLAB's margin, the
        # paper's convention); python-control reports the smallest |PM| (97.59 here)
        assert pm == min(phase.pms_deg)
        assert wgc == phase.crossovers_rad_s[int(np.argmin(phase.pms_deg))]
        ref = (ref[0], pm, ref[2], wgc)
    np.testing.assert_allclose((gm, pm, wpc, wgc), ref, atol=1.5e-2)
    live_one = np.array(control.stability_margins(loop))[[0, 1, 3, 4]]
    np.testing.assert_allclose((gm, wpc), live_one[[0, 2]], rtol=1e-12)


# margin_test.py's "tricky systems" (test_zmore_margin): loop, gain K, expected
# (GM, PM, w_pc, w_gc) of python-control's margin() and that test's tolerance
EX21 = (0.002 * (s + 0.02) * (s + 0.05) * (s + 5) * (s + 10)
        / ((s - 0.0005) * (s + 0.0001) * (s + 0.01) * (s + 0.2) * (s + 1) * (s + 100) ** 2))
ZMORE = [
    ("typem1 K=2", s / (s + 1), 2.0, (inf, -120.0007, nan, 0.5774), 1.5e-3),
    ("type0 K=0.8", 1 / (s + 1) ** 3, 0.8, (10.0014, inf, 1.7322, nan), 1.5e-3),
    ("type0 K=2", 1 / (s + 1) ** 3, 2.0, (4.000, 67.6058, 1.7322, 0.7663), 1e-2),
    ("type1", (s + 0.1) / s / (s + 1), 1.0, (inf, 144.9032, nan, 0.3162), 1e-4),
    ("type2", (s + 0.1) / s**2 / (s + 1), 1.0, (inf, 44.4594, nan, 0.7907), 1e-4),
    ("type3", (s + 0.1) * (s + 0.1) / s**3 / (s + 1), 1.0, (0.0626, 37.1748, 0.1119, 0.7951),
     1.5e-3),
    ("example21 K=1", EX21, 1.0, (0.0100, -14.5640, 0.0, 0.0022), 1e-2),
    ("example21 K=1000", EX21, 1000.0, (0.1793, 22.5215, 0.0243, 0.0630), 1e-2),
    ("example21 K=5000", EX21, 5000.0, (4.5596, 21.2101, 0.4385, 0.1868), 1.5e-3),
]


@pytest.mark.parametrize("name,loop,k,ref,atol", ZMORE, ids=[c[0] for c in ZMORE])
def test_python_control_tricky_systems(name, loop, k, ref, atol):
    # atol: the tolerance python-control's test uses for the printed 4-decimal values
    np.testing.assert_allclose(_loop_margins(k * loop), ref, atol=atol)


def test_example21_all_phase_crossovers_and_dc():
    # test_zmore_stability_margins: GM at w = 0, 0.0243, 0.4385, 6.864, 84.93 is 0.01,
    # 179.3, 2.28e4, 1.59e7, 7.25e8; the smallest |GM dB| is the DC one, -40 dB
    m = analysis.margins(EX21)
    assert m.wpc_rad_s == 0.0
    assert m.gm_db == pytest.approx(_db(0.01), abs=1e-9)  # L(0) = -100 exactly
    assert analysis.margins(-EX21).pm_deg == pytest.approx(-14.5640, abs=1e-3)


# test_phase_crossover_frequencies: loop, the phase crossovers and L there; the gain
# margin is the one with L < 0 (L(0) > 0 or infinite is no crossover for it)
PHASE_CROSS = [
    (control.tf([1], [1, 2, 3, 4]), 1.7325, -0.5),
    (control.tf([2], [1, 3, 3, 1]), 1.732, -0.25),
    (control.tf(np.array([3, 11, 3]) * 1e-4, [1.0, -2.7145, 2.4562, -0.7408], 0.1), 1.6235,
     -0.28598),
    (control.tf([200.0], [1.0, 21.0, 20.0, 0.0]), 4.47213595, -0.47619048),
]


@pytest.mark.parametrize("loop,w_ref,l_ref", PHASE_CROSS)
def test_python_control_phase_crossovers(loop, w_ref, l_ref):
    m = analysis.margins(loop)
    assert m.wpc_rad_s == pytest.approx(w_ref, abs=1.5e-3)  # the test's atol
    assert 10 ** (-m.gm_db / 20) == pytest.approx(-l_ref, abs=1.5e-3)


def test_no_phase_crossover_of_a_first_order_lag():
    # the other phase-crossover case: 1/(s+1) only has phase 0 at DC
    assert analysis.margins(control.tf([1], [1, 1])).gm_db is None


# test_stability_margins_discrete: a continuous loop sampled with zoh at dt, expected
# (GM, PM, w_pc, w_gc) and the test's rtol (python-control falls back to a frequency grid
# on three of them; ours are polished roots on the unit circle)
DISCRETE = [
    ("gh-465", ([2], [1, 3, 2, 0]), 1e-2, (2.955761, 32.398492, 1.403725, 0.749367), 1e-5),
    ("2/(s+1)^3", ([2], [1, 3, 3, 1]), 0.1, (3.4927, 65.4212, 1.6283, 0.76625), 1e-4),
    ("gh-523 a", ([1.1 * 4 * np.pi**2], [1, 2 * 0.2 * 2 * np.pi, 4 * np.pi**2]), 0.05,
     (2.3842, 18.161, 11.712, 8.7478), 1e-4),
    ("gh-523 b", ([5e4], [1.0, 101.0, 10101.0, 10100.0, 10000.0]), 1e-3,
     (18.8766, 26.3564, 9.76358, 2.32933), 1e-5),
]


@pytest.mark.parametrize("name,tfargs,dt,ref,rtol", DISCRETE, ids=[c[0] for c in DISCRETE])
def test_python_control_discrete_cases(name, tfargs, dt, ref, rtol):
    loop = control.tf(*tfargs).sample(dt)
    np.testing.assert_allclose(_loop_margins(loop), ref, rtol=rtol)
    # the delay margin is PM/w_c in seconds, from the discrete phase
    m = analysis.margins(-loop)
    assert m.dm_ms == pytest.approx(math.radians(m.pm_deg) / m.wc_rad_s * 1e3, rel=1e-15)


# ---- the three ways the previous grid search failed ------------------------------------

def test_crossover_exactly_on_a_grid_point():
    # -(-1/s) = 1/s crosses 0 dB at exactly 1 rad/s with PM 90 deg
    m = analysis.margins(control.ss(-1 / s))
    assert m.wc_rad_s == pytest.approx(1.0, rel=1e-14)
    assert m.pm_deg == pytest.approx(90.0, abs=1e-12)
    # 1/(s(s+1)^2): phase -180 deg at exactly 1 rad/s where |L| = 1/2: GM 6.02 dB
    m = analysis.margins(1 / (s * (s + 1) ** 2))
    assert m.wpc_rad_s == pytest.approx(1.0, rel=1e-14)
    assert m.gm_db == pytest.approx(_db(2.0), rel=1e-13)


def test_dc_gain_does_not_depend_on_the_realization():
    # example21 has L(0) = -100; its state-space realization has cond(A) = 2.6e14, which
    # the previous condition-number test took for an integrator
    for loop in (EX21, control.ss(EX21)):
        m = analysis.margins(loop)
        assert m.wpc_rad_s == 0.0
        assert m.gm_db == pytest.approx(-40.0, abs=1e-9)  # the ss round trip: ~5e-14 dB


def test_discrete_system_uses_its_sample_time():
    cont = control.tf([2], [1, 3, 2, 0])
    for dt in (1e-2, 0.1):
        disc = analysis.margins(-cont.sample(dt))
        # wc below the Nyquist frequency and the margin of the sampled loop, which loses
        # phase to the hold (about w dt / 2): not the continuous loop's margin
        assert disc.wc_rad_s < math.pi / dt
        gm, pm, _, _, wgc, _ = control.stability_margins(cont.sample(dt), method="frd")
        assert disc.pm_deg == pytest.approx(pm, abs=1e-3)  # python-control's grid: ~1e-4
        assert disc.pm_deg < analysis.margins(-cont).pm_deg - 0.2
    # the same discrete state space, not its transfer function
    m = analysis.margins(control.ss(-cont.sample(0.1)))
    assert m.pm_deg == pytest.approx(analysis.margins(-cont.sample(0.1)).pm_deg, abs=1e-9)


# ---- the paper's channels --------------------------------------------------------------

@pytest.fixture(scope="module")
def model():
    return linear_model(load_preset("paper"))


@pytest.mark.parametrize("axis", ["pitch", "yaw", "roll"])
def test_paper_channels(model, axis):
    m = analysis.margins(model.channel(axis))
    ref = paper.MARGINS[axis]
    # the paper's printed values, to their last printed digit
    assert m.pm_deg == pytest.approx(ref["pm_deg"], abs=0.005)
    assert m.wc_rad_s == pytest.approx(ref["wc_rad_s"], abs=0.005)
    if ref["gm_db"] is not None:
        assert m.gm_db == pytest.approx(ref["gm_db"], abs=0.0005)
    else:  # the paper prints no gain margin for roll: its loop has no phase crossover
        assert m.gm_db is None and m.wpc_rad_s is None
    # the paper's DM is 0.7 % above PM/w_c of its own PM and w_c (76.8 vs 76.2 ms)
    assert m.dm_ms == pytest.approx(ref["dm_ms"], rel=0.01)
    assert m.dm_ms == pytest.approx(math.radians(ref["pm_deg"]) / ref["wc_rad_s"] * 1e3,
                                    rel=1e-3)


def test_paper_channels_agree_with_python_control(model):
    for axis in ("pitch", "roll"):
        g = model.channel(axis)
        _, pms, _, _, wgcs, _ = control.stability_margins(-g, returnall=True)
        m = analysis.margins(g)
        # same roots, ours polished by Newton: round-off apart
        np.testing.assert_allclose(m.crossovers_rad_s, np.sort(wgcs), rtol=1e-12)
        np.testing.assert_allclose(m.pms_deg, np.asarray(pms)[np.argsort(wgcs)], atol=1e-10)


# ---- every crossover against python-control's stability_margins ------------------------
# margins() finds its crossovers itself (finrocket_sim/linear/rational.py) so that the
# analysis need not import python-control; python-control is the truth for all of them.

CONTINUOUS = ([(c[0], c[1]) for c in TSYS] + [(c[0], c[2] * c[1]) for c in ZMORE]
              + [(f"phase crossover {k}", c[0]) for k, c in enumerate(PHASE_CROSS)
                 if c[0].isctime()])


def _python_control_margins(loop):
    """(every gain crossover, every PM [deg], every phase crossover with L < 0 and finite
    GM, chosen (w_pc, GM [dB]) with the DC limit included) of python-control's
    stability_margins (polynomial method; epsw: only w > 0, the DC value is dcgain)."""
    gm, pm, _, w180, wc, _ = control.stability_margins(loop, returnall=True, epsw=1e-300)
    order = np.argsort(wc)
    finite = np.isfinite(gm)
    gms = [(float(w), _db(float(g))) for w, g in zip(w180[finite], gm[finite], strict=True)]
    dc = float(np.real(control.dcgain(loop)))
    if math.isfinite(dc) and dc < 0:
        gms.append((0.0, -_db(-dc)))
    chosen = min(gms, key=lambda t: abs(t[1])) if gms else (None, None)
    return np.asarray(wc)[order], np.asarray(pm)[order], np.sort(w180[finite]), chosen


@pytest.mark.parametrize("name,loop", CONTINUOUS, ids=[c[0] for c in CONTINUOUS])
def test_every_crossover_is_python_controls(name, loop):
    wc, pm, w180, (wpc, gm_db) = _python_control_margins(loop)
    phase = analysis.margins(-loop)
    # the same polynomial roots, ours polished by Newton on the pole/zero form: they agree
    # to 5e-15 here; 1e-12 is round-off of python-control's unpolished roots
    np.testing.assert_allclose(phase.crossovers_rad_s, wc, rtol=1e-12)
    np.testing.assert_allclose(phase.pms_deg, pm, atol=1e-9)  # deg: the same round-off
    r = rational(loop)
    ours_180 = [w for w in (polish(r, float(x), gain=False) for x in crossover_estimates(r)[1])
                if w is not None and response(r, w)[0].real < 0]
    np.testing.assert_allclose(np.sort(ours_180), w180, rtol=1e-12)
    gain = analysis.margins(loop)
    if wpc is None:
        assert gain.gm_db is None and gain.wpc_rad_s is None
    else:
        assert gain.wpc_rad_s == pytest.approx(wpc, rel=1e-12, abs=1e-300)
        assert gain.gm_db == pytest.approx(gm_db, rel=1e-12, abs=1e-12)  # dB: round-off


@pytest.mark.parametrize("axis", ["pitch", "yaw", "roll"])
@pytest.mark.parametrize("output", ["angle", "rate"])
def test_paper_channels_crossovers_are_python_controls(model, axis, output):
    ours = model.siso_channel(axis, output=output)
    test_every_crossover_is_python_controls(axis, model.channel(axis, output=output))
    # our numpy channel and python-control's StateSpace of it give the same numbers
    assert analysis.margins(ours) == analysis.margins(model.channel(axis, output=output))


@pytest.mark.parametrize("name,tfargs,dt,ref,rtol", DISCRETE, ids=[c[0] for c in DISCRETE])
def test_discrete_crossovers_are_python_controls(name, tfargs, dt, ref, rtol):
    loop = control.tf(*tfargs).sample(dt)
    # python-control's frequency-grid method (its own fallback on three of these four):
    # brentq on a smooth interpolation of its grid, ~1e-8 relative of the roots
    gm, pm, _, w180, wc, _ = control.stability_margins(loop, returnall=True, method="frd")
    phase, gain = analysis.margins(-loop), analysis.margins(loop)
    np.testing.assert_allclose(phase.crossovers_rad_s, np.sort(wc), rtol=1e-6)
    np.testing.assert_allclose(phase.pms_deg, np.asarray(pm)[np.argsort(wc)], atol=1e-5)
    k = int(np.argmin(np.abs(np.log(gm))))
    assert gain.wpc_rad_s == pytest.approx(w180[k], rel=1e-6)
    assert gain.gm_db == pytest.approx(_db(gm[k]), rel=1e-6)
    # where python-control trusts its polynomials in z (no fallback warning), to round-off
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        try:
            gm, pm, _, w180, wc, _ = control.stability_margins(loop, returnall=True,
                                                               method="best")
        except UserWarning:
            return
    np.testing.assert_allclose(phase.crossovers_rad_s, np.sort(wc), rtol=1e-9)
    assert gain.wpc_rad_s == pytest.approx(w180[int(np.argmin(np.abs(np.log(gm))))], rel=1e-9)
