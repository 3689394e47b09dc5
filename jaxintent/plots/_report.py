"""Figures of the main job's evaluation: subsets, entropies, calibration, confusions."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import jax.numpy as jnp
import matplotlib
import numpy as np
from matplotlib.figure import Figure

from jaxintent import metrics


def subsets(labels: Sequence[str], accuracy, entropy_mean, entropy_std, score_difference_mean,
            score_difference_std, *, num_intentions: int,
            paper_accuracy: Mapping[str, float]) -> Figure:
    """Fig. 3 of Trick et al. (2019): accuracy, entropy and score difference of each subset.

    Args:
      labels: S short subset names such as ``"Sp+Ge"``, in drawing order.
      accuracy: [S] test accuracy of each subset.
      entropy_mean, entropy_std: [S] mean and standard deviation over test episodes of the
        fused distribution's entropy (nats).
      score_difference_mean, score_difference_std: [S] the same for the score difference
        (top-1 minus top-2 probability).
      num_intentions: K, for the maximum entropy line at log K.
      paper_accuracy: subset label → the accuracy the paper reports (red diamonds); labels
        it lacks get none.

    Returns:
      A figure of three panels sharing the subset axis.
    """
    labels = list(labels)
    x = np.arange(len(labels))
    fig = Figure(figsize=(11, 9))
    axes = fig.subplots(3, 1, sharex=True)
    axes[0].bar(x, np.asarray(accuracy), color="tab:blue")
    paper = [(i, paper_accuracy[n]) for i, n in enumerate(labels) if n in paper_accuracy]
    if paper:
        axes[0].scatter(*zip(*paper, strict=True), color="tab:red", zorder=3, marker="D",
                        label="paper (Trick et al. 2019)")
        axes[0].legend(loc="lower right")
    axes[0].set_ylabel("accuracy")
    axes[0].set_ylim(0, 1.05)
    for ax, mean, std, name in ((axes[1], entropy_mean, entropy_std, "entropy (nats)"),
                                (axes[2], score_difference_mean, score_difference_std,
                                 "score difference")):
        ax.bar(x, np.asarray(mean), yerr=np.asarray(std), capsize=3, color="tab:gray")
        ax.set_ylabel(name)
    log_k = np.log(num_intentions)
    axes[1].axhline(log_k, color="k", lw=0.8, ls="--")
    axes[1].text(len(labels) - 0.5, log_k, "log K", va="bottom", ha="right")
    axes[2].set_xticks(x, labels, rotation=45, ha="right")
    axes[0].set_title(f"All {len(labels)} modality subsets, fused by the Independent Opinion "
                      "Pool (bars: mean ± std over test episodes)")
    fig.tight_layout()
    return fig


def entropy_per_example(panels: Mapping[str, Sequence[tuple[str, np.ndarray]]],
                        labels: np.ndarray, intentions: Sequence[str]) -> Figure:
    """Fig. 4 of Trick et al. (2019): the entropy of every test episode, per subset.

    Args:
      panels: one panel per key (``"speech"`` → the subsets containing speech), each a
        sequence of (subset label, [N] per-episode entropy in nats).
      labels: [N] true intention index of each episode (the points' colour).
      intentions: K intention names, for the legend.

    Returns:
      A figure of ``len(panels)`` panels side by side sharing the entropy axis. The
      horizontal jitter is drawn from a generator seeded 0 in each panel.
    """
    labels = np.asarray(labels)
    cmap = matplotlib.colormaps["tab10"]
    fig = Figure(figsize=(6.5 * len(panels), 4.5))
    axes = fig.subplots(1, len(panels), sharey=True, squeeze=False)[0]
    for ax, (key, chosen) in zip(axes, panels.items(), strict=True):
        rng = np.random.default_rng(0)  # horizontal jitter only
        for i, (_, entropy) in enumerate(chosen):
            h = np.asarray(entropy)
            jitter = rng.uniform(-0.25, 0.25, len(h))
            for k in range(len(intentions)):
                sel = labels == k
                ax.scatter(i + jitter[sel], h[sel], s=10, color=cmap(k % 10),
                           label=intentions[k] if i == 0 else None)
        ax.set_xticks(range(len(chosen)), [name for name, _ in chosen], rotation=45,
                      ha="right")
        ax.set_title(f"combinations containing {key}")
    axes[0].set_ylabel("entropy per test episode (nats)")
    axes[-1].legend(title="intention", bbox_to_anchor=(1.01, 1), loc="upper left", fontsize=8)
    fig.tight_layout()
    return fig


def reliability_diagrams(panels: Sequence[tuple[str, np.ndarray, float]], labels: np.ndarray,
                         *, num_bins: int = 10) -> Figure:
    """Reliability diagrams on equal-width bins of the maximum probability.

    Args:
      panels: one panel each, (subset label, [N, K] fused log-probabilities, ECE). The
        ECE is printed as given, so say in it how many bins it was computed with if that
        differs from ``num_bins``.
      labels: [N] true intention index.
      num_bins: B, bins over [0, 1] (see :func:`jaxintent.metrics.calibration_bins`).

    Returns:
      A figure of ``len(panels)`` panels side by side; empty bins draw no bar.
    """
    labels = jnp.asarray(labels)
    fig = Figure(figsize=(3.2 * len(panels), 3.4))
    axes = fig.subplots(1, len(panels), sharey=True, squeeze=False)[0]
    centers = (np.arange(num_bins) + 0.5) / num_bins
    for ax, (name, log_probs, ece) in zip(axes, panels, strict=True):
        _, acc, count = (np.asarray(a) for a in
                         metrics.calibration_bins(jnp.asarray(log_probs), labels, num_bins))
        keep = count > 0
        ax.bar(centers[keep], acc[keep], width=1 / num_bins, edgecolor="k", alpha=0.7)
        ax.plot([0, 1], [0, 1], "k--", lw=0.8)
        ax.set_title(f"{name}  ECE {ece:.2f}")
        ax.set_xlabel("confidence (max probability)")
        ax.set_xlim(0, 1)
        ax.set_ylim(0, 1)
    axes[0].set_ylabel("accuracy")
    fig.tight_layout()
    return fig


def risk_coverage(curves: Sequence[tuple[str, np.ndarray, float, int]],
                  labels: np.ndarray) -> Figure:
    """Selective risk against coverage (max-probability confidence), one curve per subset.

    Args:
      curves: (subset label, [N, K] fused log-probabilities, AURC, subset size). Colour
        (viridis) and line width grow with the subset size, from 1 to the largest given.
      labels: [N] true intention index.

    Returns:
      A figure of one panel.
    """
    labels = jnp.asarray(labels)
    fig = Figure(figsize=(7, 5))
    ax = fig.subplots()
    cmap = matplotlib.colormaps["viridis"]
    largest = max((size for *_, size in curves), default=1)
    for name, log_probs, aurc, size in curves:
        cov, risk, _ = metrics.risk_coverage(jnp.asarray(log_probs), labels)
        ax.plot(np.asarray(cov), np.asarray(risk), color=cmap((size - 1) / max(largest - 1, 1)),
                lw=0.8 + 0.5 * size, label=f"{name} (AURC {aurc:.3f})")
    ax.set_xlabel("coverage")
    ax.set_ylabel("selective risk (error rate of kept episodes)")
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    return fig


def confusions(panels: Sequence[tuple[str, np.ndarray, float]],
               intentions: Sequence[str]) -> Figure:
    """Confusion matrices side by side, with the non-zero counts written in.

    Args:
      panels: one panel each, (subset label, [K, K] int counts with rows the true and
        columns the predicted intention, accuracy).
      intentions: K intention names, for the ticks.

    Returns:
      A figure of ``len(panels)`` panels side by side.
    """
    names = list(intentions)
    # Compressed (constrained for fixed-aspect axes), not tight, layout: tight_layout and
    # plain constrained layout leave titles and "predicted" labels of square image axes
    # partly off a canvas this short.
    fig = Figure(figsize=(3.6 * len(panels), 3.9), layout="compressed")
    axes = fig.subplots(1, len(panels), squeeze=False)[0]
    for p, (ax, (name, confusion, acc)) in enumerate(zip(axes, panels, strict=True)):
        c = np.asarray(confusion)
        ax.imshow(c, cmap="Blues")
        for (i, j), v in np.ndenumerate(c):
            if v:
                ax.text(j, i, str(v), ha="center", va="center", fontsize=6)
        ax.set_xticks(range(len(names)), names, rotation=90, fontsize=7)
        ax.set_yticks(range(len(names)), names if p == 0 else [], fontsize=7)
        ax.set_title(f"{name}  acc {acc:.2f}")
        ax.set_xlabel("predicted")
    axes[0].set_ylabel("true")
    return fig
