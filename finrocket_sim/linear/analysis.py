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
  Phase crossovers are searched on the whole axis including w = 0 (python-control's
  `stability_margins` misses the DC one). Roll as it is never reaches -180 deg: no GM.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import control
import numpy as np
from scipy.optimize import brentq

from finrocket_sim.linear.model import CHANNELS, LinearModel

_W_GRID = np.logspace(-4, 4, 40001)  # rad/s: fine enough to bracket every crossover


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


def _freqresp(sys: control.StateSpace, w: np.ndarray) -> np.ndarray:
    """Complex response G(j w) of a SISO system, evaluated directly from A, B, C, D."""
    a, b, c, d = (np.asarray(m, dtype=float) for m in (sys.A, sys.B, sys.C, sys.D))
    n = a.shape[0]
    out = np.empty(w.shape, dtype=complex)
    eye = np.eye(n)
    for k, wk in enumerate(w):
        out[k] = (c @ np.linalg.solve(1j * wk * eye - a, b))[0, 0] + d[0, 0]
    return out


def _dc_gain(sys: control.StateSpace) -> float:
    """G(0), or inf when A is singular (an integrator): judged on its condition number,
    which, unlike the determinant, does not depend on the scale of A."""
    a = np.asarray(sys.A, dtype=float)
    if np.linalg.cond(a) > 1e12:
        return math.inf
    return float((-np.asarray(sys.C) @ np.linalg.solve(a, sys.B) + sys.D)[0, 0])


def margins(g: control.StateSpace) -> Margins:
    """Margins of a SISO channel G with the paper's convention (module docstring)."""
    w = _W_GRID
    resp = _freqresp(g, w)
    mag = np.abs(resp)

    # gain crossovers |G| = 1 (the same for -G), refined on log|G|
    def logmag(x: float) -> float:
        return math.log(abs(_freqresp(g, np.array([x]))[0]))

    cross = []
    sign = np.sign(mag - 1.0)
    for k in np.nonzero(sign[:-1] * sign[1:] < 0)[0]:
        cross.append(brentq(logmag, w[k], w[k + 1], xtol=1e-14, rtol=1e-13))
    pms = []
    for wc in cross:
        ang = math.degrees(np.angle(-_freqresp(g, np.array([wc]))[0]))  # phase of -G
        pms.append((ang + 180.0 + 180.0) % 360.0 - 180.0)
    if pms:
        k = int(np.argmin(pms))
        pm, wc = pms[k], cross[k]
        dm = math.radians(pm) / wc * 1e3 if pm > 0 else 0.0
    else:
        pm = wc = dm = None

    # phase crossovers of G as it is: Im G = 0 with Re G < 0, and w = 0 when G(0) < 0
    gms = []
    g0 = _dc_gain(g)
    if math.isfinite(g0) and g0 < 0:
        gms.append((0.0, -20 * math.log10(abs(g0))))

    def imag(x: float) -> float:
        return float(_freqresp(g, np.array([x]))[0].imag)

    im = resp.imag
    for k in np.nonzero(np.sign(im[:-1]) * np.sign(im[1:]) < 0)[0]:
        wp = brentq(imag, w[k], w[k + 1], xtol=1e-14, rtol=1e-13)
        val = _freqresp(g, np.array([wp]))[0]
        # |G| below 1e-6 (-120 dB) is round-off of a rolled-off response, not a crossover
        if val.real < 0 and abs(val) > 1e-6:
            gms.append((wp, -20 * math.log10(abs(val))))
    if gms:
        wpc, gm = min(gms, key=lambda t: abs(t[1]))
    else:
        wpc = gm = None
    return Margins(pm_deg=pm, wc_rad_s=wc, dm_ms=dm, gm_db=gm, wpc_rad_s=wpc,
                   crossovers_rad_s=tuple(cross), pms_deg=tuple(pms))


def channel_margins(model: LinearModel) -> dict[str, Margins]:
    """Margins of the pitch, yaw and roll channels (angle outputs)."""
    return {axis: margins(model.channel(axis)) for axis in CHANNELS}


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
    settling_time_s: float  # 2 % band, python-control's definition


def step_information(model: LinearModel) -> dict[str, StepInformation]:
    """Step information: pitch and yaw angles; roll *rate* (the roll angle diverges)."""
    out = {}
    for axis in CHANNELS:
        output = "rate" if axis == "roll" else "angle"
        sys = model.channel(axis, output=output)
        # a 1 ms grid over 8 slowest time constants: python-control's own grid (~0.09 s
        # here) puts the peak 0.25 % low and the rise time 0.05 s off
        t_end = 8.0 / min(abs(np.linalg.eigvals(np.asarray(sys.A)).real))
        t = np.arange(0.0, t_end, 1e-3)
        info = control.step_info(control.step_response(sys, T=t).outputs.ravel(), T=t,
                                 SettlingTimeThreshold=0.02)
        dc = _dc_gain(sys)
        out[axis] = StepInformation(
            axis=axis, output=output, dc_gain=dc,
            peak=float(info["Peak"]) * (1 if dc >= 0 else -1),  # signed, like the response
            peak_time_s=float(info["PeakTime"]),
            overshoot_pct=float(info["Overshoot"]), rise_time_s=float(info["RiseTime"]),
            settling_time_s=float(info["SettlingTime"]))
    return out


def step_response(model: LinearModel, axis: str, *, t_end: float = 20.0, n: int = 2001,
                  output: str = "angle") -> tuple[np.ndarray, np.ndarray]:
    """Unit step response (t [s], y [rad or rad/s per rad of input]) of a channel."""
    t = np.linspace(0.0, t_end, n)
    res = control.step_response(model.channel(axis, output=output), T=t)
    return np.asarray(res.time), np.asarray(res.outputs).ravel()


def bode_data(g: control.StateSpace, w: np.ndarray | None = None, *, invert: bool = False):
    """(w [rad/s], magnitude [dB], phase [deg], unwrapped) of G, or of -G with invert."""
    w = np.logspace(-2, 2, 800) if w is None else np.asarray(w)
    resp = _freqresp(g, w) * (-1 if invert else 1)
    return w, 20 * np.log10(np.abs(resp)), np.degrees(np.unwrap(np.angle(resp)))


def nyquist_data(g: control.StateSpace, w: np.ndarray | None = None, *, invert: bool = False):
    """(w [rad/s], Re, Im) of G(j w) (or -G) for w > 0; mirror it for w < 0."""
    w = np.logspace(-2, 2, 800) if w is None else np.asarray(w)
    resp = _freqresp(g, w) * (-1 if invert else 1)
    return w, resp.real, resp.imag


def poles(model: LinearModel) -> dict[str, np.ndarray]:
    """Poles of each reduced channel [1/s]."""
    return {axis: np.linalg.eigvals(np.asarray(model.channel(axis).A)) for axis in CHANNELS}
