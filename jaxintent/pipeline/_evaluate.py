"""The paper's measures and calibration measures of every modality subset."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jaxintent import intervals, metrics
from jaxintent._evaluate_subsets import evaluate_subsets
from jaxintent.fusion import fuse_subsets, subset_masks


class SubsetMetrics(NamedTuple):
    """One modality subset's fused distributions, measured on N labelled episodes.

    Variances are over episodes (ddof = 0); entropies in nats.
    """

    modalities: tuple[str, ...]
    accuracy: float
    entropy_mean: float
    entropy_var: float
    score_difference_mean: float
    score_difference_var: float
    nll: float
    ece: float                      # 15 equal-width bins
    brier: float
    aurc: float                     # by maximum probability
    confusion: np.ndarray           # [K, K] int, rows true, columns predicted
    entropy: np.ndarray             # [N] per episode
    score_difference: np.ndarray    # [N] per episode
    prediction: np.ndarray          # [N] most probable intention per episode
    nll_per_example: np.ndarray     # [N] −log p(true intention) per episode
    intervals: dict[str, intervals.Interval]  # 95 % bootstrap over episodes, by measure

    @property
    def size(self) -> int:
        return len(self.modalities)

    def to_json(self) -> dict[str, Any]:
        return {
            "modalities": list(self.modalities), "accuracy": self.accuracy,
            "entropy_mean": self.entropy_mean, "entropy_var": self.entropy_var,
            "score_difference_mean": self.score_difference_mean,
            "score_difference_var": self.score_difference_var,
            "nll": self.nll, "ece": self.ece, "brier": self.brier, "aurc": self.aurc,
            "confusion": self.confusion.tolist(),
            "per_example": {"entropy": self.entropy.tolist(),
                            "score_difference": self.score_difference.tolist(),
                            "prediction": self.prediction.tolist(),
                            "nll": self.nll_per_example.tolist()},
            "intervals": {k: v.to_json() for k, v in self.intervals.items()},
        }


class SubsetEvaluation(NamedTuple):
    """Every subset's fused distributions and measures."""

    names: tuple[tuple[str, ...], ...]  # S subsets, by size then modality order
    fused: jax.Array                    # [S, N, K] fused log-probabilities
    metrics: tuple[SubsetMetrics, ...]  # S

    def by_name(self) -> dict[tuple[str, ...], jax.Array]:
        """Subset -> its fused log-probabilities [N, K]."""
        return dict(zip(self.names, self.fused, strict=True))


def evaluate_all_subsets(log_probs, mask, labels, modalities: Sequence[str]
                         ) -> SubsetEvaluation:
    """Fuses all 2^M − 1 subsets in one jitted call and measures each.

    Args:
      log_probs: [N, M, K]; mask: [N, M] bool; labels: [N] int.
      modalities: the M names (the order of the M axis).
    """
    names, _ = subset_masks(tuple(modalities))
    fused = fuse_subsets(jnp.asarray(log_probs), jnp.asarray(mask))
    summary = evaluate_subsets(jnp.asarray(log_probs), jnp.asarray(labels), jnp.asarray(mask))
    return SubsetEvaluation(names, fused, subset_metrics(fused, labels, names, summary))


def subset_metrics(fused: jax.Array, labels, names: Sequence[tuple[str, ...]],
                   summary) -> tuple[SubsetMetrics, ...]:
    """The measures of each subset's fused distributions.

    Args:
      fused: [S, N, K] fused log-probabilities; labels: [N]; names: S tuples of modalities.
      summary: ``jaxintent.evaluate_subsets`` of the same examples: the aggregate measures
        are its (computed without the [S, N, K] tensor); the per-episode values, the
        confusion matrices and the bootstrap intervals come from ``fused``.
    """
    labels = jnp.asarray(labels)
    aurc = np.asarray(summary.aurc())
    rows = []
    for i, (name, lp) in enumerate(zip(names, fused, strict=True)):
        h = np.asarray(metrics.entropy(lp))
        sd = np.asarray(metrics.score_difference(lp))
        pred = jnp.argmax(lp, axis=-1)
        k = lp.shape[-1]
        confusion = jnp.zeros((k, k), jnp.int32).at[labels, pred].add(1)
        nll = np.asarray(metrics.nll_per_example(lp, labels))
        per_example = {"accuracy": np.asarray(pred == labels, np.float64), "nll": nll,
                       "entropy_mean": h, "score_difference_mean": sd}
        rows.append(SubsetMetrics(
            modalities=tuple(name), accuracy=float(summary.accuracy[i]),
            entropy_mean=float(summary.entropy_mean[i]),
            entropy_var=float(summary.entropy_var[i]),
            score_difference_mean=float(summary.score_difference_mean[i]),
            score_difference_var=float(summary.score_difference_var[i]),
            nll=float(summary.nll[i]), ece=float(summary.ece[i]),
            brier=float(summary.brier[i]), aurc=float(aurc[i]),
            confusion=np.asarray(confusion), entropy=h, score_difference=sd,
            prediction=np.asarray(pred), nll_per_example=nll,
            intervals={k: intervals.bootstrap(v) for k, v in per_example.items()}))
    return tuple(rows)


def compare_to_reference(methods: dict[str, dict], reference: str = "iop"
                         ) -> dict[str, dict[str, intervals.Interval]]:
    """Paired intervals of each fusion method against ``reference`` on the same episodes.

    Args:
      methods: ``reliability.compare_methods`` output of one condition (each method with
        ``per_example`` NLL and correctness).

    Returns:
      method -> ``{"nll_difference", "nll_relative", "accuracy_difference"}``: the mean
      per-episode difference (method − reference), and the relative NLL change
      (``mean NLL / reference's − 1``), each with a 95 % paired bootstrap interval.
    """
    ref = methods[reference]["per_example"]
    out = {}
    for name, scores in methods.items():
        if name == reference:
            continue
        mine = scores["per_example"]
        out[name] = {
            "nll_difference": intervals.paired_bootstrap(mine["nll"], ref["nll"]),
            "nll_relative": intervals.paired_ratio(mine["nll"], ref["nll"]),
            "accuracy_difference": intervals.paired_bootstrap(mine["correct"],
                                                              ref["correct"])}
    return out

