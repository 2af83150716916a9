"""A SISO system as a rational function: poles, zeros, its response on the imaginary axis
(or the unit circle), its zero-frequency limit and the frequencies where it crosses
|G| = 1 or the real axis.

Plain numpy on purpose: importing python-control costs 1.2-1.4 s (it loads scipy.signal
and matplotlib), three times the work of ``finrocket-sim analyze --json``
(docs/performance.md, section 5). The crossovers are found the way python-control's
``stability_margins`` finds them (roots of polynomials in w, no frequency grid); the tests
(tests/linear/test_margins.py) hold them to python-control's results on its own test cases.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

# eigenvalues within this many round-offs (times |A|) of s = 0 (z = 1, z = -1) are exactly
# there: an integrator's computed eigenvalue is a few eps |A| off, a slow genuine pole
# (1e-4 rad/s beside 100 rad/s in python-control's example21) is orders of magnitude above
_SNAP_EPS = 1e3 * np.finfo(float).eps
# a root of a crossover polynomial counts as real below this |imaginary part| / |root|:
# a real root comes out of the companion matrix with at most round-off in its imaginary
# part; a near miss (a complex pair) is refused by the Newton polish, which needs |G| = 1
_REAL_ROOT = 1e-9


@dataclass(frozen=True)
class Rational:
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


def _sample_time(g) -> float | None:
    """None for a continuous system; the sample time [s] of a discrete one. Our SisoChannel
    says dt None; python-control says dt 0 (isctime)."""
    if hasattr(g, "isctime"):
        return None if g.isctime() else float(g.dt)
    return None if g.dt is None else float(g.dt)


def rational(g) -> Rational:
    """The transfer function of a SISO system, cleaned of the conversion's round-off.

    g: a state space (attributes A, B, C, D, dt: our SisoChannel or python-control's
    StateSpace) or a transfer function (num, den: python-control's TransferFunction).
    The numerator of a state space is scipy's ss2tf, a difference of characteristic
    polynomials, which leaves round-off coefficients, e.g. 1.1e-16 s - 7.29 for pitch: a
    spurious zero at 7e16 rad/s. Those are zeroed here, and integrator poles are put
    exactly at s = 0 (z = 1) so that the DC limit sees them.
    """
    dt = _sample_time(g)
    points = (0.0,) if dt is None else (1.0, -1.0)
    if hasattr(g, "num") and hasattr(g, "den"):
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
    return Rational(num=num, den=den, dt=dt, zeros=zeros, poles=poles,
                    gain=float(num[0] / den[0]))


def limit(r: Rational, x0: float) -> float:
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


def response(r: Rational, w: float) -> tuple[complex, complex]:
    """G and dG/dw at frequency w [rad/s]: s = j w, or z = exp(j w dt).

    Evaluated from poles and zeros: the coefficient form cancels near z = 1 (a sampled
    loop's poles crowd there) and leaves log|G| with 1e-11 of noise.
    """
    x = 1j * w if r.dt is None else np.exp(1j * w * r.dt)
    dx_dw = 1j if r.dt is None else 1j * r.dt * x
    g = r.gain * np.prod(x - r.zeros) / np.prod(x - r.poles)
    dlog = np.sum(1.0 / (x - r.zeros)) - np.sum(1.0 / (x - r.poles))
    return complex(g), complex(g * dlog * dx_dw)


def polish(r: Rational, w: float, *, gain: bool) -> float | None:
    """Newton steps on log|G| (gain crossover) or Im G (phase crossover) from w; None
    when they do not converge near w (a spurious root of an ill-conditioned polynomial)."""
    w0 = w
    for _ in range(8):
        g, dg = response(r, w)
        if gain and g == 0:
            return None
        f, df = (math.log(abs(g)), (dg / g).real) if gain else (g.imag, dg.imag)
        step = f / df if df != 0.0 else math.nan
        if not math.isfinite(step):
            return None
        w -= step
        if abs(step) <= 1e-14 * abs(w):
            break
    # converged (to round-off: 1e-12 relative covers a sampled loop's pole cluster), and
    # near the start: a polynomial root is within round-off of the crossover (a grid
    # estimate within ~1e-3), so a root farther away is another one
    if abs(step) <= 1e-12 * abs(w) and abs(w - w0) <= 1e-2 * abs(w0):
        return float(w)
    return None


def _w_plane(r: Rational) -> tuple[np.ndarray, np.ndarray]:
    """num, den of a discrete G in v = (z - 1)/(z + 1), up to one common factor.

    z = exp(j w dt) is v = j tan(w dt / 2): the unit circle becomes the imaginary axis, so
    the continuous crossover polynomials apply. Built from the poles and zeros: a sampled
    loop's poles crowd z = 1, and polynomials in z with such clusters lose the crossovers
    to round-off (python-control's gh-465 case; its stability_margins falls back to a
    frequency grid there), while in v they spread out around v = 0 like the continuous
    poles times dt / 2. z - a = (1 + a)(v - v_a)/(1 - v) for a != -1, 2/(1 - v) for a = -1.
    """
    def side(roots: np.ndarray) -> tuple[np.ndarray, complex]:
        finite = roots[roots != -1.0]
        factor = np.prod(1.0 + finite) * 2.0 ** (roots.size - finite.size)
        return np.poly((finite - 1.0) / (finite + 1.0)), factor

    num, k_num = side(r.zeros)
    den, k_den = side(r.poles)
    num = num * (r.gain * k_num / k_den)
    excess = r.poles.size - r.zeros.size  # the (1 - v) factors left over
    one_minus_v = np.poly(np.ones(abs(excess))) * (-1.0) ** abs(excess)
    if excess >= 0:
        num = np.polymul(num, one_minus_v)
    else:
        den = np.polymul(den, one_minus_v)
    return np.real(num), np.real(den)


def _on_axis(p: np.ndarray) -> np.ndarray:
    """Coefficients in w of p(j w)."""
    return (1j) ** np.arange(len(p) - 1, -1, -1) * p


def _positive_real_roots(p: np.ndarray) -> np.ndarray:
    roots = np.roots(np.trim_zeros(p, "f")) if np.any(p) else np.zeros(0)
    real = roots.real[np.abs(roots.imag) <= _REAL_ROOT * np.abs(roots)]
    return np.sort(real[real > 0.0])


def crossover_estimates(r: Rational) -> tuple[np.ndarray, np.ndarray]:
    """(gain, phase) crossover estimates [rad/s] in 0 < w (< pi/dt if discrete).

    Gain crossovers are the positive real roots in w of |N(jw)|^2 - |D(jw)|^2, phase
    crossovers (G real, either sign) those of Im(N(jw) conj D(jw)); a discrete G in the
    w-plane (`_w_plane`). They are estimates to round-off of the polynomials: `polish`
    makes them exact on the pole/zero form.
    """
    if not np.any(r.num):
        return np.zeros(0), np.zeros(0)
    num, den = (r.num, r.den) if r.dt is None else _w_plane(r)
    n_jw, d_jw = _on_axis(num), _on_axis(den)
    gain_poly = np.real(np.polysub(np.polymul(n_jw, n_jw.conj()),
                                   np.polymul(d_jw, d_jw.conj())))
    phase_poly = np.polysub(np.polymul(n_jw.imag, d_jw.real), np.polymul(n_jw.real, d_jw.imag))
    gain, phase = _positive_real_roots(gain_poly), _positive_real_roots(phase_poly)
    if r.dt is not None:  # v = j tan(w dt / 2)
        gain, phase = (2.0 * np.arctan(x) / r.dt for x in (gain, phase))
    return gain, phase
