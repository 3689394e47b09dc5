"""The fitted parameters and prediction: Platt probabilities, pairwise coupling, argmax."""

from __future__ import annotations

import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

MIN_PAIRWISE_PROBABILITY = 1e-7  # libsvm's min_prob in svm_predict_probability


class SVMParams(NamedTuple):
    """A fitted probabilistic one-vs-one linear SVM (``P = K (K - 1) / 2`` class pairs).

    Pairs are in libsvm's order ``(0, 1), (0, 2), ..., (K-2, K-1)``; the first class of a
    pair is its positive side.
    """

    mean: jax.Array     # [F] training-feature mean
    scale: jax.Array    # [F] training-feature standard deviation (1 for a constant feature)
    weights: jax.Array  # [P, F] pair hyperplanes on standardised features
    bias: jax.Array     # [P] pair intercepts
    platt_a: jax.Array  # [P] Platt slope: P(first class | pair) = 1 / (1 + exp(A f + B))
    platt_b: jax.Array  # [P] Platt offset

    @property
    def num_classes(self) -> int:
        return _num_classes(self.bias.shape[-1])


def _num_classes(num_pairs: int) -> int:
    return (1 + math.isqrt(1 + 8 * num_pairs)) // 2


def couple(r: jax.Array) -> jax.Array:
    """Pairwise coupling, Wu, Lin & Weng (2004) method 2, for one example (vmap for more).

    Solves ``min_p sum_{i<j} (r_ji p_i - r_ij p_j)^2`` subject to ``sum_i p_i = 1`` as the
    linear system ``[[Q, 1], [1^T, 0]] [p; b] = [0; 1]`` with ``Q_tt = sum_{s != t} r_st^2``
    and ``Q_st = -r_st r_ts``, whose solution is non-negative for ``r`` in ``(0, 1)``
    (their Theorem 2); libsvm iterates to the same minimiser.

    Args:
      r: [K, K] pairwise probabilities ``r_ij = P(i | i or j)``, ``r_ji = 1 - r_ij``
        (the diagonal is ignored).

    Returns:
      [K] class probabilities.
    """
    k = r.shape[-1]
    off = 1.0 - jnp.eye(k, dtype=r.dtype)
    r = r * off
    q = -r.T * r + jnp.diag(jnp.sum(r**2, axis=0))
    system = jnp.block([[q, jnp.ones((k, 1), r.dtype)], [jnp.ones((1, k), r.dtype),
                                                          jnp.zeros((1, 1), r.dtype)]])
    rhs = jnp.zeros(k + 1, r.dtype).at[k].set(1.0)
    return jnp.linalg.solve(system, rhs)[:k]


def pairwise_matrix(pair_probability: jax.Array, num_classes: int) -> jax.Array:
    """[P] probabilities of each pair's first class -> the [K, K] matrix ``couple`` takes."""
    first, second = np.triu_indices(num_classes, 1)
    r = jnp.zeros((num_classes, num_classes), pair_probability.dtype)
    return r.at[first, second].set(pair_probability).at[second, first].set(
        1.0 - pair_probability)


@jax.jit
def decision_function(params: SVMParams, X: jax.Array) -> jax.Array:
    """[N, F] features -> [N, P] one-vs-one decision values (positive: a pair's first class).

    The same values as scikit-learn's ``decision_function`` with
    ``decision_function_shape="ovo"``.
    """
    standardised = (X - params.mean[None]) / params.scale[None]
    return standardised @ params.weights.T + params.bias[None]


@jax.jit
def predict_log_proba(params: SVMParams, X: jax.Array) -> jax.Array:
    """[N, F] features -> [N, K] log-probabilities of each class.

    Pairwise probabilities ``1 / (1 + exp(A f + B))`` clipped to ``[1e-7, 1 - 1e-7]`` (as
    libsvm) and coupled by ``couple``; the coupled distribution is floored at the
    smallest normal number before the logarithm so that a class is never ``-inf``.
    """
    k = params.num_classes
    f = decision_function(params, X)
    pair_probability = jnp.clip(jax.nn.sigmoid(-(params.platt_a[None] * f + params.platt_b[None])),
                                MIN_PAIRWISE_PROBABILITY, 1.0 - MIN_PAIRWISE_PROBABILITY)
    p = jax.vmap(lambda q: couple(pairwise_matrix(q, k)))(pair_probability)
    p = jnp.maximum(p, jnp.finfo(p.dtype).tiny)
    return jnp.log(p) - jnp.log(jnp.sum(p, axis=-1, keepdims=True))


@jax.jit
def predict(params: SVMParams, X: jax.Array) -> jax.Array:
    """[N, F] features -> [N] most probable class.

    The argmax of ``predict_log_proba`` (scikit-learn's ``predict`` votes over pairs
    instead, so it can disagree with its own ``predict_proba``).
    """
    return jnp.argmax(predict_log_proba(params, X), axis=-1)
