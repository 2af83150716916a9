"""Frequency response from a record whose input starts and ends at rest (a chirp run).

One estimator, `frequency_response_estimate`: the ratio of the discrete Fourier transforms
of the output and of the input over the whole record (empirical transfer function
estimate, rectangular window). For a response that starts from rest and has died out by
the record's end, as a chirp run's does, the record holds the whole linear convolution and
the ratio is exactly the sampled system's frequency response at every excited bin; Welch
averaging would smear the lightly damped pitch resonance (zeta ~ 0.1) at the segment
lengths a 60 s chirp allows. `empirical_frequency_response` applies it to one axis of a
trajectory (the channel input against the angle or rate); `linear_frequency_response` is
the analytic curve of the linear model it is judged against (`frequency_response_report`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import control
import numpy as np

from finrocket_sim.compare.axes import EXCITED, channel_input
from finrocket_sim.compare.entries import CompareError
from finrocket_sim.core.names import AXES as AXIS_COLUMNS
from finrocket_sim.core.trajectory import Trajectory
from finrocket_sim.linear.model import linear_model

__all__ = ["FrequencyResponse", "FrequencyResponseEstimate", "align_phase",
           "empirical_frequency_response", "frequency_response_estimate",
           "frequency_response_report", "linear_frequency_response"]


@dataclass(frozen=True)
class FrequencyResponseEstimate:
    """The estimate of `frequency_response_estimate` on the excited frequencies.

    w: (k,) [rad/s], ascending; H: (k,) complex Y/U [output units per input unit];
    mag_db: 20 log10 |H| [dB]; phase_deg: the phase of H [deg], unwrapped from the lowest
    kept frequency; level: |U(w)| / max |U| over the non-zero frequencies (how well the
    input excites each frequency, >= min_level).
    """

    w: np.ndarray
    H: np.ndarray
    mag_db: np.ndarray
    phase_deg: np.ndarray
    level: np.ndarray


def frequency_response_estimate(t, u, y, freqs_rad_s=None, *, min_level: float = 0.05,
                                held_input: bool = True) -> FrequencyResponseEstimate:
    """Y(w) / U(w) over the whole record, at the frequencies the input excites.

    t: uniform sample times [s] (relative spread < 1e-6), at least 16; u: the input on t,
    starting at rest; y: the output on t (taken relative to y[0]). Only frequencies where
    |U| >= min_level max |U| are kept (where a chirp excites) and the zero frequency never.
    held_input: the input is held over each sample (zero-order hold, a fin command), i.e.
    delayed by half a sample on average: the phase is corrected by + w dt / 2. With
    freqs_rad_s the magnitude (dB), the unwrapped phase and the level are linearly
    interpolated onto those frequencies, which must lie inside the kept band.

    Raises:
        ValueError: non-uniform or too short a record, a constant input, no excited
            frequency, or requested frequencies outside the kept band.
    """
    t = np.asarray(t, dtype=float)
    u = np.asarray(u, dtype=float)
    y = np.asarray(y, dtype=float)
    if t.ndim != 1 or t.size < 2 or u.shape != t.shape or y.shape != t.shape:
        raise ValueError(f"t, u, y must be 1-D of one length >= 2, got shapes {t.shape}, "
                         f"{u.shape}, {y.shape}")
    dt = float(np.median(np.diff(t)))
    if not dt > 0 or np.max(np.abs(np.diff(t) - dt)) > 1e-6 * dt:
        raise ValueError("t must be uniformly sampled and increasing")
    if np.ptp(u) == 0.0:
        raise ValueError("the input u is constant (no excitation)")
    uf = np.fft.rfft(u)
    yf = np.fft.rfft(y - y[0])
    w = 2 * np.pi * np.fft.rfftfreq(u.size, d=dt)
    level = np.abs(uf) / np.max(np.abs(uf[1:]))
    keep = (level >= min_level) & (w > 0)
    if not np.any(keep):
        raise ValueError("no frequency is excited")
    h = yf[keep] / uf[keep]
    if held_input:
        h = h * np.exp(1j * w[keep] * dt / 2)
    w, level = w[keep], level[keep]
    mag_db = 20 * np.log10(np.abs(h))
    phase_deg = np.degrees(np.unwrap(np.angle(h)))
    if freqs_rad_s is not None:
        wq = np.asarray(freqs_rad_s, dtype=float).ravel()
        tol = 1e-9 * w[-1]
        if np.any(wq < w[0] - tol) or np.any(wq > w[-1] + tol):
            raise ValueError(f"freqs_rad_s must lie in the excited band "
                             f"[{w[0]:.6g}, {w[-1]:.6g}] rad/s")
        mag_db = np.interp(wq, w, mag_db)
        phase_deg = np.interp(wq, w, phase_deg)
        level = np.interp(wq, w, level)
        h = 10.0 ** (mag_db / 20.0) * np.exp(1j * np.radians(phase_deg))
        w = wq
    return FrequencyResponseEstimate(w=w, H=h, mag_db=mag_db, phase_deg=phase_deg,
                                     level=level)


@dataclass(frozen=True)
class FrequencyResponse:
    """A frequency response of one axis.

    w: (k,) [rad/s]; mag_db: (k,) 20 log10 |H| [dB]; phase_deg: (k,) [deg], unwrapped;
    H in [output unit per deg of channel input]; level: (k,) |U(w)| / max |U| (how well
    the input excites each frequency; 1 for an analytic response); end_activity: largest
    |y - y(0)| over the last 5 % of the record relative to the largest over the record
    (the estimate assumes the response has died out: above ~0.05 its truncation leaves a
    ripple; 0 for an analytic response).
    """

    label: str
    axis: str
    output: str
    w: np.ndarray
    mag_db: np.ndarray
    phase_deg: np.ndarray
    level: np.ndarray
    end_activity: float = 0.0


def empirical_frequency_response(traj: Trajectory, axis: str = "pitch", *,
                                 output: str = "angle", min_level: float = 0.05,
                                 label: str | None = None) -> FrequencyResponse:
    """`frequency_response_estimate` of one axis of a chirp run: channel input to output.

    output: ``angle`` or ``rate`` of the axis. The input is the channel input u [deg]
    (`axes.channel_input`), a held fin command. A non-uniform record (a rig log) is first
    interpolated onto a uniform grid at its median spacing. end_activity tells whether the
    response has died out by the record's end, as the estimate assumes.

    Raises:
        CompareError: no fin commands, an input that does not return to its initial value
            (a step), or no frequency excited.
    """
    name = label or traj.backend
    u = channel_input(traj, axis)
    if u is None:
        raise CompareError(f"{name}: no fin command columns, no input")
    col = AXIS_COLUMNS[axis][0 if output == "angle" else 1]
    y = traj[col]
    t = traj.t
    dt = float(np.median(np.diff(t)))
    if np.max(np.abs(np.diff(t) - dt)) > 1e-6 * dt:
        tu = np.arange(t[0], t[-1] + 0.5 * dt, dt)
        tu = tu[tu <= t[-1]]
        u, y, t = np.interp(tu, t, u), np.interp(tu, t, y), tu
    span = float(np.ptp(u))
    if span < EXCITED:
        raise CompareError(f"{name}: the {axis} input is constant (a step "
                           "from t = 0?); the frequency response needs a chirp run")
    if abs(u[-1] - u[0]) > 0.01 * span or abs(u[0]) > 0.01 * span:
        raise CompareError(f"{name}: the {axis} input does not start and "
                           "end at rest (a step?); the frequency response needs a chirp-like "
                           "input whose response has died out by the end of the record")
    try:
        est = frequency_response_estimate(t, u, y, min_level=min_level)
    except ValueError as exc:
        raise CompareError(f"{name}: {exc}") from None
    dev = np.abs(y - y[0])
    tail = dev[int(0.95 * dev.size):]
    end = float(np.max(tail) / np.max(dev)) if np.max(dev) > 0 else 0.0
    return FrequencyResponse(label=name, axis=axis, output=col, w=est.w, mag_db=est.mag_db,
                             phase_deg=est.phase_deg, level=est.level, end_activity=end)


def linear_frequency_response(params, axis: str, w: np.ndarray, *, speed: float | None = None,
                              output: str = "angle") -> FrequencyResponse:
    """The analytic linear model's channel response at w [rad/s] (per deg of input)."""
    model = linear_model(params, speed=speed)
    g = model.channel(axis, output=output)
    h = np.asarray(control.frequency_response(g, np.asarray(w, dtype=float)).complex).ravel()
    ph = np.degrees(np.unwrap(np.angle(h)))
    ph -= 360.0 * math.ceil(ph[0] / 360.0)  # first value in (-360, 0]
    col = AXIS_COLUMNS[axis][0 if output == "angle" else 1]
    return FrequencyResponse(label=f"linear model (analytic, {model.speed:.4g} m/s)",
                             axis=axis, output=col, w=np.asarray(w, dtype=float),
                             mag_db=20 * np.log10(np.abs(h)), phase_deg=ph,
                             level=np.ones_like(w, dtype=float))


def align_phase(est: FrequencyResponse, ref: FrequencyResponse) -> FrequencyResponse:
    """Shift an estimate's phase by whole turns to sit on the analytic curve."""
    ref_ph = np.interp(est.w, ref.w, ref.phase_deg)
    k = round(float(np.median(ref_ph - est.phase_deg)) / 360.0)
    return FrequencyResponse(est.label, est.axis, est.output, est.w, est.mag_db,
                             est.phase_deg + 360.0 * k, est.level, est.end_activity)


def frequency_response_report(trajs: dict[str, Trajectory], params, *, axis: str = "pitch",
                              speed: float | None = None, min_level: float = 0.05
                              ) -> tuple[FrequencyResponse, list[FrequencyResponse], dict]:
    """Estimates of every trajectory against the analytic linear response.

    Returns (analytic on a dense grid, estimates, JSON-ready summary with the largest
    magnitude and phase deviation from the analytic curve and the estimated resonance).
    """
    ests = [empirical_frequency_response(tr, axis, min_level=min_level, label=lab)
            for lab, tr in trajs.items()]
    lo = min(float(e.w[0]) for e in ests)
    hi = max(float(e.w[-1]) for e in ests)
    w = np.logspace(math.log10(lo / 2), math.log10(hi * 2), 400)
    ana = linear_frequency_response(params, axis, w, speed=speed)
    ests = [align_phase(e, ana) for e in ests]
    summary = {"axis": axis, "analytic": ana.label, "input": "channel input u [deg]",
               "output": ana.output, "min_level": min_level,
               "method": "DFT ratio over the whole record (ETFE), ZOH half-sample delay "
                         "corrected, frequencies with |U| >= min_level max|U|",
               "estimates": {}}
    for e in ests:
        ref = linear_frequency_response(params, axis, e.w, speed=speed)
        dm = e.mag_db - ref.mag_db
        dp = e.phase_deg - np.interp(e.w, ana.w, ana.phase_deg)
        i = int(np.argmax(e.mag_db))
        summary["estimates"][e.label] = {
            "w_min_rad_s": float(e.w[0]), "w_max_rad_s": float(e.w[-1]), "n": int(e.w.size),
            "max_abs_mag_diff_db": float(np.max(np.abs(dm))),
            "max_abs_phase_diff_deg": float(np.max(np.abs(dp))),
            "peak_w_rad_s": float(e.w[i]), "peak_mag_db": float(e.mag_db[i]),
            "end_activity": e.end_activity,
            "warning": (None if e.end_activity < 0.05 else
                        "the response has not died out at the end of the record: the "
                        "estimate carries a truncation ripple; extend the record")}
    j = int(np.argmax(ana.mag_db))
    summary["analytic_peak"] = {"w_rad_s": float(ana.w[j]), "mag_db": float(ana.mag_db[j])}
    return ana, ests, summary
