"""Fitting on a calibration split."""

from __future__ import annotations

import functools
from collections.abc import Callable

import jax
import jax.numpy as jnp
import numpy as np
import optax
from ml_collections import config_dict

from jaxintent import metrics
from jaxintent.data.outputs import check_arrays
from jaxintent.reliability._config import _check_config
from jaxintent.reliability._fuse import dirichlet_log_likelihood, fuse_weighted
from jaxintent.reliability._params import DirichletParams, WeightedPoolParams


def fit_weights(log_probs, mask, labels, config: config_dict.ConfigDict) -> WeightedPoolParams:
    """Fits the weighted log opinion pool by MAP on a calibration split.

    Minimises ``(1/N) [Σ_n −log p(y_n | x_n) + Σ (w − 1)² / (2 s²)]`` (s =
    ``config.weight_prior_scale``; the same prior on T when it is learned) over the
    unconstrained parameters, from the IOP, with gradients through ``jaxintent.fuse``.
    Examples with no available modality contribute a constant; a modality that is never
    available keeps weight 1. Per-modality weights need no example of every intention;
    ``weights="modality_intention"`` does (``ValueError`` otherwise).

    Args:
      log_probs: [N, M, K] per-modality log-probabilities of the calibration examples.
      mask: [N, M] bool availability, or ``None`` for all available.
      labels: [N] true intention indices.
      config: the ``reliability`` section (see ``default_config``).

    Returns:
      The fitted ``WeightedPoolParams``.
    """
    _check_config(config)
    if config.weights == "none" and not config.temperature:
        raise ValueError("reliability config: weights='none' with temperature=False leaves "
                         "nothing to fit; the IOP is WeightedPoolParams.from_weights(ones)")
    per_intention = config.weights == "modality_intention"
    lp, mask, labels = _check_calibration(log_probs, mask, labels, "fit_weights",
                                          every_intention=per_intention)
    return _fit_weighted(lp, mask, labels, config.weight_prior_scale, config.max_steps,
                         config.tolerance, per_intention=per_intention,
                         learn_weights=config.weights != "none",
                         learn_temperature=bool(config.temperature))


@functools.partial(jax.jit,
                   static_argnames=("per_intention", "learn_weights", "learn_temperature"))
def _fit_weighted(log_probs, mask, labels, prior_scale, max_steps, tolerance, *,
                  per_intention: bool, learn_weights: bool, learn_temperature: bool):
    m, k = log_probs.shape[1:]
    init = WeightedPoolParams(jnp.zeros((m, k) if per_intention else (m,)), jnp.zeros(()))
    trainable = [name for name, on in (("raw_weights", learn_weights),
                                       ("raw_temperature", learn_temperature)) if on]

    def loss(theta):
        params = init._replace(**theta)
        nll = metrics.nll(fuse_weighted(params, log_probs, mask), labels)
        # Frozen multipliers are exactly 1 and add nothing.
        multipliers = jnp.concatenate([params.weights.ravel(), params.temperature[None]])
        penalty = jnp.sum((multipliers - 1.0) ** 2) / (2 * prior_scale**2)
        return nll + penalty / log_probs.shape[0]

    theta = _minimise(loss, {name: getattr(init, name) for name in trainable},
                      max_steps, tolerance)
    return init._replace(**theta)


def fit_dirichlet(log_probs, mask, labels, config: config_dict.ConfigDict) -> DirichletParams:
    """Fits the Dirichlet fusion model by MAP on a calibration split.

    Maximises ``Σ_n Σ_m mask_nm log Dir(x_nm; α_{m,y_n}) − Σ log(α/α₀)² / (2 s²)
    − r Σ (α − α₀ − α₀ log(α/α₀))`` with α₀ = 1 + δ (s = ``config.alpha_prior_scale``,
    r = ``config.alpha_rate``) over log α, from the IOP. p(y) is uniform, or with
    ``config.fit_intention_prior`` the intention frequencies of the split.

    Every intention needs at least one calibration example, and a modality available for
    some intentions must be available for every intention (otherwise ``ValueError``): its
    α would be left at the prior for some truths and fitted for others, which biases the
    posterior. A modality never available keeps the IOP's α = 1 + δ.

    Args:
      log_probs: [N, M, K]; mask: [N, M] bool or ``None``; labels: [N].
      config: the ``reliability`` section (see ``default_config``).

    Returns:
      The fitted ``DirichletParams``.
    """
    _check_config(config)
    lp, mask, labels = _check_calibration(log_probs, mask, labels, "fit_dirichlet",
                                          every_intention=True)
    k = lp.shape[-1]
    counts = np.zeros((lp.shape[1], k), int)
    np.add.at(counts, (slice(None), labels), mask.T)
    partial = (counts == 0).any(axis=1) & counts.any(axis=1)
    if partial.any():
        m, y = np.argwhere((counts == 0) & partial[:, None])[0]
        raise ValueError(f"fit_dirichlet: modality {m} is available for some intentions but "
                         f"never for intention {y}; its α for that truth cannot be fitted")
    raw_alpha = _fit_dirichlet(lp, mask, labels, config.alpha_prior_scale, config.alpha_rate,
                               config.max_steps, config.tolerance)
    if config.fit_intention_prior:
        prior_logits = jnp.log(jnp.asarray(np.bincount(labels, minlength=k) / len(labels),
                                           raw_alpha.dtype))
    else:
        prior_logits = jnp.zeros(k, raw_alpha.dtype)
    return DirichletParams(raw_alpha, prior_logits)


@jax.jit
def _fit_dirichlet(log_probs, mask, labels, prior_scale, rate, max_steps, tolerance):
    m, k = log_probs.shape[1:]
    uniform = jnp.zeros(k)
    alpha_iop = (1.0 + jnp.eye(k))[None]  # [1, K, K]

    def loss(raw_alpha):
        log_lik = dirichlet_log_likelihood(DirichletParams(raw_alpha, uniform), log_probs,
                                           mask, labels)
        # Gaussian on log(α/α₀) and Gamma with mode α₀ on α: both are flat at the IOP, so a
        # modality without data keeps α₀ exactly.
        gamma = rate * alpha_iop * (jnp.exp(raw_alpha) - 1.0 - raw_alpha)
        log_prior = -jnp.sum(raw_alpha**2) / (2 * prior_scale**2) - jnp.sum(gamma)
        return -(jnp.sum(log_lik) + log_prior) / log_probs.shape[0]

    return _minimise(loss, jnp.zeros((m, k, k)), max_steps, tolerance)


def _minimise(loss: Callable, init, max_steps, tolerance):
    """Runs optax L-BFGS (zoom line search) from ``init`` until the gradient norm drops
    below ``tolerance`` or ``max_steps`` iterations; the loop of optax's L-BFGS example."""
    solver = optax.lbfgs()
    value_and_grad = optax.value_and_grad_from_state(loss)

    def step(carry):
        params, state = carry
        value, grad = value_and_grad(params, state=state)
        updates, state = solver.update(grad, state, params, value=value, grad=grad,
                                       value_fn=loss)
        return optax.apply_updates(params, updates), state

    def keep_going(carry):
        _, state = carry
        count = optax.tree.get(state, "count")
        grad_norm = optax.tree.norm(optax.tree.get(state, "grad"))
        return (count == 0) | ((count < max_steps) & (grad_norm >= tolerance))

    params, _ = jax.lax.while_loop(keep_going, step, (init, solver.init(init)))
    return params


def _check_calibration(log_probs, mask, labels, name: str, *, every_intention: bool):
    """Boundary checks of a calibration split; returns float32/bool/int32 arrays."""
    lp, mask, labels = check_arrays(log_probs, mask, labels, name=name)
    if not mask.any():
        raise ValueError(f"{name}: every modality is masked in every calibration example; "
                         "there is nothing to fit")
    k = lp.shape[-1]
    missing = np.flatnonzero(np.bincount(labels, minlength=k) == 0)
    if every_intention and missing.size:
        raise ValueError(f"{name}: the calibration split has no example of intention(s) "
                         f"{missing.tolist()} (of {k}); this model is fitted per intention "
                         "and needs every one")
    return lp.astype(np.float32), mask, labels
