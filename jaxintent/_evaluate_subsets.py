"""Every modality subset's metrics, accumulated over chunks of examples.

``fuse_subsets`` returns the [S, N, K] fused log-probabilities (540 MB at N = 10^6, S = 15,
K = 9). A user who wants only each subset's accuracy, NLL, entropy, score difference,
Brier score and calibration never needs them all at once: ``evaluate_subsets`` fuses one
chunk of examples for every subset, reduces it to per-subset statistics and merges those
into a running total inside ``lax.scan``, so memory stays O(chunk · S · K) and the only
O(S · N) outputs are the optional per-example confidences and correctness.

Means and variances are merged with the parallel algorithm of Chan, Golub & LeVeque
(1979): each chunk contributes its count, mean and sum of squared deviations M2, and

    n = n_a + n_b,  δ = μ_b − μ_a,  μ = μ_a + δ n_b / n,  M2 = M2_a + M2_b + δ² n_a n_b / n.

A float32 running sum of squares would lose the variance to cancellation at N = 10^8;
the merged M2 does not. Counts are int32 (exact up to 2^31 examples).
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax import lax

from jaxintent.fusion import _contributions, _subset_mask_array

NUM_BINS = 15  # as metrics.ece
# Examples per chunk when ``chunk=None``. On XLA:CPU a chunk's [K, S, chunk] intermediates
# (540 bytes an example at S = 15, K = 9) should stay in cache, and the chunk is measured as
# CPU_LANES equal parts side by side (vmapped), an axis XLA:CPU splits across its threads:
# 8 parts of 512 rows ran 1.4× one part of 1024 and 1.5× one of 8192 on a 2-core Xeon.
# A GPU needs many more rows to fill it, in one part.
DEFAULT_CHUNK = {"cpu": 4096}
DEFAULT_CHUNK_ACCELERATOR = 65536
CPU_LANES = 8


def default_chunk() -> int:
    """The examples per scan step ``evaluate_subsets`` takes on this backend by default."""
    return DEFAULT_CHUNK.get(jax.default_backend(), DEFAULT_CHUNK_ACCELERATOR)


# Backends that sum the calibration bins with segment_sum; the others use a one-hot.
_SEGMENT_SUM_BACKENDS = ("cpu",)
# Rows of the carried means and M2: the per-example quantities averaged for every subset.
_QUANTITIES = ("nll", "brier", "entropy", "score_difference")


class SubsetSummary(NamedTuple):
    """Every subset's metrics over N examples (S = 2^M − 1 subsets in ``subset_masks``
    order, B calibration bins). Variances are over examples (ddof = 0); entropies in nats.

    The fields are mergeable statistics: two summaries of disjoint examples combine by
    the count-weighted formulas in the module docstring (variance · count is M2).
    """

    count: jax.Array  # type: ignore[assignment]  # [] int32: N, the examples measured
    accuracy: jax.Array                # [S] fraction whose most probable intention is true
    nll: jax.Array                     # [S] mean −log p(true intention), nats
    brier: jax.Array                   # [S] mean Σ_k (p_k − [y = k])²
    entropy_mean: jax.Array            # [S] nats
    entropy_var: jax.Array             # [S] nats²
    score_difference_mean: jax.Array   # [S] top-1 minus top-2 probability
    score_difference_var: jax.Array    # [S]
    ece: jax.Array                     # [S] expected calibration error, B equal-width bins
    bin_count: jax.Array               # [S, B] int32 examples with max probability in bin b
    bin_confidence_sum: jax.Array      # [S, B] Σ max probability over bin b
    bin_correct_sum: jax.Array         # [S, B] int32 correct examples in bin b
    max_probability: jax.Array | None  # [S, N] per example; None if per_example=False
    correct: jax.Array | None          # [S, N] bool per example; None if per_example=False

    def aurc(self) -> jax.Array:
        """[S] area under the risk–coverage curve by max probability, as ``metrics.aurc``.

        Needs the per-example outputs (``per_example=True``).
        """
        if self.max_probability is None or self.correct is None:
            raise ValueError("aurc needs the per-example outputs: call evaluate_subsets "
                             "with per_example=True")
        return _aurc_all(self.max_probability, self.correct)


def _aurc(confidence, correct):
    """metrics.risk_coverage's risk (stable sort, most confident first), averaged."""
    order = jnp.argsort(-confidence, stable=True)
    errors = (~correct)[order].astype(confidence.dtype)
    kept = jnp.arange(1, confidence.shape[0] + 1, dtype=confidence.dtype)
    return jnp.mean(jnp.cumsum(errors) / kept)


_aurc_all = jax.jit(jax.vmap(_aurc))


class _Sums(NamedTuple):
    """The scan's carry: one chunk's (or the running) statistics."""

    count: jax.Array  # type: ignore[assignment]  # [] int32 valid examples (shadows
    #                   tuple.count, as optax's optimiser states' count does)
    correct: jax.Array       # [S] int32
    mean: jax.Array          # [Q, S] means of _QUANTITIES
    m2: jax.Array            # [Q, S] sums of squared deviations from the mean
    bin_count: jax.Array     # [S, B] int32
    bin_correct: jax.Array   # [S, B] int32
    bin_confidence: jax.Array  # [S, B] mean max probability of the bin's examples


def _merge_mean(mean_a, mean_b, n_a, n_b):
    """Chan et al.'s count-weighted mean and the δ² n_a n_b / n term of M2."""
    n_a, n_b = n_a.astype(mean_a.dtype), n_b.astype(mean_a.dtype)
    n = jnp.maximum(n_a + n_b, 1.0)
    delta = mean_b - mean_a
    return mean_a + delta * (n_b / n), delta * delta * (n_a * (n_b / n))


def _merge(a: _Sums, b: _Sums) -> _Sums:
    mean, cross = _merge_mean(a.mean, b.mean, a.count, b.count)
    bin_confidence, _ = _merge_mean(a.bin_confidence, b.bin_confidence, a.bin_count,
                                    b.bin_count)
    return _Sums(a.count + b.count, a.correct + b.correct, mean, a.m2 + b.m2 + cross,
                 a.bin_count + b.bin_count, a.bin_correct + b.bin_correct, bin_confidence)


def _merge_stacked(stacked: _Sums) -> _Sums:
    """The statistics of a [P, ...]-stacked ``_Sums`` merged in order along P."""
    total = jax.tree.map(lambda x: x[0], stacked)
    for p in range(1, jax.tree.leaves(stacked)[0].shape[0]):
        total = _merge(total, jax.tree.map(lambda x: x[p], stacked))  # noqa: B023
    return total


def _chunk_statistics(logits, labels, valid, num_bins):
    """Statistics of one chunk from its intention-major fused logits.

    Every reduction over the K intentions is written out as K elementwise steps over
    [S, C] slices: XLA fuses those into a few loops along the contiguous C axis, where
    a reduction over K (``max``, ``argmax``, ``top_k``, ``log_softmax``) would be its
    own pass over [S, C, K], and on XLA:CPU a slow one. With z = logits − max,
    e = exp(z) and T = Σ_k e_k, the fused distribution is e / T and

        max probability 1/T, NLL log T − z_y, Brier Σ_k e_k² / T² − 2 e_y / T + 1,
        entropy log T − Σ_k e_k z_k / T, score difference (1 − exp(z_(2))) / T,

    z_(2) being the second largest (ties give 0, as ``metrics.score_difference``).

    Args:
      logits: [K, S, C] unnormalised fused log-probabilities (``_subset_logits``);
        labels: [C] int; valid: [C] bool, False for rows that belong to another chunk
        (they contribute nothing).

    Returns:
      ``(_Sums, max_probability [S, C], correct [S, C] bool)``.
    """
    z, y = logits, labels[None, :]
    best, second = z[0], jnp.full_like(z[0], -jnp.inf)
    top = jnp.zeros(best.shape, jnp.int32)
    for k in range(1, z.shape[0]):
        second = jnp.maximum(second, jnp.minimum(best, z[k]))
        top = jnp.where(z[k] > best, k, top)  # strict: ties keep the first, as argmax
        best = jnp.maximum(best, z[k])
    shifted = z - best[None]
    e = jnp.exp(shifted)
    total, e_z, e_e = e[0], e[0] * shifted[0], e[0] * e[0]
    z_y = jnp.where(y == 0, shifted[0], 0.0)
    for k in range(1, z.shape[0]):
        total, e_z, e_e = total + e[k], e_z + e[k] * shifted[k], e_e + e[k] * e[k]
        z_y = z_y + jnp.where(y == k, shifted[k], 0.0)
    conf, log_total = 1.0 / total, jnp.log(total)
    values = jnp.stack([log_total - z_y,
                        e_e * conf * conf - 2.0 * jnp.exp(z_y) * conf + 1.0,
                        log_total - e_z * conf,
                        (1.0 - jnp.exp(second - best)) * conf])   # [Q, S, C]
    hit = top == y
    count = jnp.sum(valid, dtype=jnp.int32)
    keep = valid[None, None, :]
    mean = jnp.sum(jnp.where(keep, values, 0.0), axis=-1) / jnp.maximum(count, 1)
    # Two passes over the chunk (mean, then squared deviations): no cancellation.
    m2 = jnp.sum(jnp.where(keep, (values - mean[..., None]) ** 2, 0.0), axis=-1)
    counted_hit = hit & valid[None, :]
    bin_count, bin_correct, bin_sum = _bin_sums(conf, counted_hit, valid, num_bins)
    bin_confidence = bin_sum / jnp.maximum(bin_count, 1)
    sums = _Sums(count, jnp.sum(counted_hit, axis=-1, dtype=jnp.int32), mean, m2,
                 bin_count, bin_correct, bin_confidence)
    return sums, conf, hit


def _bin_sums(conf, counted_hit, valid, num_bins):
    """[S, B] count, correct count and Σ confidence of the valid rows in each bin.

    As ``metrics.calibration_bins``: bin b holds confidences in (b/B, (b+1)/B].
    """
    s, c = conf.shape
    idx = jnp.clip(jnp.ceil(conf * num_bins).astype(jnp.int32) - 1, 0, num_bins - 1)
    if jax.default_backend() in _SEGMENT_SUM_BACKENDS:
        # One segment_sum over S·B segments: on XLA:CPU 5× faster than the one-hot.
        segment = (idx + num_bins * jnp.arange(s, dtype=jnp.int32)[:, None]).ravel()
        per_bin = functools.partial(jax.ops.segment_sum, segment_ids=segment,
                                    num_segments=s * num_bins)
        sums = (per_bin(jnp.broadcast_to(valid[None, :], (s, c)).astype(jnp.int32).ravel()),
                per_bin(counted_hit.astype(jnp.int32).ravel()),
                per_bin(jnp.where(valid[None, :], conf, 0.0).ravel()))
        return tuple(x.reshape(s, num_bins) for x in sums)
    # A GPU reduces the [S, C, B] one-hot without atomics on 225 hot addresses.
    in_bin = (idx[..., None] == jnp.arange(num_bins)[None, None, :]) & valid[None, :, None]
    return (jnp.sum(in_bin, axis=1, dtype=jnp.int32),
            jnp.sum(in_bin & counted_hit[..., None], axis=1, dtype=jnp.int32),
            jnp.sum(jnp.where(in_bin, conf[..., None], 0.0), axis=1))


def _coefficients(m, weights, dtype):
    """[S, M] weight of modality m in subset s's pooled sum: membership × reliability."""
    subsets = jnp.asarray(_subset_mask_array(m), dtype)
    if weights is None:
        return subsets
    weights = jnp.asarray(weights, dtype)
    return subsets * (weights[None, :] if weights.ndim == 1 else weights)


def _subset_logits(log_probs, mask, coefficients):
    """[K, S, C] pooled sums Σ_m coefficients[s, m] · mask_m · max(log p_m, floor) of a
    chunk [C, M, K], intentions first: ``fuse_subsets``'s logits before normalising."""
    terms = jnp.transpose(_contributions(log_probs, mask, None), (2, 1, 0))  # [K, M, C]
    return jnp.sum(coefficients[None, :, :, None] * terms[:, None], axis=2)


def _check_shapes(log_probs, labels, mask, weights, chunk):
    if log_probs.ndim != 3:
        raise ValueError(f"log_probs: expected [N, M, K], got shape {log_probs.shape}")
    n, m, _ = log_probs.shape
    if n < 1:
        raise ValueError("log_probs: expected at least one example, got N = 0")
    if labels.shape != (n,) or not jnp.issubdtype(labels.dtype, jnp.integer):
        raise ValueError(f"labels: expected [N] = [{n}] integers, got shape {labels.shape} "
                         f"dtype {labels.dtype}")
    if mask is not None and mask.shape != (n, m):
        raise ValueError(f"mask: expected [N, M] = [{n}, {m}], got {mask.shape}")
    s = 2**m - 1
    if weights is not None and weights.shape not in ((m,), (s, m)):
        raise ValueError(f"weights: expected [M] = [{m}] or [S, M] = [{s}, {m}], got "
                         f"{weights.shape}")
    if chunk is not None and (not isinstance(chunk, int) or chunk < 1):
        raise ValueError(f"chunk: expected a positive int or None, got {chunk!r}")


@functools.partial(jax.jit, static_argnames=("chunk", "per_example", "num_bins"))
def evaluate_subsets(log_probs: jax.Array, labels: jax.Array, mask: jax.Array | None = None,
                     weights: jax.Array | None = None, *, chunk: int | None = None,
                     per_example: bool = True, num_bins: int = NUM_BINS) -> SubsetSummary:
    """Every modality subset's metrics, without materialising [S, N, K].

    Equal, to float32 rounding, to fusing with ``fuse_subsets(log_probs, mask, weights)``
    and applying ``jaxintent.metrics`` to each subset (accuracy, nll, brier, ece with
    ``calibration_bins``, entropy and score_difference mean and variance, max_probability
    and correct per example), but computed ``chunk`` examples at a time inside
    ``lax.scan``: memory is O(chunk · S · K) plus the per-example outputs. The last chunk
    is the last ``chunk`` rows, so it overlaps the one before when N is not a multiple
    of ``chunk``; a validity mask makes the overlapping rows count once, and no padded
    copy of the input is made.

    Args:
      log_probs: [N, M, K] per-modality log-probabilities.
      labels: [N] int true intentions.
      mask: [N, M] bool availability; ``None`` = all available. A subset uses only its
        available members (none available: uniform), as in ``fuse_subsets``.
      weights: [M] reliability weights shared by all subsets (as ``fuse_subsets``), or
        [S, M] one row per subset (as ``fuse`` with that row); ``None`` = all ones.
      chunk: examples per scan step (static); ``None`` = 4096 on CPU, 65536 elsewhere.
        ``chunk ≥ N`` is one step over all N.
      per_example: also return the [S, N] max probability and correctness (for
        risk–coverage curves and ``SubsetSummary.aurc``); turn off for huge N.
      num_bins: equal-width calibration bins on the max probability (static).

    Returns:
      A ``SubsetSummary`` with S = 2^M − 1 subsets in ``subset_masks`` order.

    >>> import jax.numpy as jnp
    >>> lp = jnp.log(jnp.array([[[0.6, 0.4], [0.9, 0.1]], [[0.2, 0.8], [0.7, 0.3]]]))
    >>> evaluate_subsets(lp, jnp.array([0, 1])).accuracy
    Array([1. , 0.5, 1. ], dtype=float32)
    """
    _check_shapes(log_probs, labels, mask, weights, chunk)
    chunk = default_chunk() if chunk is None else chunk
    total, conf, hit = _accumulate(log_probs, labels, mask, weights, min(chunk, len(labels)),
                                   per_example, num_bins)
    return _summarise(total, conf, hit)


def _accumulate(log_probs, labels, mask, weights, c, per_example, num_bins, rows=None):
    """The scan over chunks of ``c`` rows: ``(_Sums, [S, N] or None, [S, N] or None)``;
    ``rows`` [N] bool, if given, leaves out the rows where it is False (padding)."""
    n, m, _ = log_probs.shape
    s, q = 2**m - 1, len(_QUANTITIES)
    dtype = jnp.result_type(log_probs.dtype, jnp.float32)
    coefficients = _coefficients(m, weights, dtype)

    def keep_valid(out, new, start, valid):
        old = lax.dynamic_slice_in_dim(out, start, c, axis=1)
        return lax.dynamic_update_slice_in_dim(out, jnp.where(valid[None, :], new, old),
                                               start, axis=1)

    def step(carry, i):
        total, conf_all, hit_all = carry
        # The last step's slice is clamped to end at N; its rows before i·c were counted.
        start = jnp.minimum(i * c, n - c)
        valid = start + jnp.arange(c) >= i * c
        if rows is not None:
            valid = valid & lax.dynamic_slice_in_dim(rows, start, c)
        lp = lax.dynamic_slice_in_dim(log_probs, start, c)
        mk = None if mask is None else lax.dynamic_slice_in_dim(mask, start, c)
        y = lax.dynamic_slice_in_dim(labels, start, c)
        sums, conf, hit = _lane_statistics(lp, mk, y, valid, coefficients, num_bins,
                                           _lanes(c))
        if per_example:
            conf_all = keep_valid(conf_all, conf, start, valid)
            hit_all = keep_valid(hit_all, hit, start, valid)
        return (_merge(total, sums), conf_all, hit_all), None

    zero = _Sums(jnp.zeros((), jnp.int32), jnp.zeros(s, jnp.int32), jnp.zeros((q, s), dtype),
                 jnp.zeros((q, s), dtype), jnp.zeros((s, num_bins), jnp.int32),
                 jnp.zeros((s, num_bins), jnp.int32), jnp.zeros((s, num_bins), dtype))
    per = ((jnp.zeros((s, n), dtype), jnp.zeros((s, n), bool)) if per_example
           else (None, None))
    return lax.scan(step, (zero, *per), jnp.arange(-(-n // c)))[0]


def _lanes(c: int) -> int:
    """The equal parts a chunk of ``c`` rows is measured in, side by side."""
    if jax.default_backend() != "cpu" or c % CPU_LANES or c < 64 * CPU_LANES:
        return 1
    return CPU_LANES


def _lane_statistics(log_probs, mask, labels, valid, coefficients, num_bins, lanes):
    """``_chunk_statistics`` of a chunk split into ``lanes`` equal parts, vmapped, their
    statistics merged: ``(_Sums, max_probability [S, C], correct [S, C])``."""
    c = labels.shape[0] // lanes

    def split(x):
        return None if x is None else x.reshape(lanes, c, *x.shape[1:])

    def part(lp, mk, y, v):
        return _chunk_statistics(_subset_logits(lp, mk, coefficients), y, v, num_bins)

    sums, conf, hit = jax.vmap(part)(split(log_probs), split(mask), split(labels),
                                     split(valid))
    total = _merge_stacked(sums)

    def join(x):  # [lanes, S, c] -> [S, lanes · c], rows in order
        return jnp.transpose(x, (1, 0, 2)).reshape(x.shape[1], lanes * c)

    return total, join(conf), join(hit)


def _summarise(total: _Sums, conf, hit) -> SubsetSummary:
    count = total.count.astype(total.mean.dtype)
    nll, brier, entropy_mean, sd_mean = total.mean
    bin_count = total.bin_count.astype(count.dtype)
    bin_accuracy = total.bin_correct / jnp.maximum(bin_count, 1.0)
    # metrics.ece's formula on the bins: Σ_b n_b |acc_b − conf_b| / Σ_b n_b.
    ece = (jnp.sum(bin_count * jnp.abs(bin_accuracy - total.bin_confidence), axis=-1)
           / jnp.sum(bin_count, axis=-1))
    return SubsetSummary(
        count=total.count, accuracy=total.correct / count, nll=nll, brier=brier,
        entropy_mean=entropy_mean, entropy_var=total.m2[2] / count,
        score_difference_mean=sd_mean, score_difference_var=total.m2[3] / count, ece=ece,
        bin_count=total.bin_count, bin_confidence_sum=total.bin_confidence * bin_count,
        bin_correct_sum=total.bin_correct, max_probability=conf, correct=hit)
