"""The mixture of interaction primitives fitted by EM on unlabelled demonstrations.

The original method (Ewerton et al., Humanoids 2015): the components are found in the
data, not given by labels. :func:`em` is the jitted algorithm over weight vectors;
:func:`fit_em` validates paired demonstrations, turns them into joint weight vectors as
:func:`~jaxintent.gesture.fit` does, picks a start and returns a
:class:`~jaxintent.gesture.MoIPParams`.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from jaxintent.data.types import Reaches
from jaxintent.gaussian import mvn_log_prob
from jaxintent.gesture import _promp as promp
from jaxintent.gesture._interaction import (
    MoIPParams,
    _duration_prior,
    _joint_weights,
    _params,
    _prepare,
)
from jaxintent.scenario import Scenario


@jax.jit(static_argnames="iterations")
def em(weights: jax.Array, responsibilities: jax.Array, regularization: float, *,
       iterations: int) -> tuple[jax.Array, jax.Array, jax.Array, jax.Array, jax.Array]:
    """Expectation maximisation of a Gaussian mixture over weight vectors.

    Starts with an M-step from ``responsibilities`` and alternates E- and M-steps:
    ``r_nk ∝ π_k N(w_n; μ_k, Σ_k)`` (in log space), then ``π_k = Σ_n r_nk / N`` and
    ``(μ_k, Σ_k)`` = :func:`~jaxintent.gesture.promp.weight_distribution` with weights
    ``r_nk``, whose ridge ε keeps every Σ_k positive definite (and makes each M-step the
    maximiser of the likelihood up to that ridge, so the log-likelihood rises up to a
    term of order ε).

    Args:
      weights: [N, W] one weight vector per demonstration.
      responsibilities: [N, C] initial soft assignment to C components (rows sum to 1).
      regularization: ε on the covariances' diagonal.
      iterations: EM iterations (static; a fixed count, so the loop is one ``scan``).

    Returns:
      ``(log_prior [C], mean [C, W], cov [C, W, W], responsibilities [N, C],
      log_likelihood [iterations])``: the mixture of the last M-step, the responsibilities
      it was computed from, and the data log-likelihood Σ_n log p(w_n) of the mixture of
      each iteration's M-step.
    """
    n = weights.shape[0]

    def m_step(r):
        mean, cov = jax.vmap(promp.weight_distribution, in_axes=(None, None, 1))(
            weights, regularization, r)
        return jnp.log(jnp.sum(r, axis=0) / n), mean, cov

    def log_joint(log_prior, mean, cov):            # [N, C] log π_c + log N(w_n; μ_c, Σ_c)
        per_component = jax.vmap(jax.vmap(mvn_log_prob, in_axes=(0, None, None)),
                                 in_axes=(None, 0, 0))(weights, mean, cov)
        return log_prior[None, :] + per_component.T

    def step(r, _):
        mixture = m_step(r)
        joint = log_joint(*mixture)
        total = jax.nn.logsumexp(joint, axis=1)
        return jnp.exp(joint - total[:, None]), jnp.sum(total)

    r, history = jax.lax.scan(step, responsibilities.astype(weights.dtype), None,
                              length=iterations)
    log_prior, mean, cov = m_step(r)
    return log_prior, mean, cov, r, history


def fit_em(reaches: Reaches, scenario: Scenario, config, *, key: jax.Array,
           num_components: int | None = None, iterations: int = 100,
           init: str = "random") -> tuple[MoIPParams, jax.Array]:
    """Fits the mixture by EM on demonstrations whose labels are not used (Ewerton et al.
    2015), or are used only to start from the labelled fit.

    The components are interaction patterns found in the data, not intentions: component
    c need not be intention c. To classify intentions with them, map components to
    intentions (e.g. by the labelled demonstrations each one explains); the robot's
    response can use the most probable component.

    Args:
      reaches: paired demonstrations (``reaches.robot`` must not be None); labels are
        ignored unless ``init="labels"`` (without labels, pass zeros).
      scenario: the kitchen scenario.
      config: the ``gesture`` config (:func:`~jaxintent.gesture.default_config`).
      key: picks the initial components for ``init="random"``.
      num_components: C (default: the scenario's number of intentions).
      iterations: EM iterations.
      init: ``"random"`` (each demonstration assigned to the nearest of C demonstrations
        drawn at random, k-means style) or ``"labels"`` (the labelled maximum-likelihood
        fit, which EM then improves).

    Returns:
      ``(params, log_likelihood [iterations])``; ``params.log_prior`` holds the mixture
      weights π_c, ``params.robot_duration`` the responsibility-weighted mean robot
      durations and ``params.human_log_duration_mean/std`` the responsibility-weighted
      moments of the log human durations (the std floored as :func:`fit` floors it).
    """
    trajectories, labels, durations, human_durations = _prepare(reaches, scenario, config,
                                                                "gesture.fit_em")
    c = scenario.num_intentions if num_components is None else int(num_components)
    n = trajectories.shape[0]
    if not 1 <= c <= n:
        raise ValueError(f"gesture.fit_em: num_components must lie in [1, {n}] (the "
                         f"demonstrations), got {c}")
    if init not in ("random", "labels"):
        raise ValueError(f"gesture.fit_em: init must be 'random' or 'labels', got {init!r}")
    if init == "labels" and c != scenario.num_intentions:
        raise ValueError("gesture.fit_em: init='labels' needs one component per intention")
    if int(iterations) < 1:
        raise ValueError(f"gesture.fit_em: iterations must be at least 1, got {iterations}")
    dtype = trajectories.dtype
    centers = promp.centers(int(config.num_basis)).astype(dtype)
    width = jnp.asarray(config.basis_width, dtype)
    weights = _joint_weights(trajectories, centers, width, float(config.ridge))
    if init == "labels":
        start = jax.nn.one_hot(labels, c, dtype=weights.dtype)
    else:
        seeds = jax.random.choice(key, n, (c,), replace=False)
        distance = jnp.sum((weights[:, None, :] - weights[seeds][None]) ** 2, axis=-1)
        start = jax.nn.one_hot(jnp.argmin(distance, axis=1), c, dtype=weights.dtype)
    log_prior, mean, cov, r, history = em(weights, start,
                                          float(config.covariance_regularization),
                                          iterations=int(iterations))
    duration = (r.T @ jnp.asarray(durations, r.dtype)) / jnp.sum(r, axis=0)
    return _params(log_prior, mean, cov, centers, width, float(config.observation_noise),
                   trajectories.shape[1], duration,
                   *_duration_prior(jnp.asarray(human_durations, r.dtype), r)), history

