"""Gaussian conditioning and log-densities: the one home of the linear-Gaussian algebra.

A core module (it imports only JAX), so that any modality may use it. ProMP via-points
(:mod:`jaxintent.gesture.promp`) condition through :func:`condition_gaussian`; the
interaction-primitive conditioning, which applies one prior to many observations, uses
its observation-independent half, :func:`conditioning_gain`. The mixture's likelihoods
use :func:`mvn_log_prob`. ``jaxintent.gesture`` re-exports all three.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from jax.scipy.linalg import solve_triangular


@jax.jit
def condition_gaussian(mean: jax.Array, cov: jax.Array, H: jax.Array, y: jax.Array,
                       noise_cov: jax.Array) -> tuple[jax.Array, jax.Array]:
    """Posterior of ``w ~ N(mean, cov)`` given ``y = H w + ε``, ``ε ~ N(0, noise_cov)``.

    ``mean_post = μ + G (y − H μ)``, ``cov_post = Σ − G H Σ`` with the gain
    ``G = Σ Hᵀ (H Σ Hᵀ + R)⁻¹`` (the Kalman update; Paraschos et al. 2013, eqs. 5-6),
    computed by :func:`conditioning_gain`.

    Args:
      mean: [n] prior mean.
      cov: [n, n] prior covariance (symmetric positive semi-definite).
      H: [m, n] observation matrix.
      y: [m] observation.
      noise_cov: [m, m] observation noise covariance; ``H Σ Hᵀ + R`` must be positive
        definite.

    Returns:
      ``(mean_post [n], cov_post [n, n])``.

    Example:
      >>> import jax.numpy as jnp
      >>> m, c = condition_gaussian(jnp.zeros(1), jnp.eye(1), jnp.eye(1), jnp.ones(1),
      ...                           jnp.eye(1))
      >>> round(float(m[0]), 6), round(float(c[0, 0]), 6)
      (0.5, 0.5)
    """
    gain, cov_post = conditioning_gain(cov, H, noise_cov)
    return mean + gain @ (y - H @ mean), cov_post


@jax.jit
def conditioning_gain(cov: jax.Array, H: jax.Array, noise_cov: jax.Array
                      ) -> tuple[jax.Array, jax.Array]:
    """The observation-independent half of :func:`condition_gaussian`.

    The posterior mean is affine in the observation, ``μ' = μ + G (y − H μ)``, and the
    posterior covariance does not depend on it at all; conditioning many observations on
    one prior needs ``G`` and ``Σ'`` once. With ``S = H Σ Hᵀ + R = L Lᵀ`` (Cholesky) and
    ``V = L⁻¹ H Σ``: ``G = (L⁻ᵀ V)ᵀ`` and ``Σ' = Σ − Vᵀ V``. Triangular solves with the
    Cholesky factor instead of ``S⁻¹`` keep the update accurate for ill-conditioned
    ``S``, and writing the subtracted term as ``Vᵀ V`` keeps ``Σ'`` symmetric.

    Args:
      cov: [n, n] prior covariance.
      H: [m, n] observation matrix.
      noise_cov: [m, m] observation noise covariance.

    Returns:
      ``(gain [n, m], cov_post [n, n])``.
    """
    chol = jnp.linalg.cholesky(H @ cov @ H.T + noise_cov)
    v = solve_triangular(chol, H @ cov, lower=True)               # [m, n] = L⁻¹ H Σ
    gain = solve_triangular(chol, v, lower=True, trans=1).T        # [n, m] = Σ Hᵀ S⁻¹
    cov_post = cov - v.T @ v
    return gain, 0.5 * (cov_post + cov_post.T)


@jax.jit
def mvn_log_prob(x: jax.Array, mean: jax.Array, cov: jax.Array) -> jax.Array:
    """log N(x; mean, cov) through the Cholesky factor.

    ``−½ (d log 2π + log det Σ + (x − μ)ᵀ Σ⁻¹ (x − μ))`` with ``log det Σ = 2 Σᵢ log Lᵢᵢ``.

    Args:
      x: [d] point.
      mean: [d] mean.
      cov: [d, d] positive-definite covariance.

    Returns:
      [] log-density.
    """
    chol = jnp.linalg.cholesky(cov)
    z = solve_triangular(chol, x - mean, lower=True)
    log_det = 2.0 * jnp.sum(jnp.log(jnp.diagonal(chol)))
    return -0.5 * (x.shape[-1] * jnp.log(2.0 * jnp.pi) + log_det + z @ z)
