"""Figures of the main job's evaluation: subsets, entropies, calibration, confusions."""

from __future__ import annotations

import inspect
from collections.abc import Mapping, Sequence

import jax.numpy as jnp
import matplotlib
import numpy as np
from matplotlib.figure import Figure

from jaxintent import metrics
from jaxintent.plots._common import key, with_key

# The bins of jaxintent.metrics.ece (and of the ECE the pipeline reports), so that a
# reliability diagram shows the bins its ECE was computed on.
ECE_BINS: int = inspect.signature(metrics.ece).parameters["num_bins"].default
WHISKERS = (5, 95)  # percentiles of the per-episode values the box plots' whiskers reach


def subsets(labels: Sequence[str], accuracy, entropy: Sequence[np.ndarray],
            score_difference: Sequence[np.ndarray], *, num_intentions: int,
            paper_accuracy: Mapping[str, float],
            accuracy_interval: Sequence[tuple[float, float]] | None = None,
            abbreviations: Mapping[str, str] | None = None) -> Figure:
    """Fig. 3 of Trick et al. (2019): accuracy, entropy and score difference of each subset.

    The paper draws entropy and score difference as mean ± std bars, which run below
    zero for skewed per-episode values; here they are box plots of the per-episode values
    (quartiles, median, whiskers at the 5th and 95th percentile, a dot at the mean), so
    they stay inside the support [0, log K] and [0, 1].

    Args:
      labels: S short subset names such as ``"Sp+Ge"``, in drawing order.
      accuracy: [S] test accuracy of each subset.
      entropy: S arrays [N], the fused distribution's entropy (nats) per test episode.
      score_difference: S arrays [N], the score difference (top-1 minus top-2
        probability) per test episode.
      num_intentions: K, for the maximum entropy line at log K.
      paper_accuracy: subset label → the accuracy the paper reports (red diamonds); labels
        it lacks get none.
      accuracy_interval: S (low, high) intervals of the accuracy (e.g. the 95 % bootstrap
        interval of ``SubsetMetrics.intervals["accuracy"]``), drawn as error bars; None
        draws none and says so in the panel's title.
      abbreviations: short name → modality (``{"Sp": "speech"}``), explained under the
        subset axis.

    Returns:
      A figure of three panels sharing the subset axis.
    """
    labels = list(labels)
    x = np.arange(len(labels))
    accuracy = np.asarray(accuracy, float)
    fig = Figure(figsize=(11, 9.5), layout="constrained")
    axes = fig.subplots(3, 1, sharex=True)
    if accuracy_interval is None:
        yerr, what = None, "test accuracy (no interval given)"
    else:
        low, high = np.asarray(accuracy_interval, float).T
        yerr = np.stack([np.maximum(accuracy - low, 0), np.maximum(high - accuracy, 0)])
        what = "test accuracy with its 95 % bootstrap interval over episodes"
    axes[0].bar(x, accuracy, yerr=yerr, capsize=3, color="tab:blue", ecolor="k",
                label="this run")
    paper = [(i, paper_accuracy[n]) for i, n in enumerate(labels) if n in paper_accuracy]
    if paper:
        axes[0].scatter(*zip(*paper, strict=True), color="tab:red", zorder=3, marker="D",
                        label="paper (Trick et al. 2019)")
    axes[0].set_ylabel("accuracy (fraction correct)")
    axes[0].set_ylim(0, 1.05)
    axes[0].set_title(what, fontsize=10, loc="left")
    # Above the panel, where no bar can be: a legend inside hid the tallest bars.
    axes[0].legend(loc="lower right", bbox_to_anchor=(1.0, 1.0), ncols=2, fontsize=8,
                   frameon=False, borderaxespad=0.2)
    log_k = float(np.log(num_intentions))
    box = "per test episode: box quartiles and median, whiskers {}–{} %, dot mean"
    for ax, values, name, top in ((axes[1], entropy, "entropy (nats)", log_k),
                                  (axes[2], score_difference, "score difference", 1.0)):
        ax.boxplot([np.asarray(v, float) for v in values], positions=x, widths=0.6,
                   whis=WHISKERS, showfliers=False, showmeans=True, manage_ticks=False,
                   patch_artist=True, boxprops={"facecolor": "0.85"},
                   medianprops={"color": "k"},
                   meanprops={"marker": "o", "markerfacecolor": "k", "markeredgecolor": "k",
                              "markersize": 3})
        ax.set_ylabel(name)
        ax.set_ylim(-0.02 * top, 1.15 * top)
        ax.set_title(f"{name.split(' (')[0]} {box.format(*WHISKERS)}", fontsize=10,
                     loc="left")
    axes[1].axhline(log_k, color="k", lw=0.8, ls="--")
    # Inside the frame, left of the line's right end: the all-modality boxes sit at 0.
    axes[1].text(len(labels) - 0.6, log_k + 0.02 * log_k,
                 f"log K = {log_k:.2f}: uniform over K = {num_intentions}",
                 va="bottom", ha="right", fontsize=8)
    axes[2].set_xticks(x, labels, rotation=45, ha="right")
    axes[2].set_xlim(-0.6, len(labels) - 0.4)
    note = key(abbreviations)
    axes[2].set_xlabel(f"modality subset ({note})" if note else "modality subset")
    fig.suptitle(f"All {len(labels)} modality subsets, fused by the Independent Opinion "
                 f"Pool ({len(np.asarray(entropy[0])) if len(entropy) else 0} test episodes)")
    return fig


def entropy_per_example(panels: Mapping[str, Sequence[tuple[str, np.ndarray]]],
                        labels: np.ndarray, intentions: Sequence[str], *,
                        abbreviations: Mapping[str, str] | None = None) -> Figure:
    """Fig. 4 of Trick et al. (2019): the entropy of every test episode, per subset.

    Args:
      panels: one panel per key (``"speech"`` → the subsets containing speech), each a
        sequence of (subset label, [N] per-episode entropy in nats).
      labels: [N] true intention index of each episode (the points' colour).
      intentions: K intention names, for the legend.
      abbreviations: short name → modality, explained under the subset axes.

    Returns:
      A figure of ``len(panels)`` panels side by side sharing the entropy axis. The
      horizontal jitter is drawn from a generator seeded 0 in each panel.
    """
    labels = np.asarray(labels)
    cmap = matplotlib.colormaps["tab10"]
    fig = Figure(figsize=(6.5 * len(panels) + 1.2, 4.8), layout="constrained")
    axes = fig.subplots(1, len(panels), sharey=True, squeeze=False)[0]
    for ax, (anchor, chosen) in zip(axes, panels.items(), strict=True):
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
        ax.set_title(f"combinations containing {anchor}")
    axes[0].set_ylabel("entropy per test episode (nats)")
    axes[-1].legend(title="true intention", bbox_to_anchor=(1.01, 1), loc="upper left",
                    fontsize=8)
    note = key(abbreviations)
    fig.supxlabel(f"modality subset, one dot per test episode ({note})" if note
                  else "modality subset, one dot per test episode", fontsize=10)
    return fig


def reliability_diagrams(panels: Sequence[tuple[str, np.ndarray, float]], labels: np.ndarray,
                         *, num_bins: int = ECE_BINS,
                         abbreviations: Mapping[str, str] | None = None) -> Figure:
    """Reliability diagrams on equal-width bins of the maximum probability, with counts.

    Args:
      panels: one panel each, (subset label, [N, K] fused log-probabilities, ECE). The
        ECE is printed as given; compute it with the same ``num_bins`` (15, as
        :func:`jaxintent.metrics.ece`), which the figure's title names.
      labels: [N] true intention index.
      num_bins: B, bins over [0, 1] (see :func:`jaxintent.metrics.calibration_bins`).
      abbreviations: short name → modality, explained in the title.

    Returns:
      A figure of two rows of ``len(panels)`` panels: above, each bin's accuracy (empty
      bins draw no bar) against the diagonal of perfect calibration; below, the number
      of episodes in each bin, so that a bar resting on one or two episodes shows as such.
    """
    labels_j = jnp.asarray(labels)
    fig = Figure(figsize=(3.2 * len(panels) + 0.6, 4.9), layout="constrained")
    axes = fig.subplots(2, len(panels), sharex=True, sharey="row", squeeze=False,
                        height_ratios=(3, 1.2))
    centers = (np.arange(num_bins) + 0.5) / num_bins
    for p, (name, log_probs, ece) in enumerate(panels):
        top, bottom = axes[0, p], axes[1, p]
        _, acc, count = (np.asarray(a) for a in
                         metrics.calibration_bins(jnp.asarray(log_probs), labels_j, num_bins))
        keep = count > 0
        top.bar(centers[keep], acc[keep], width=1 / num_bins, edgecolor="k",
                color="tab:blue", alpha=0.7)
        top.plot([0, 1], [0, 1], "k--", lw=0.8)
        top.set_title(f"{name}  ECE {ece:.2f}")
        top.set_xlim(0, 1)
        top.set_ylim(0, 1)
        bottom.bar(centers[keep], count[keep], width=1 / num_bins, edgecolor="k",
                   color="0.6")
        bottom.set_xlabel("confidence (max probability)")
    axes[0, 0].set_ylabel("accuracy in bin")
    axes[1, 0].set_ylabel("episodes")
    fig.suptitle(with_key(f"Calibration of the fused distributions: {num_bins} equal-width "
                          "confidence bins (as the ECE); below, test episodes per bin",
                          abbreviations), fontsize=10)
    return fig


def risk_coverage(curves: Sequence[tuple[str, np.ndarray, float, int]],
                  labels: np.ndarray, *,
                  abbreviations: Mapping[str, str] | None = None) -> Figure:
    """Selective risk against coverage (max-probability confidence), one curve per subset.

    The single modalities (one colour each) and the fusion of the most modalities given
    (black) are drawn prominently; every other combination is a thin grey line behind
    them, for context.

    Args:
      curves: (subset label, [N, K] fused log-probabilities, AURC, subset size), drawn in
        the order given.
      labels: [N] true intention index.
      abbreviations: short name → modality, explained in the title.

    Returns:
      A figure of one panel, its legend to the right of the curves.
    """
    labels_j = jnp.asarray(labels)
    fig = Figure(figsize=(8.5, 5), layout="constrained")
    ax = fig.subplots()
    colours = matplotlib.colormaps["tab10"]
    largest = max((size for *_, size in curves), default=1)
    others = sum(1 for *_, size in curves if 1 < size < largest)
    singles, grey = 0, 0
    for name, log_probs, aurc, size in curves:
        cov, risk, _ = metrics.risk_coverage(jnp.asarray(log_probs), labels_j)
        cov, risk = np.asarray(cov), np.asarray(risk)
        if size == largest:
            ax.plot(cov, risk, color="k", lw=2.6, zorder=4, label=f"{name} (AURC {aurc:.3f})")
        elif size == 1:
            ax.plot(cov, risk, color=colours(singles % 10), lw=1.8, zorder=3,
                    label=f"{name} (AURC {aurc:.3f})")
            singles += 1
        else:
            ax.plot(cov, risk, color="0.65", lw=0.8, alpha=0.7, zorder=2,
                    label="_nolegend_" if grey else
                    f"other {others} combination{'' if others == 1 else 's'}")
            grey += 1
    ax.set_xlabel("coverage (fraction of test episodes kept, most confident first)")
    ax.set_ylabel("selective risk (error rate of kept episodes)")
    ax.set_xlim(0, 1.01)
    ax.set_ylim(-0.02, 1.02)
    ax.grid(alpha=0.3)
    ax.set_title(with_key("Risk against coverage, confidence = max probability",
                          abbreviations), fontsize=10)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8,
              title="subset (area under curve)", title_fontsize=8)
    return fig


def confusions(panels: Sequence[tuple[str, np.ndarray, float]],
               intentions: Sequence[str], *,
               abbreviations: Mapping[str, str] | None = None) -> Figure:
    """Confusion matrices side by side, with the non-zero counts written in.

    All panels share one colour scale (0 to the largest count of any panel), and a count
    is written in white where its cell is darker than the middle of that scale.

    Args:
      panels: one panel each, (subset label, [K, K] int counts with rows the true and
        columns the predicted intention, accuracy).
      intentions: K intention names, for the ticks.
      abbreviations: short name → modality; a panel whose label is one of them is titled
        with the modality's name too (``"speech (Sp)"``), which explains the short names
        of the combined panels.

    Returns:
      A figure of ``len(panels)`` panels side by side.
    """
    names = list(intentions)
    counts = [np.asarray(c) for _, c, _ in panels]
    vmax = max((int(c.max()) for c in counts), default=1) or 1
    full = dict(abbreviations or {})
    # Compressed (constrained for fixed-aspect axes), not tight, layout: tight_layout and
    # plain constrained layout leave titles and "predicted" labels of square image axes
    # partly off a canvas this short. It places a suptitle over the panel titles, so the
    # figure has none: the axis labels say what the cells count.
    fig = Figure(figsize=(3.0 * len(panels) + 0.8, 4.3), layout="compressed")
    axes = fig.subplots(1, len(panels), squeeze=False)[0]
    for p, (ax, (name, _, acc), c) in enumerate(zip(axes, panels, counts, strict=True)):
        ax.imshow(c, cmap="Blues", vmin=0, vmax=vmax)
        for (i, j), v in np.ndenumerate(c):
            if v:
                ax.text(j, i, str(v), ha="center", va="center", fontsize=7,
                        color="w" if v > vmax / 2 else "k")
        ax.set_xticks(range(len(names)), names, rotation=90, fontsize=7)
        ax.set_yticks(range(len(names)), names if p == 0 else [], fontsize=7)
        title = f"{full[name]} ({name})" if name in full else name
        ax.set_title(f"{title}  acc {acc:.2f}", fontsize=10)
        ax.set_xlabel("predicted intention")
    axes[0].set_ylabel("true intention (test episodes)")
    return fig
