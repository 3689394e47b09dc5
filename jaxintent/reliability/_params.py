"""Parameters of the three models: unconstrained fields, with the map to the constrained
values beside them (as dynamax's parameters.py). All zeros is the Independent Opinion Pool
(for the context-conditioned pool: all-zero bias and kernel, whatever the standardisation).
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np


def positive(raw: jax.Array) -> jax.Array:
    """softplus(raw) / log 2: maps ℝ onto (0, ∞) with 0 ↦ 1 exactly (the IOP's value)."""
    return jax.nn.softplus(raw) / jax.nn.softplus(jnp.zeros((), raw.dtype))


def positive_inverse(value) -> np.ndarray:
    """The inverse of ``positive`` (host side); 0 ↦ −inf."""
    y = np.asarray(value, np.float64) * np.log(2.0)
    with np.errstate(divide="ignore"):
        return y + np.log(-np.expm1(-y))  # log(expm1(y)) without overflow for large y


class WeightedPoolParams(NamedTuple):
    """Parameters of the weighted log opinion pool; all zeros = the IOP.

    Attributes:
      raw_weights: [M] (one weight per modality) or [M, K] (per modality and intention);
        ``weights = positive(raw_weights) ≥ 0``.
      raw_temperature: []; ``temperature = positive(raw_temperature) > 0``.
    """

    raw_weights: jax.Array  # [M] or [M, K] -> weights = positive(raw_weights)
    raw_temperature: jax.Array  # [] -> temperature = positive(raw_temperature)

    @property
    def weights(self) -> jax.Array:
        return positive(self.raw_weights)

    @property
    def temperature(self) -> jax.Array:
        return positive(self.raw_temperature)

    @classmethod
    def from_weights(cls, weights, temperature: float = 1.0) -> WeightedPoolParams:
        """Parameters with the given constrained weights [M] or [M, K] and temperature."""
        return cls(jnp.asarray(positive_inverse(weights), jnp.float32),
                   jnp.asarray(positive_inverse(temperature), jnp.float32))


class DirichletParams(NamedTuple):
    """Parameters of the Dirichlet fusion model; all zeros = the IOP.

    Attributes:
      raw_alpha: [M, K, K]; ``alpha[m, y, l] = (1 + δ_yl) · exp(raw_alpha[m, y, l])`` is the
        concentration of classifier m's output over intention l when the truth is y.
      prior_logits: [K]; ``log_prior = log_softmax(prior_logits)`` is log p(y).
    """

    raw_alpha: jax.Array  # [M, K, K] -> alpha = (1 + eye(K)) * exp(raw_alpha)
    prior_logits: jax.Array  # [K] -> log_prior = log_softmax(prior_logits)

    @property
    def alpha(self) -> jax.Array:
        iop = 1.0 + jnp.eye(self.raw_alpha.shape[-1], dtype=self.raw_alpha.dtype)
        return iop[None] * jnp.exp(self.raw_alpha)

    @property
    def log_prior(self) -> jax.Array:
        return jax.nn.log_softmax(self.prior_logits)

    @classmethod
    def from_alpha(cls, alpha, prior=None) -> DirichletParams:
        """Parameters with concentrations ``alpha`` [M, K, K] > 0 and prior [K] (None:
        uniform)."""
        alpha = np.asarray(alpha, np.float64)
        k = alpha.shape[-1]
        prior = np.full(k, 1.0 / k) if prior is None else np.asarray(prior, np.float64)
        with np.errstate(divide="ignore"):
            return cls(jnp.asarray(np.log(alpha / (1.0 + np.eye(k))), jnp.float32),
                       jnp.asarray(np.log(prior), jnp.float32))


class ContextPoolParams(NamedTuple):
    """Parameters of the context-conditioned opinion pool; zero bias and kernel = the IOP.

    Modality m's weight in example n depends on its quality signals q[n, m, :] (an SNR, a
    classifier's entropy, a tracker's confidence; Q columns, zero-padded where a modality
    has fewer signals), standardised by the calibration split's statistics:
    ``w[n, m] = positive(raw_bias[m] + Σ_q kernel[m, q] (q[n, m, q] − center[m, q]) /
    scale[m, q])`` (see ``context_weights``).

    Attributes:
      raw_bias: [M]; ``w = positive(raw_bias)`` at the calibration split's mean signals.
      kernel: [M, Q]; its slope per standard deviation of each signal.
      center: [M, Q]; the signals' calibration mean (signal units; fixed, not trained).
      scale: [M, Q] > 0; their calibration standard deviation (signal units; fixed). A
        padded or constant column has scale 1 and, being constant, contributes nothing.
    """

    raw_bias: jax.Array  # [M] -> w = positive(raw_bias + kernel · z), z standardised
    kernel: jax.Array  # [M, Q] logit change per standard deviation of each signal
    center: jax.Array  # [M, Q] signal units, calibration mean
    scale: jax.Array  # [M, Q] signal units, calibration std (> 0)

    @classmethod
    def iop(cls, center, scale) -> ContextPoolParams:
        """Zero bias and kernel (every weight 1: the IOP) on the given standardisation
        (``center``, ``scale``: [M, Q])."""
        center = jnp.asarray(center, jnp.float32)
        return cls(jnp.zeros(center.shape[:1], jnp.float32), jnp.zeros_like(center), center,
                   jnp.asarray(scale, jnp.float32))
