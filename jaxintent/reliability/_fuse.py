"""Fusion with learned parameters."""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
from jax.scipy.special import gammaln

from jaxintent.fusion import LOG_PROBABILITY_FLOOR, fuse
from jaxintent.reliability._params import ContextPoolParams, DirichletParams, WeightedPoolParams


@jax.jit
def fuse_weighted(params: WeightedPoolParams, log_probs: jax.Array,
                  mask: jax.Array | None = None) -> jax.Array:
    """Fuses by the weighted log opinion pool, built on ``jaxintent.fuse``.

    ``log p(y | x) = log_softmax_y(Σ_m mask_m · w_{m,y} · max(log p_m(y), log 1e-7) / T)``;
    per-modality weights are ``w_{m,y} = w_m``. With all weights and T equal to 1 this is
    ``fuse(log_probs, mask)`` exactly.

    Args:
      params: the pool's parameters, weights [M] or [M, K].
      log_probs: [..., M, K] per-modality log-probabilities.
      mask: [..., M] bool availability; ``None`` = all available.

    Returns:
      [..., K] fused log-probabilities.

    >>> import jax.numpy as jnp
    >>> p = jnp.log(jnp.array([[0.6, 0.4], [0.1, 0.9]]))
    >>> ignore_second = WeightedPoolParams.from_weights([1.0, 0.0])
    >>> jnp.exp(fuse_weighted(ignore_second, p)).round(3)
    Array([0.6, 0.4], dtype=float32)
    """
    if mask is None:
        mask = jnp.ones(log_probs.shape[:-1], bool)
    return jnp.vectorize(functools.partial(_fuse_weighted_one, params),
                         signature="(m,k),(m)->(k)")(log_probs, mask)


def _fuse_weighted_one(params, log_probs, mask):
    w = jnp.broadcast_to(params.weights.reshape(log_probs.shape[0], -1), log_probs.shape)
    # `fuse` takes one weight per modality and floors its input at log 1e-7. Factoring out
    # each modality's largest weight leaves factors ≤ 1 on the intentions, which keep the
    # floored log-probabilities above the floor, so `fuse` computes exactly
    # Σ_m w_{m,y} max(log p_m(y), floor). Per-modality weights make every factor 1.
    scale = jnp.max(w, axis=-1)
    relative = w / jnp.maximum(scale, jnp.finfo(w.dtype).tiny)[:, None]
    floored = jnp.maximum(log_probs, LOG_PROBABILITY_FLOOR)
    return fuse(floored * relative, mask, scale / params.temperature)


@jax.jit
def fuse_dirichlet(params: DirichletParams, log_probs: jax.Array,
                   mask: jax.Array | None = None) -> jax.Array:
    """Fuses by the Dirichlet model: ``p(y | x) ∝ p(y) Π_{m available} Dir(x_m; α_{m,y})``.

    Each output ``x_m`` is floored at 1e-7 and renormalised before its density is taken.
    As in ``fuse``, no modality can make an intention more than 10⁷ times less likely
    than its best one (its likelihood ratios are floored), so one classifier cannot veto
    the others. With ``α = 1 + δ`` and a uniform prior this is ``fuse(log_probs, mask)``.

    Args:
      params: the model's parameters.
      log_probs: [..., M, K] per-modality log-probabilities.
      mask: [..., M] bool availability; ``None`` = all available. With every modality
        masked the result is the prior.

    Returns:
      [..., K] fused log-probabilities.
    """
    if mask is None:
        mask = jnp.ones(log_probs.shape[:-1], bool)

    def one(log_probs, mask):
        log_lik = _log_dirichlet(params.alpha, log_probs)
        # `fuse` is invariant to a constant per modality and floors at log 1e-7: shifting
        # each modality's best intention to 0 turns that floor into one on ratios.
        log_lik = log_lik - jnp.max(log_lik, axis=-1, keepdims=True)
        return fuse(log_lik, mask, log_prior=params.log_prior)

    return jnp.vectorize(one, signature="(m,k),(m)->(k)")(log_probs, mask)


def _log_dirichlet(alpha: jax.Array, log_probs: jax.Array) -> jax.Array:
    """[M, K] log Dir(x_m; α_{m,y}) of one example's outputs, for every m and truth y.

    ``log Dir(x; α) = log Γ(Σ_l α_l) − Σ_l log Γ(α_l) + Σ_l (α_l − 1) log x_l`` with
    ``x_m = normalise(max(p_m, 1e-7))``; alpha [M, K, K], log_probs [M, K].
    """
    log_x = jax.nn.log_softmax(jnp.maximum(log_probs, LOG_PROBABILITY_FLOOR), axis=-1)
    log_norm = gammaln(jnp.sum(alpha, axis=-1)) - jnp.sum(gammaln(alpha), axis=-1)
    # HIGHEST: log x reaches -16 and α hundreds; TF32 rounding on GPUs would show.
    return log_norm + jnp.einsum("ml,myl->my", log_x, alpha - 1.0,
                                 precision=jax.lax.Precision.HIGHEST)


@jax.jit
def dirichlet_log_likelihood(params: DirichletParams, log_probs: jax.Array,
                             mask: jax.Array, labels: jax.Array) -> jax.Array:
    """[...] log-likelihood of each example's available outputs given its true intention,
    ``Σ_m mask_m log Dir(x_m; α_{m,y})``: the data term of ``fit_dirichlet``.

    Args: params; log_probs [..., M, K]; mask [..., M] bool; labels [...] int.
    """
    def one(log_probs, mask, label):
        log_lik = _log_dirichlet(params.alpha, log_probs)[:, label]
        return jnp.sum(jnp.where(mask, log_lik, 0.0))

    return jnp.vectorize(one, signature="(m,k),(m),()->()")(log_probs, mask, labels)


Params = WeightedPoolParams | DirichletParams | ContextPoolParams


def fuse_learned(params: Params, log_probs: jax.Array, mask: jax.Array | None = None,
                 quality: jax.Array | None = None) -> jax.Array:
    """``fuse_weighted``, ``fuse_dirichlet`` or ``fuse_context``, by the type of ``params``
    (e.g. as loaded by ``load_params``).

    Args:
      params: the parameters of any of the three models.
      log_probs: [..., M, K]; mask: [..., M] bool or ``None``.
      quality: [..., M, Q] quality signals, required by the context-conditioned pool and
        ignored by the other two (so one call site can serve every model).
    """
    if isinstance(params, WeightedPoolParams):
        return fuse_weighted(params, log_probs, mask)
    if isinstance(params, DirichletParams):
        return fuse_dirichlet(params, log_probs, mask)
    if isinstance(params, ContextPoolParams):
        if quality is None:
            raise ValueError("fuse_learned: the context-conditioned pool (ContextPoolParams) "
                             "weighs each modality by its quality signals; pass quality "
                             "[..., M, Q]")
        # Imported here: _context fits with _fit's optimiser, and _fit imports this module.
        from jaxintent.reliability._context import fuse_context

        return fuse_context(params, log_probs, quality, mask)
    raise TypeError("expected WeightedPoolParams, DirichletParams or ContextPoolParams, got "
                    f"{type(params)}")


def tile_modalities(params: Params, repeats: int) -> Params:
    """The same parameters for ``repeats`` observations of every modality, stacked.

    Repeated observations (a robot asking again) are independent given the intention, as
    the modalities are, so pooling them is fusing [repeats · M] modalities whose
    parameters repeat: ``fuse_learned(tile_modalities(p, R), log_probs.reshape(R * M, K))``
    weights every observation like its modality and counts the Dirichlet prior once. The
    context-conditioned pool weighs each observation by its own signals:
    ``quality.reshape(R * M, Q)``.
    """
    def tile(x):
        return jnp.tile(x, (repeats,) + (1,) * (x.ndim - 1))

    if isinstance(params, WeightedPoolParams):
        return params._replace(raw_weights=tile(params.raw_weights))
    if isinstance(params, DirichletParams):
        return params._replace(raw_alpha=tile(params.raw_alpha))
    if isinstance(params, ContextPoolParams):
        return ContextPoolParams(*map(tile, params))
    raise TypeError("expected WeightedPoolParams, DirichletParams or ContextPoolParams, got "
                    f"{type(params)}")
