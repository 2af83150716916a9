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

How they are computed: python-control's `stability_margins` (polynomial method: the
crossovers are roots of polynomials in w, no frequency grid) finds the crossover
frequencies of G once, a Newton step on the transfer function polishes them, and the
convention above is applied to the response there. A discrete system is evaluated on the
unit circle with its own dt, its crossovers below the Nyquist frequency, DM = PM/w_c in
seconds. The DC value is the zero-frequency limit of the transfer function (poles and
zeros at s = 0, or z = 1, cancelled), so it does not depend on the realization.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import asdict, dataclass

import control
import numpy as np

from finrocket_sim.linear.model import CHANNELS, LinearModel

# eigenvalues within this many round-offs (times |A|) of s = 0 (z = 1, z = -1) are exactly
# there: an integrator's computed eigenvalue is a few eps |A| off, a slow genuine pole
# (1e-4 rad/s beside 100 rad/s in python-control's example21) is orders of magnitude above
_SNAP_EPS = 1e3 * np.finfo(float).eps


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


@dataclass(frozen=True)
class _Rational:
    """G as num/den in s (dt None) or z (dt in s), with its poles and zeros."""

    num: np.ndarray
    den: np.ndarray
    dt: float | None
    zeros: np.ndarray
    poles: np.ndarray
    gain: float  # num[0] / den[0]


def _snap(roots: np.ndarray, points: tuple, tol: float) -> np.ndarray:
    """Roots within tol of one of points (0, or +-1 for z) moved exactly onto it."""
    out = np.array(roots, dtype=complex)
    for p in points:
        out[np.abs(out - p) <= tol] = p
    return out


def _rational(g) -> _Rational:
    """The transfer function of a SISO system, cleaned of the conversion's round-off.

    python-control's ss -> tf (scipy's ss2tf without slycot) computes the numerator as a
    difference of characteristic polynomials and leaves round-off coefficients, e.g.
    1.1e-16 s - 7.29 for pitch: a spurious zero at 7e16 rad/s. Those are zeroed here, and
    integrator poles are put exactly at s = 0 (z = 1) so that the DC limit sees them.
    """
    dt = None if g.isctime() else float(g.dt)
    points = (0.0,) if dt is None else (1.0, -1.0)
    if isinstance(g, control.TransferFunction):
        num = np.trim_zeros(np.asarray(g.num[0][0], dtype=float), "f")
        den = np.trim_zeros(np.asarray(g.den[0][0], dtype=float), "f")
        poles = np.roots(den)
        scale = max(1.0, float(np.max(np.abs(poles), initial=0.0)))
        poles = _snap(poles, points, _SNAP_EPS * scale)
    else:
        a, b, c, d = (np.asarray(m, dtype=float) for m in (g.A, g.B, g.C, g.D))
        scale = max(1.0, float(np.linalg.norm(a, 1)))
        poles = _snap(np.linalg.eigvals(a), points, _SNAP_EPS * scale)
        den = np.real(np.poly(poles)) if a.size else np.ones(1)
        char_a = np.poly(a) if a.size else np.ones(1)
        char_abc = np.poly(a - b @ c) if a.size else np.ones(1)
        num = char_abc + (d[0, 0] - 1.0) * char_a  # scipy's ss2tf, SISO
        roundoff = 64 * np.finfo(float).eps * (np.abs(char_abc) + abs(d[0, 0] - 1.0)
                                                * np.abs(char_a))
        num[np.abs(num) <= roundoff] = 0.0
        num = np.trim_zeros(num, "f")
    if num.size == 0:  # G = 0
        num = np.zeros(1)
    zeros = _snap(np.roots(num), points, _SNAP_EPS * scale) if np.any(num) else np.zeros(0)
    return _Rational(num=num, den=den, dt=dt, zeros=zeros, poles=poles,
                     gain=float(num[0] / den[0]))


def _limit(r: _Rational, x0: float) -> float:
    """lim G(x) for x -> x0 (real x0: 0 in s; 1 or -1 in z): +-inf at a pole there."""
    if not np.any(r.num):
        return 0.0
    at_p, at_z = r.poles == x0, r.zeros == x0
    excess = int(at_p.sum()) - int(at_z.sum())
    rest = r.gain * np.prod(x0 - r.zeros[~at_z]) / np.prod(x0 - r.poles[~at_p])
    if excess < 0:
        return 0.0
    if excess > 0:
        return math.copysign(math.inf, rest.real)
    return float(rest.real)


def _response(r: _Rational, w: float) -> tuple[complex, complex]:
    """G and dG/dw at frequency w [rad/s]: s = j w, or z = exp(j w dt).

    Evaluated from poles and zeros: the coefficient form cancels near z = 1 (a sampled
    loop's poles crowd there) and leaves log|G| with 1e-11 of noise.
    """
    x = 1j * w if r.dt is None else np.exp(1j * w * r.dt)
    dx_dw = 1j if r.dt is None else 1j * r.dt * x
    g = r.gain * np.prod(x - r.zeros) / np.prod(x - r.poles)
    dlog = np.sum(1.0 / (x - r.zeros)) - np.sum(1.0 / (x - r.poles))
    return complex(g), complex(g * dlog * dx_dw)


def _polish(r: _Rational, w: float, *, gain: bool) -> float | None:
    """Newton steps on log|G| (gain crossover) or Im G (phase crossover) from w; None
    when they do not converge near w (a spurious root of an ill-conditioned polynomial)."""
    w0 = w
    for _ in range(8):
        g, dg = _response(r, w)
        f, df = (math.log(abs(g)), (dg / g).real) if gain else (g.imag, dg.imag)
        step = f / df if df != 0.0 else math.nan
        if not math.isfinite(step):
            return None
        w -= step
        if abs(step) <= 1e-14 * abs(w):
            break
    # converged (to round-off: 1e-12 relative covers a sampled loop's pole cluster), and
    # near the start: python-control's grid estimate is within ~1e-3 of the root, its
    # polynomial roots within round-off, so a root farther away is another one
    if abs(step) <= 1e-12 * abs(w) and abs(w - w0) <= 1e-2 * abs(w0):
        return float(w)
    return None


def margins(g: control.StateSpace | control.TransferFunction) -> Margins:
    """Margins of a SISO channel G with the paper's convention (module docstring).

    Continuous or discrete (dt from g); the crossovers come from one call of
    python-control's stability_margins on G.
    """
    r = _rational(g)
    sys = control.tf(r.num, r.den, 0 if r.dt is None else r.dt)
    # epsw: python-control would evaluate num(0)/den(0) at w = 0 (inf or nan with an
    # integrator); the DC phase crossover is the zero-frequency limit, taken below.
    # A discrete loop whose polynomials are ill-conditioned makes it fall back, with a
    # warning, to a grid (its polynomial roots there are wrong, e.g. PM 14.3 instead of
    # 32.4 deg for gh-465 of its tests): those estimates are polished to exact roots below.
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", "stability_margins: Falling back", UserWarning)
        _, _, _, w180, wgc, _ = control.stability_margins(sys, returnall=True, epsw=1e-300)
    nyquist = math.inf if r.dt is None else math.pi / r.dt

    # gain crossovers |G| = 1, the same for -G; phase margin of -G there
    polished = (_polish(r, float(w), gain=True) for w in np.atleast_1d(wgc) if 0 < w < nyquist)
    cross = []
    for w in sorted(w for w in polished if w is not None):
        if not cross or w > cross[-1] * (1 + 1e-9):  # a double root found twice
            cross.append(w)
    pms = [float(np.angle(-_response(r, w)[0], deg=True)) % 360.0 - 180.0 for w in cross]
    if pms:
        # the smallest (signed) margin, as MATLAB's margin; python-control takes min |PM|
        k = int(np.argmin(pms))
        pm, wc = pms[k], cross[k]
        dm = math.radians(pm) / wc * 1e3 if pm > 0 else 0.0
    else:
        pm = wc = dm = None

    # phase crossovers of G as it is: Im G = 0 with Re G < 0
    gms = []
    # DC and, discrete, Nyquist: python-control skips w = 0 (epsw) and angle(z) = pi
    ends = [(0.0, 0.0 if r.dt is None else 1.0)] + ([] if r.dt is None else [(nyquist, -1.0)])
    for w_end, x0 in ends:
        g_end = _limit(r, x0)
        if math.isfinite(g_end) and g_end < 0:
            gms.append((w_end, -20 * math.log10(-g_end)))
    for w in np.atleast_1d(w180):
        if not 0 < w < nyquist:
            continue
        wp = _polish(r, float(w), gain=False)
        if wp is None:
            continue
        val = _response(r, wp)[0]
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
    r = _rational(sys)
    return _limit(r, 0.0 if r.dt is None else 1.0)


def _freqresp(sys, w: np.ndarray) -> np.ndarray:
    """Complex response of a SISO system at w [rad/s] (on the unit circle if discrete)."""
    return np.asarray(control.frequency_response(sys, w).complex).ravel()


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
