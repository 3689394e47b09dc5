"""Figure comparing fixed and learned fusion methods across conditions."""

from __future__ import annotations

from collections.abc import Mapping

import matplotlib
import numpy as np
from matplotlib.figure import Figure

from jaxintent.plots._common import key

METRICS = ("accuracy", "nll", "ece", "aurc")
_TITLES = {"accuracy": "accuracy ↑", "nll": "NLL (nats) ↓", "ece": "ECE ↓", "aurc": "AURC ↓"}
_Y_LABELS = {"accuracy": "fraction of test episodes correct",
             "nll": "mean −log p(true intention) (nats)",
             "ece": "expected calibration error (15 bins)",
             "aurc": "area under risk–coverage curve"}


def _method_name(method: str) -> str:
    """``name: description`` of a registered fusion model (the name alone otherwise)."""
    from jaxintent.reliability import registry

    return f"{method}: {registry.get(method).description}" if method in registry.names() \
        else method


def fusion_methods(results_by_condition: Mapping[str, Mapping], *,
                   abbreviations: Mapping[str, str] | None = None) -> Figure:
    """Bar chart of ``reliability.compare_methods`` results, one group of bars per condition.

    Colour means the method and nothing else: the learned weights are grey bars, one
    small panel per condition with the modalities on its axis.

    Args:
      results_by_condition: condition name → method name → ``{"accuracy", "nll", "ece",
        "aurc"}`` floats; the ``"weighted"`` method also holds ``"weights"``, modality →
        float (or modality → intention → float, which draws no weight panels). Every
        condition has the methods of the first one.
      abbreviations: short name → modality (``{"Sp": "speech"}``): the weight panels'
        ticks use the short names and the figure explains them; without it they use the
        modalities' names.

    Returns:
      A figure of one panel per metric (one bar per method and condition), then one
      panel per condition of the learned per-modality weights with the IOP's weight 1
      dashed (a single switched-off panel where the weights are per intention). The
      method legend sits above the panels.
    """
    conditions = list(results_by_condition)
    methods = list(results_by_condition[conditions[0]])
    weights = [results_by_condition[c].get("weighted", {}).get("weights") for c in conditions]
    scalar = all(isinstance(w, Mapping) and all(isinstance(v, float) for v in w.values())
                 for w in weights)
    fig = Figure(figsize=(3.0 * len(METRICS) + (1.9 * len(conditions) if scalar else 2.5),
                          4.0), layout="constrained")
    left, right = fig.subfigures(1, 2, squeeze=False, width_ratios=(
        3.0 * len(METRICS), 1.9 * len(conditions) if scalar else 2.5), wspace=0.02)[0]
    axes = left.subplots(1, len(METRICS))
    colours = matplotlib.colormaps["tab10"]
    x = np.arange(len(conditions))
    width = 0.8 / len(methods)
    for ax, metric in zip(axes, METRICS, strict=True):
        for i, m in enumerate(methods):
            ax.bar(x + (i - (len(methods) - 1) / 2) * width,
                   [results_by_condition[c][m][metric] for c in conditions], width,
                   color=colours(i % 10), label=_method_name(m))
        ax.set_xticks(x, conditions, rotation=20, ha="right")
        ax.set_title(_TITLES[metric])
        ax.set_ylabel(_Y_LABELS[metric], fontsize=9)
    if "accuracy" in METRICS:
        axes[METRICS.index("accuracy")].set_ylim(0, 1)
    fig.legend(*axes[0].get_legend_handles_labels(), loc="outside upper center",
               ncols=len(methods), fontsize=9)
    if not scalar:
        ax = right.subplots()
        ax.set_axis_off()  # per-intention weights: too many bars to read
        ax.text(0.5, 0.5, "weights per intention:\nsee results.json" if any(weights) else
                "no per-modality\nweights learned", ha="center", va="center", fontsize=9,
                transform=ax.transAxes)
        return fig
    modalities = list(weights[0])
    short = {full: s for s, full in (abbreviations or {}).items()}
    ticks = [short.get(n, n) for n in modalities]
    waxes = right.subplots(1, len(conditions), sharey=True, squeeze=False)[0]
    for ax, condition, w in zip(waxes, conditions, weights, strict=True):
        ax.bar(np.arange(len(modalities)), [w[n] for n in modalities], 0.7, color="0.55")
        ax.axhline(1.0, color="k", lw=0.8, ls="--")  # the IOP
        ax.set_xticks(np.arange(len(modalities)), ticks,
                      rotation=0 if all(t in short.values() for t in ticks) else 90)
        ax.set_title(condition, fontsize=9)
    waxes[0].set_ylabel("learned weight (dashed: IOP = 1)", fontsize=9)
    note = key({s: f for s, f in (abbreviations or {}).items() if f in modalities})
    right.suptitle("weight per modality", fontsize=10)
    if note:
        right.supxlabel(note, fontsize=8)
    return fig
