"""Figure of the robot stress test: gated handovers, risk against coverage."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from matplotlib.figure import Figure


def gate_risk_coverage(curves: Mapping[str, tuple[np.ndarray, np.ndarray]],
                       points: Sequence[tuple[str, float, float, str]]) -> Figure:
    """Wrong handovers per handover against coverage, one curve per confidence measure.

    Args:
      curves: confidence measure → ([n] coverage, [n] wrong handovers per handover) of
        its calibrated gates, drawn in the order given (sort by coverage first).
      points: single gate settings drawn in black, (legend label, coverage, wrong
        handovers per handover, marker), e.g. ``("no gate", 1.0, 0.12, "x")``.

    Returns:
      A figure of one panel.
    """
    fig = Figure(figsize=(5.5, 4))
    ax = fig.subplots()
    for measure, (coverage, risk) in curves.items():
        ax.plot(np.asarray(coverage), np.asarray(risk), marker="o", ms=3, label=measure)
    for label, at_coverage, at_risk, marker in points:
        ax.scatter([at_coverage], [at_risk], color="k", marker=marker, zorder=3, label=label)
    ax.set_xlabel("coverage (episodes acted on)")
    ax.set_ylabel("wrong handovers per handover")
    ax.set_title("Gated handovers: risk against coverage")
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    return fig


def anticipation_tradeoff(anticipation: Mapping) -> Figure:
    """Reach time saved against wrong decisions, over the early gate's thresholds.

    Args:
      anticipation: ``stress.json``'s ``anticipation`` section: its ``curve`` (per
        schedule, the test points of every threshold candidate), its calibrated
        ``gates`` and the ``wait_for_the_end`` baseline.

    Returns:
      A figure of one panel: a curve per schedule, the calibrated gates (star: handover
      on the predicted end point; plus: on the observed one) with their bootstrap interval
      of the time saved, the wait-for-the-end gate at zero.
    """
    fig = Figure(figsize=(6, 4.2))
    ax = fig.subplots()
    colours = {}
    for kind, points in anticipation["curve"].items():
        pts = sorted((p["wrong_decision_rate"], p["mean_time_saved_s"]) for p in points)
        if pts:
            x, y = zip(*pts, strict=True)
            (line,) = ax.plot(x, y, marker="o", ms=3, label=f"{kind} early gate (thresholds)")
            colours[kind] = line.get_color()
    markers = {"predicted": "*", "observed": "P"}
    for name, row in anticipation["gates"].items():
        saved = row["time_saved_s"]
        ax.errorbar([row["wrong_decision_rate"]], [saved["estimate"]],
                    yerr=[[saved["estimate"] - saved["low"]], [saved["high"] - saved["estimate"]]],
                    marker=markers.get(row.get("handover"), "*"), ms=11,
                    color=colours.get(row.get("schedule", name), "k"), mec="k", zorder=3,
                    label=f"{name}: chosen on calibration")
    wait = anticipation["wait_for_the_end"]
    ax.scatter([wait["wrong_decision_rate"]], [0.0], color="k", marker="x", zorder=3,
               label="wait for the end of the reach")
    ax.set_xlabel("wrong decisions per episode (test)")
    ax.set_ylabel("mean time saved per episode (s)")
    ax.set_title("Anticipatory handovers: time saved against wrong commits")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig
