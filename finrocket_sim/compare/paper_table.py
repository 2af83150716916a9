"""The paper's Table 1 on our models' runs of its Eq. 47 inputs (no measured series exists).

The paper's experiment is public only as scalars (`finrocket_sim.params.paper.EXPERIMENT`): no
measured time series exists, so `paper_table` sets our models' peaks next to the measured
peaks (a peak-only score, not the paper's e_p) and recomputes the full Table 1 against the
nonlinear `rig` simulator as a stand-in reference. The runs themselves are made by
`finrocket_sim.runs.paper_runs`; the text forms by `finrocket_sim.io.tables`.
"""

from __future__ import annotations

from finrocket_sim.compare import metrics
from finrocket_sim.compare.align import DEFINITIONS, Comparison, compare
from finrocket_sim.compare.axes import AXES, TABLE_SIGNAL
from finrocket_sim.compare.entries import Entry
from finrocket_sim.core.trajectory import Trajectory
from finrocket_sim.params import paper

__all__ = ["PAPER_MODELS", "paper_comparison", "paper_table", "peak_score"]

#: our models of the paper's experiment, in the order they run; the last is the reference
PAPER_MODELS = ("linear", "nonlinear-ideal", "nonlinear-rig")


def peak_score(yhat_p: float, y_p: float) -> float:
    """Peak-only score 100 (1 - ||Ŷ_p| - |Y_p|| / |Y_p|) [%] (unsigned: the paper's peaks
    are magnitudes). NOT the paper's fit_low, whose e_p is max_t |e(t)|."""
    return 100.0 * (1.0 - abs(abs(yhat_p) - abs(y_p)) / abs(y_p))


def paper_table(runs: dict[str, dict[str, Trajectory]], *, preset: str = "paper") -> dict:
    """Our models next to the paper's measured numbers, and Table 1 against the rig model.

    ``experiment``: per axis the published Y_p, e_p, e_m, fit_mean, fit_low (the paper's
    model against its rig) and, per model of ours, Ŷ_p, Ŷ_s and the peak-only score.
    ``vs_rig_simulator``: the full Table 1 of ``linear`` and ``nonlinear-ideal`` against
    ``nonlinear-rig`` (the simulated rig standing in for the experiment).
    """
    exp_axes = {}
    sim_axes = {}
    for axis in AXES:
        name = TABLE_SIGNAL[axis]
        measured = paper.EXPERIMENT[axis]
        models = {}
        for label, tr in runs[axis].items():
            yp = metrics.peak_value(tr[name])
            models[label] = {"Yhat_p": yp, "Yhat_s": metrics.steady_state(tr.t, tr[name]),
                             "peak_score_pct": peak_score(yp, measured["y_p"])}
        exp_axes[axis] = {
            "signal": name, "unit": measured["unit"],
            "input_deg": list(paper.EXPERIMENT_INPUTS_DEG[axis]),
            "duration_s": float(runs[axis]["linear"].t[-1]),
            "measured": {"Y_p": measured["y_p"], "e_p": measured["e_p"],
                         "e_m": measured["e_m"], "fit_mean_pct": measured["fit_mean"],
                         "fit_low_pct": measured["fit_low"]},
            "models": models}
        entries = [Entry(label=lab, traj=tr, source=f"<paper {axis} experiment, {lab}>")
                   for lab, tr in runs[axis].items()]
        comp = compare(entries, "nonlinear-rig", axes=[axis])
        sim_axes[axis] = comp.table["axes"][axis]
    note_series = ("No experimental time series of the paper is public: only the scalars "
                   "above (Sec. V-B; Table 1 itself is missing from the text). Nothing here "
                   "is a measured signal.")
    note_score = ("peak_score = 100 (1 - ||Ŷ_p| - |Y_p|| / |Y_p|) is a PEAK-ONLY comparison "
                  "of magnitudes; it is not the paper's e_p or fit_low, which take the "
                  "maximum over time of |e(t)| and need the measured series.")
    return {
        "title": "The paper's experiment (Sec. V-B) against our models",
        "preset": preset,
        "synthetic": False,
        "experiment_time_series_public": False,
        "experiment": {"axes": exp_axes,
                       "average_fit_pct": paper.AVERAGE_FIT_PCT,
                       "average_fit_without_roll_pct": paper.AVERAGE_FIT_WITHOUT_ROLL_PCT,
                       "roll_half_turn_s": paper.ROLL_HALF_TURN_S,
                       "roll_peak_error_0_to_0_6_s_deg": paper.ROLL_PEAK_ERROR_0_TO_0_6_S_DEG},
        "vs_rig_simulator": {
            "title": "Table 1 recomputed with the nonlinear rig simulator as the reference "
                     "(a stand-in for the experiment, not the experiment)",
            "reference": "nonlinear-rig", "axes": sim_axes},
        "notes": [note_series, note_score,
                  "Signs: the paper quotes unsigned peaks; ours keep their sign (a +8 deg "
                  "pitch command gives a negative pitch angle: the DC gain is -0.91).",
                  "Models: linear = the paper's analytic model at the preset's air speed; "
                  "nonlinear-ideal = MuJoCo rig under the linear model's assumptions; "
                  "nonlinear-rig = MuJoCo rig with friction, servo lag/slew, stall, gimbal "
                  "rings and stops."],
        "definitions": DEFINITIONS,
    }


def paper_comparison(runs: dict[str, dict[str, Trajectory]], axis: str) -> Comparison:
    """Fig. 7 data of one paper axis: the models against the nonlinear rig simulator."""
    entries = [Entry(label=lab, traj=tr, source=f"<paper {axis} experiment, {lab}>")
               for lab, tr in runs[axis].items()]
    return compare(entries, "nonlinear-rig", axes=[axis],
                   title=f"paper {axis} input (Eq. 47): models against the nonlinear rig "
                         "simulator (no measured series is public)")
