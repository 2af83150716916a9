"""Stability analysis of the paper's channels: margins, step information, Bode, Nyquist.

The paper's convention, read from Sec. IV:

- The pitch/yaw step converges opposite to its input (negative DC gain) and the paper
  says the input has to be inverted for the Bode analysis. Phase margin, its crossover
  frequency and the delay margin are therefore those of the *inverted* channel -G(s):
  PM = 180 deg + angle(-G(j w_c)) at every gain crossover |G(j w_c)| = 1; the smallest
  is reported (pitch crosses 0 dB twice, near 0.85 and 3.87 rad/s; MATLAB's `margin`
  reports the smaller margin too). DM = PM [rad] / w_c at that crossover.
- "GM 0.807 dB at a phase crossover of 180 deg" is the gain margin of the channel *as it
  is*: G has phase -180 deg at DC (negative DC gain), its phase crossover, and
  GM = -20 log10 |G(0)|. The inverted pitch channel would have an infinite gain margin.
  Phase crossovers are searched on the whole axis including w = 0 (and, for a discrete
  system, the Nyquist frequency pi/dt). Roll as it is never reaches -180 deg: no GM.

How they are computed, without python-control: importing it costs 1.2-1.4 s (it loads
scipy.signal and matplotlib), three times the rest of ``finrocket-sim analyze --json``
(docs/performance.md, section 5), so the margins, poles and step information run on
plain numpy (finrocket_sim/linear/rational.py) and python-control stays the independent
reference of the tests and the tool of the plots. The crossover frequencies of G are
the real roots of polynomials in w, as python-control's ``stability_margins`` finds them
(no frequency grid); a Newton step on the pole/zero form polishes them, and the convention
above is applied to the response there. A discrete system is taken to the w-plane
v = (z - 1)/(z + 1), where the unit circle is the imaginary axis (polynomials in z lose a
sampled loop's crossovers to round-off, python-control then falls back to a grid): it is
evaluated on the unit circle with its own dt, its crossovers below the Nyquist frequency,
DM = PM/w_c (reported in ms). The DC value is the zero-frequency limit of the transfer function
(poles and zeros at s = 0, or z = 1, cancelled), so it does not depend on the realization.

Step information is `finrocket_sim.core.step_figures.step_figures` with python-control's
``step_info`` conventions (first-sample crossings, the last sample as the final value) on
the exact zero-order-hold response of a 1 ms grid (`step_samples`).
tests/linear/test_margins.py and test_analysis.py hold every figure to python-control's
``stability_margins``, ``step_response`` and ``step_info`` on the same systems.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING

import numpy as np

from finrocket_sim.core.step_figures import step_figures
from finrocket_sim.linear.discrete import zoh
from finrocket_sim.linear.model import CHANNELS, LinearModel, SisoChannel
from finrocket_sim.linear.rational import crossover_estimates, limit, polish, rational, response

if TYPE_CHECKING:
    import control


@dataclass(frozen=True)
class Margins:
    """Margins of one channel with the paper's convention (see module docstring)."""

    pm_deg: float | None  # phase margin of -G [deg]
    wc_rad_s: float | None  # gain crossover of that margin [rad/s]
    dm_ms: float | None  # delay margin PM/w_c [ms]
    gm_db: float | None  # gain margin of G as it is [dB]; None: no phase crossover
    wpc_rad_s: float | None  # phase crossover of the gain margin [rad/s]
    crossovers_rad_s: tuple  # every gain crossover of -G [rad/s]
    pms_deg: tuple  # phase margin at each crossover [deg]

    def as_dict(self) -> dict:
        return asdict(self)


def margins(g: SisoChannel | control.StateSpace | control.TransferFunction) -> Margins:
    """Margins of a SISO channel G with the paper's convention (module docstring).

    Continuous or discrete (dt from g): our SisoChannel or a python-control system.
    """
    r = rational(g)
    wgc, w180 = crossover_estimates(r)
    nyquist = math.inf if r.dt is None else math.pi / r.dt

    # gain crossovers |G| = 1, the same for -G; phase margin of -G there
    polished = (polish(r, float(w), gain=True) for w in wgc if 0 < w < nyquist)
    cross = []
    for w in sorted(w for w in polished if w is not None):
        if not cross or w > cross[-1] * (1 + 1e-9):  # a double root found twice
            cross.append(w)
    pms = [float(np.angle(-response(r, w)[0], deg=True)) % 360.0 - 180.0 for w in cross]
    if pms:
        # the smallest (signed) margin, as MATLAB's margin; python-control takes min |PM|
        k = int(np.argmin(pms))
        pm, wc = pms[k], cross[k]
        dm = math.radians(pm) / wc * 1e3 if pm > 0 else 0.0
    else:
        pm = wc = dm = None

    # phase crossovers of G as it is: Im G = 0 with Re G < 0
    gms = []
    # DC and, discrete, Nyquist: the zero-frequency limit (an integrator makes G(0)
    # infinite) and G(-1), outside the open interval the estimates cover
    ends = [(0.0, 0.0 if r.dt is None else 1.0)] + ([] if r.dt is None else [(nyquist, -1.0)])
    for w_end, x0 in ends:
        g_end = limit(r, x0)
        if math.isfinite(g_end) and g_end < 0:
            gms.append((w_end, -20 * math.log10(-g_end)))
    for w in w180:
        if not 0 < w < nyquist:
            continue
        wp = polish(r, float(w), gain=False)
        if wp is None:
            continue
        val = response(r, wp)[0]
        if val.real < 0:  # |G| = 0 (a zero on the axis) has no phase: not a crossover
            gms.append((wp, -20 * math.log10(abs(val))))
    if gms:
        wpc, gm = min(gms, key=lambda t: abs(t[1]))
    else:
        wpc = gm = None
    return Margins(pm_deg=pm, wc_rad_s=wc, dm_ms=dm, gm_db=gm, wpc_rad_s=wpc,
                   crossovers_rad_s=tuple(cross), pms_deg=tuple(pms))


def _dc_gain(sys) -> float:
    """G(0) (continuous) or G(1) (discrete): the zero-frequency limit, +-inf with an
    integrator, independent of the realization."""
    r = rational(sys)
    return limit(r, 0.0 if r.dt is None else 1.0)


def _freqresp(sys, w: np.ndarray) -> np.ndarray:
    """Complex response of a SISO system at w [rad/s] (on the unit circle if discrete)."""
    import control  # plots only: the margins and step information do without it

    if isinstance(sys, SisoChannel):
        sys = sys.ss()
    return np.asarray(control.frequency_response(sys, w).complex).ravel()


def channel_margins(model: LinearModel) -> dict[str, Margins]:
    """Margins of the pitch, yaw and roll channels (angle outputs)."""
    return {axis: margins(model.siso_channel(axis)) for axis in CHANNELS}


@dataclass(frozen=True)
class StepInformation:
    """Step response of a channel to a unit input (1 rad on the fin pattern)."""

    axis: str
    output: str
    dc_gain: float  # [rad per rad] (angle) or [rad/s per rad] (roll rate)
    peak: float
    peak_time_s: float
    overshoot_pct: float
    rise_time_s: float
    settling_time_s: float  # 2 % band, python-control's definition; NaN: not settled


def step_samples(ch: SisoChannel, t: np.ndarray) -> np.ndarray:
    """Unit step response from rest of a continuous channel on an even grid t [s] (t[0] = 0):
    exact for the held input, x_{k+1} = Ad x_k + Bd with the zero-order hold over the step.

    The recursion is run by doubling, x_{k+L} = Ad^L x_k + x_L (x from rest is the sum of
    Ad^i Bd): 16 array passes for 45 000 samples instead of a Python loop over them.
    """
    n = len(t)
    step = (t[-1] - t[0]) / (n - 1)  # python-control's step for the same grid
    ad, bd = zoh(np.asarray(ch.A, dtype=float), np.asarray(ch.B, dtype=float), step)
    bd = bd[:, 0]
    x = np.zeros((1, ad.shape[0]))
    power = ad  # Ad^L, L = len(x)
    while len(x) < n:
        x_l = ad @ x[-1] + bd
        x = np.vstack([x, x @ power.T + x_l])
        power = power @ power
    return x[:n] @ np.asarray(ch.C, dtype=float)[0] + float(np.asarray(ch.D)[0, 0])


def step_information(model: LinearModel) -> dict[str, StepInformation]:
    """Step information: pitch and yaw angles; roll *rate* (the roll angle diverges)."""
    out = {}
    for axis in CHANNELS:
        output = "rate" if axis == "roll" else "angle"
        ch = model.siso_channel(axis, output=output)
        # a 1 ms grid over 8 slowest time constants: python-control's own grid (~0.09 s
        # here) puts the peak 0.25 % low and the rise time 0.05 s off
        t_end = 8.0 / min(abs(np.linalg.eigvals(ch.A).real))
        t = np.arange(0.0, t_end, 1e-3)
        f = step_figures(t, step_samples(ch, t), final="last", crossing="first_sample")
        dc = _dc_gain(ch)
        peak = abs(f.peak) if dc >= 0 else -abs(f.peak)  # python-control's |peak|, signed as G(0)
        out[axis] = StepInformation(axis=axis, output=output, dc_gain=dc, peak=peak,
                                    peak_time_s=f.peak_time_s, overshoot_pct=f.overshoot_pct,
                                    rise_time_s=f.rise_time_s,
                                    settling_time_s=f.settling_time_s)
    return out


def step_response(model: LinearModel, axis: str, *, t_end: float = 20.0, n: int = 2001,
                  output: str = "angle") -> tuple[np.ndarray, np.ndarray]:
    """Unit step response (t [s], y [rad or rad/s per rad of input]) of a channel."""
    t = np.linspace(0.0, t_end, n)
    return t, step_samples(model.siso_channel(axis, output=output), t)


def bode_data(g, w: np.ndarray | None = None, *, invert: bool = False):
    """(w [rad/s], magnitude [dB], phase [deg], unwrapped) of G, or of -G with invert.
    g: a SisoChannel or a python-control system."""
    w = np.logspace(-2, 2, 800) if w is None else np.asarray(w)
    resp = _freqresp(g, w) * (-1 if invert else 1)
    return w, 20 * np.log10(np.abs(resp)), np.degrees(np.unwrap(np.angle(resp)))


def nyquist_data(g, w: np.ndarray | None = None, *, invert: bool = False):
    """(w [rad/s], Re, Im) of G(j w) (or -G) for w > 0; mirror it for w < 0."""
    w = np.logspace(-2, 2, 800) if w is None else np.asarray(w)
    resp = _freqresp(g, w) * (-1 if invert else 1)
    return w, resp.real, resp.imag


def poles(model: LinearModel) -> dict[str, np.ndarray]:
    """Poles of each reduced channel [1/s]."""
    return {axis: np.linalg.eigvals(model.siso_channel(axis).A) for axis in CHANNELS}
