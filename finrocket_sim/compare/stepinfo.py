"""Step-response figures of a sampled record, with the compare layer's input checks.

`step_info` is `finrocket_sim.core.step_figures.step_figures` with its default conventions
(crossings interpolated between samples, the final value the mean over the last 10 % of the
record, a step from 0, a 2 % band); that function says where they differ from
python-control's ``control.step_info``.
"""

from __future__ import annotations

from finrocket_sim.compare.arrays import as_1d, as_time, finite_scalar, same_length
from finrocket_sim.core.step_figures import StepFigures, step_figures

__all__ = ["StepFigures", "step_info"]


def step_info(
    t,
    y,
    *,
    y_final: float | None = None,
    settling_band: float = 0.02,
    rise: tuple[float, float] = (0.1, 0.9),
) -> StepFigures:
    """Step figures of a response from 0 (subtract the initial value first for an offset
    step), crossings interpolated between samples.

    Args:
        t: Sample times, 1-D, finite, strictly increasing, >= 2 samples [s].
        y: Step response on ``t``, 1-D, finite [signal units].
        y_final: Steady-state value [signal units]; default the mean over the last 10 %
            of the record (`finrocket_sim.core.step_figures.tail_mean`).
        settling_band: Relative settling band (fraction of ``|y_final|``).
        rise: Lower and upper rise-time fractions of ``y_final``.

    Returns:
        A `StepFigures`; ``final`` is ``y_final``.

    Raises:
        ValueError: On bad arrays, a zero or non-finite ``y_final``, a non-positive band or
            invalid rise fractions.
    """
    tt = as_time("t", t, min_size=2)
    yy = as_1d("y", y, min_size=2)
    same_length(t=tt, y=yy)
    final = "tail_mean" if y_final is None else finite_scalar("y_final", y_final)
    return step_figures(tt, yy, final=final, band=finite_scalar("settling_band", settling_band),
                        rise=rise)
