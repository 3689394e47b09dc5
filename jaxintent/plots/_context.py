"""Figure of the context-conditioned pool: each modality's learned weight against the
quality signals it was computed from."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import matplotlib
import numpy as np
from matplotlib.figure import Figure


def context_weights(context: Mapping, levels: Mapping[str, Sequence[int]] | None = None,
                    level_names: Sequence[str] = ()) -> Figure:
    """Learned weight against each quality signal, one panel per modality and signal.

    Args:
      context: a ``"context"`` entry of ``reliability.compare_methods`` (test episodes):
        ``"weights"`` modality → [N] weights (``None`` where unavailable) and
        ``"quality"`` modality → signal → [N] values (``None`` where unavailable).
      levels: modality → [N] index into ``level_names`` of the degradation level each
        test episode drew for that modality (the mixed condition); dots are coloured by
        it. ``None``: one colour.
      level_names: the levels' names (``clean``, ``noisy``, ``harsh``).

    Returns:
      A figure with one row per modality that has signals, one panel per signal; the
      dashed line is the IOP's weight 1.
    """
    quality = {m: s for m, s in context["quality"].items() if s}
    if not quality:
        raise ValueError("context_weights: no modality has quality signals to plot")
    columns = max(len(s) for s in quality.values())
    fig = Figure(figsize=(3.2 * columns, 2.5 * len(quality) + 0.6), layout="constrained")
    axes = fig.subplots(len(quality), columns, squeeze=False)
    names = list(level_names) if levels else []
    colours = {n: matplotlib.colormaps["tab10"](i)
               for i, n in enumerate(names)}
    for row, (modality, signals) in zip(axes, quality.items(), strict=True):
        w = np.array([np.nan if v is None else v for v in context["weights"][modality]])
        for ax, (signal, values) in zip(row, signals.items(), strict=False):
            x = np.array([np.nan if v is None else v for v in values])
            tag = np.asarray((levels or {}).get(modality, np.zeros(len(x), int)))
            for i, name in enumerate(names or [""]):
                pick = (tag == i) if names else np.ones(len(x), bool)
                ax.scatter(x[pick], w[pick], s=10, alpha=0.7, color=colours.get(name, "C0"),
                           label=name or None)
            ax.axhline(1.0, color="grey", ls="--", lw=0.8)
            ax.set_xlabel(_LABELS.get(signal, signal), fontsize=9)
            ax.set_ylabel(f"{modality} weight", fontsize=9)
        for ax in row[len(signals):]:
            ax.set_axis_off()
    if names:
        handles, labels = axes[0, 0].get_legend_handles_labels()
        fig.legend(handles, labels, loc="outside upper center", ncols=len(names),
                   fontsize=9, title="the modality's degradation level (mixed condition)")
    return fig


_LABELS = {"snr_db": "estimated SNR (dB)", "keyword_margin": "best − 2nd keyword score",
           "missing_fraction": "share of gaze samples missing",
           "spread_deg": "gaze-ray spread (°)", "nearest_deg": "mean ray to nearest target (°)",
           "log_likelihood": "end point log-lik. per axis (nats)",
           "detected": "objects detected", "in_area": "objects in the working area"}

