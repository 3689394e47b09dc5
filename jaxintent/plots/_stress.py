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
    for label, coverage, risk, marker in points:
        ax.scatter([coverage], [risk], color="k", marker=marker, zorder=3, label=label)
    ax.set_xlabel("coverage (episodes acted on)")
    ax.set_ylabel("wrong handovers per handover")
    ax.set_title("Gated handovers: risk against coverage")
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    return fig
