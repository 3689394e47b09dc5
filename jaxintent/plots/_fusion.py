"""Figure comparing fixed and learned fusion methods across conditions."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from matplotlib.figure import Figure

METRICS = ("accuracy", "nll", "ece", "aurc")
_TITLES = {"accuracy": "accuracy ↑", "nll": "NLL (nats) ↓", "ece": "ECE ↓", "aurc": "AURC ↓"}


def fusion_methods(results_by_condition: Mapping[str, Mapping]) -> Figure:
    """Bar chart of ``reliability.compare_methods`` results, one group of bars per condition.

    Args:
      results_by_condition: condition name → method name → ``{"accuracy", "nll", "ece",
        "aurc"}`` floats; the ``"weighted"`` method also holds ``"weights"``, modality →
        float (or modality → intention → float, which draws no weight panel). Every
        condition has the methods of the first one.

    Returns:
      A figure of one panel per metric (one bar per method) and a last panel of the
      learned per-modality weights, with the IOP's weight 1 dashed.
    """
    conditions = list(results_by_condition)
    methods = list(results_by_condition[conditions[0]])
    fig = Figure(figsize=(3.2 * (len(METRICS) + 1), 3.4), layout="constrained")
    axes = fig.subplots(1, len(METRICS) + 1)
    x = np.arange(len(conditions))

    def bars(ax, series: dict[str, list[float]]):
        width = 0.8 / len(series)
        for i, (label, values) in enumerate(series.items()):
            ax.bar(x + (i - (len(series) - 1) / 2) * width, values, width, label=label)
        ax.set_xticks(x, conditions, rotation=20, ha="right")

    for ax, metric in zip(axes[:-1], METRICS, strict=True):
        bars(ax, {m: [results_by_condition[c][m][metric] for c in conditions]
                  for m in methods})
        ax.set_title(_TITLES[metric])
    fig.legend(*axes[0].get_legend_handles_labels(), loc="outside upper center",
               ncols=len(methods))
    weights = [results_by_condition[c]["weighted"]["weights"] for c in conditions]
    modalities = list(weights[0])
    if all(isinstance(w[n], float) for w in weights for n in modalities):
        bars(axes[-1], {n: [w[n] for w in weights] for n in modalities})
        axes[-1].axhline(1.0, color="0.5", lw=0.8, ls="--")  # the IOP
        axes[-1].legend(fontsize="small")
        axes[-1].set_title("learned weight per modality")
    else:
        axes[-1].set_axis_off()  # per-intention weights: too many bars to read
    return fig
