"""Accuracy, uncertainty and calibration of intention distributions.

Every function takes log-probabilities ``[..., K]`` (last axis over intentions) and, where
needed, integer labels ``[...]``; all are vectorised and jit-able. Entropies are in nats.

References:
  Trick et al. (2019) use accuracy, Shannon entropy and the score difference (top-1 minus
  top-2 probability). Guo et al. (2017) for ECE with equal-width bins; Geifman et al.
  (2019) for the risk–coverage curve and its area (AURC).
"""

from __future__ import annotations

import functools
from typing import Literal

import jax
import jax.numpy as jnp

ConfidenceMeasure = Literal["max_probability", "entropy", "score_difference"]
CONFIDENCE_MEASURES: tuple[str, ...] = ("max_probability", "entropy", "score_difference")


def correct(log_probs: jax.Array, labels: jax.Array) -> jax.Array:
    """[...] bool: the most probable intention is the true one (ties: the first)."""
    return jnp.argmax(log_probs, axis=-1) == labels


def accuracy(log_probs: jax.Array, labels: jax.Array) -> jax.Array:
    """Fraction of examples whose most probable intention is the true one."""
    return jnp.mean(correct(log_probs, labels))


def entropy(log_probs: jax.Array) -> jax.Array:
    """[...] Shannon entropy −Σ p log p in nats, in [0, log K]; 0 · log 0 = 0."""
    p = jnp.exp(log_probs)
    # Replace -inf before multiplying so that neither value nor gradient becomes NaN.
    safe = jnp.where(p > 0, log_probs, 0.0)
    return -jnp.sum(p * safe, axis=-1)


def score_difference(log_probs: jax.Array) -> jax.Array:
    """[...] top-1 minus top-2 probability, in [0, 1]."""
    top2 = jax.lax.top_k(jnp.exp(log_probs), 2)[0]
    return top2[..., 0] - top2[..., 1]


def max_probability(log_probs: jax.Array) -> jax.Array:
    """[...] probability of the most probable intention."""
    return jnp.exp(jnp.max(log_probs, axis=-1))


def confidence(log_probs: jax.Array, measure: str) -> jax.Array:
    """[...] confidence, larger = more certain: max probability, −entropy or score difference.

    ``measure`` is one of :data:`CONFIDENCE_MEASURES` (a :data:`ConfidenceMeasure`), a
    Python string (static under ``jit``); configs name it, so any other string is a
    ``ValueError`` here rather than a type error.
    """
    if measure == "max_probability":
        return max_probability(log_probs)
    if measure == "entropy":
        return -entropy(log_probs)
    if measure == "score_difference":
        return score_difference(log_probs)
    raise ValueError(f"unknown confidence measure {measure!r}; use one of {CONFIDENCE_MEASURES}")


def nll_per_example(log_probs: jax.Array, labels: jax.Array) -> jax.Array:
    """[...] negative log-likelihood of each example's true intention (nats)."""
    return -jnp.take_along_axis(log_probs, labels[..., None], axis=-1)[..., 0]


def nll(log_probs: jax.Array, labels: jax.Array) -> jax.Array:
    """Mean negative log-likelihood of the true intention (nats)."""
    return jnp.mean(nll_per_example(log_probs, labels))


def brier(log_probs: jax.Array, labels: jax.Array) -> jax.Array:
    """Mean multi-class Brier score Σ_k (p_k − [y = k])², in [0, 2]."""
    p = jnp.exp(log_probs)
    onehot = jax.nn.one_hot(labels, p.shape[-1], dtype=p.dtype)
    return jnp.mean(jnp.sum((p - onehot) ** 2, axis=-1))


@functools.partial(jax.jit, static_argnames="num_bins")
def calibration_bins(log_probs: jax.Array, labels: jax.Array, num_bins: int = 15):
    """Equal-width bins on the max probability: the data of a reliability diagram.

    Args:
      log_probs: [N, K]; labels: [N].
      num_bins: bins over [0, 1]; bin b holds confidences in (b/B, (b+1)/B].

    Returns:
      ``(confidence, accuracy, count)``, each [num_bins]: mean confidence and accuracy of
      each bin (0 where empty) and the number of examples in it.
    """
    conf = max_probability(log_probs)
    hit = correct(log_probs, labels).astype(conf.dtype)
    # ceil(conf * B) - 1 puts a confidence of exactly b/B in bin b-1, as Guo et al.
    idx = jnp.clip(jnp.ceil(conf * num_bins).astype(jnp.int32) - 1, 0, num_bins - 1)
    count = jax.ops.segment_sum(jnp.ones_like(conf), idx, num_segments=num_bins)
    conf_sum = jax.ops.segment_sum(conf, idx, num_segments=num_bins)
    hit_sum = jax.ops.segment_sum(hit, idx, num_segments=num_bins)
    safe = jnp.maximum(count, 1.0)
    return conf_sum / safe, hit_sum / safe, count


def ece(log_probs: jax.Array, labels: jax.Array, num_bins: int = 15) -> jax.Array:
    """Expected calibration error ``Σ_b (n_b / N) |acc_b − conf_b|`` (equal-width bins)."""
    conf, acc, count = calibration_bins(log_probs, labels, num_bins)
    return jnp.sum(count * jnp.abs(acc - conf)) / jnp.sum(count)


@functools.partial(jax.jit, static_argnames="measure")
def risk_coverage(log_probs: jax.Array, labels: jax.Array,
                  measure: ConfidenceMeasure = "max_probability"):
    """Selective risk against coverage when keeping the most confident examples first.

    Args:
      log_probs: [N, K]; labels: [N]; measure: confidence measure (see ``confidence``).

    Returns:
      ``(coverage, risk, threshold)``, each [N]: keeping the k most confident examples
      covers k/N of them with error rate ``risk[k-1]``; ``threshold[k-1]`` is the k-th
      largest confidence. Ties are broken by example order (a stable sort).
    """
    conf = confidence(log_probs, measure)
    order = jnp.argsort(-conf, stable=True)
    errors = (~correct(log_probs, labels))[order].astype(conf.dtype)
    kept = jnp.arange(1, conf.shape[0] + 1, dtype=conf.dtype)
    return kept / conf.shape[0], jnp.cumsum(errors) / kept, conf[order]


def aurc(log_probs: jax.Array, labels: jax.Array,
         measure: ConfidenceMeasure = "max_probability") -> jax.Array:
    """Area under the risk–coverage curve, (1/N) Σ_k risk_k (Geifman et al. 2019)."""
    return jnp.mean(risk_coverage(log_probs, labels, measure)[1])
