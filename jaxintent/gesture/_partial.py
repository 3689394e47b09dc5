"""Intention, phase and end point from a partial reach: the gesture modality's streaming
prediction (Maeda et al., IJRR 2017, phase estimation; Ewerton et al., IROS 2015).

A reach observed up to time t has no known phase: how far along it is depends on how
long the whole reach will take. The model puts a grid of total-duration hypotheses on
each intention and marginalises over them:

* **Hypotheses.** Under intention k, ``D_kj = exp(m_k + s_k g_j)`` with ``m_k, s_k`` the
  mean and spread of the log durations of k's demonstrations
  (``MoIPParams.human_log_duration_mean/std``) and ``g_j`` J standard scores evenly spaced
  over ``[−r, r]`` (:func:`duration_grid`; ``r = duration_range_std``). One grid per
  intention rather than one shared by all: every intention gets the same resolution
  relative to its own spread, however far apart the intentions' durations are, at the
  same cost (the K·J covariances are needed either way). The prior weight of ``D_kj`` is
  the log-normal prior of k on this log-uniform grid, ``∝ exp(−g_j²/2)`` normalised over
  the grid (a quadrature of ``∫ p(Y | k, D) p(D | k) dD`` in ``log D``), times ``π_k``.
* **Phase.** Sample i at time ``t_i`` (from the reach's first sample) has phase
  ``z_ij = min(t_i / D_kj, 1)``: a hand that has arrived stays there.
* **Likelihood.** Under (k, j) the observed points, stacked dof-major, are jointly
  Gaussian, ``Y ~ N(H μ_k^h, H Σ^h Hᵀ + R)``, with H the block-diagonal ``I_3 ⊗ Φ`` of
  the basis at the phases, the human part ``μ_k^h`` of k's joint weight mean and
  ``R = prefix_noise² I``. By default (``prefix_covariance = "pooled"``) Σ^h is one
  covariance for all intentions, the mean ``(1/K) Σ_k Σ_k^h`` of their human weight
  covariances: a Σ_k^h fitted on 24-30 demonstrations is a noisy estimate, through which
  mid-path points add spurious evidence for or against k; the pooled one rests on K
  times as many (held-out log-loss below). ``"per_intention"`` uses each ``Σ_k^h``.
* **Masking, exactly.** A padded or invalid point gets a zero row of Φ and the value 0,
  so its entries of Y have mean 0, variance ``prefix_noise²`` and no covariance with
  anything: the Gaussian factorises, and such an entry adds the same constant
  ``−½ log(2π prefix_noise²)`` to every hypothesis, which is subtracted. The likelihood is
  then that of the valid points alone (the tests check it against a dense computation),
  and the masked points do not move the conditional end point either (their gain is 0).
* **End point.** Under (k, j), the wrist at phase 1 given Y by Gaussian conditioning,
  ``H₁ μ_k^h + H₁ Σ^h Hᵀ S⁻¹ (Y − H μ_k^h)`` with the same Σ^h as the likelihood, so
  that the end point and the posterior weighing it are one model; the prediction is the
  posterior mixture of these.

Defaults (``gesture.prefix_*``, ``duration_*``; :func:`~jaxintent.gesture.default_config`)
were chosen on TRAINING demonstrations only, never on test episodes: 5-fold
cross-validation over the default world's ``generate_demonstrations`` (seed 0; fold f
holds out demonstrations i ≡ f mod 5 of each intention, so 24 per intention fit and 6
are cut at 10 %, 20 %, ..., 100 % of their duration). The criterion is the held-out
log-loss of the true intention, averaged over the ten fractions -- fusion multiplies
these probabilities, so they must be calibrated, not only ranked -- with the mean phase
error as tie-breaker; cuts of fewer than ``min_prefix_samples`` samples (72 of the 270
at 10 %) are unavailable and left out. At 4 points, 15 hypotheses over ±3:

=====================  =====  =====  =====  =====  =====  =====  =====  =====  =====  =====
prefix_noise (m)       0.003  0.004  0.005  0.006  0.008  0.010  0.012  0.015  0.020  0.030
=====================  =====  =====  =====  =====  =====  =====  =====  =====  =====  =====
pooled, log-loss       0.915  0.881  0.873  0.875  0.889  0.904  0.920  0.941  0.974  1.032
pooled, phase error %    2.1    2.4    2.5    2.7    2.9    3.1    3.3    3.4    3.6    3.9
per_intention, l.-l.   1.112  1.051  1.017  0.997  0.975  0.964  0.959  0.961  0.976  1.019
per_intention, ph. %     2.4    2.6    2.7    2.9    3.1    3.2    3.3    3.4    3.6    3.9
=====================  =====  =====  =====  =====  =====  =====  =====  =====  =====  =====

* ``prefix_covariance = "pooled"`` at ``prefix_noise = 0.005`` m (log-loss 0.873) beats
  the per-intention covariances at their best, 0.012 m (0.959), by 0.086 nats, with the
  lower phase error, and is at least as accurate at every fraction (held out, 10 % ...
  100 %: 0.16 0.31 0.40 0.62 0.77 0.83 0.84 0.86 0.86 0.86 against 0.09 0.26 0.37 0.50
  0.68 0.79 0.82 0.84 0.85 0.86). Its best noise is smaller than the per-intention one;
  below it the posterior is overconfident (0.002 m: 1.032). The value, still above the
  tracker's jitter (< 1 mm), stands for what the primitive cannot represent of a new
  reach: 30 demonstrations span at most 29 of its 30 human weights. At the whole reach
  both stay a little below the last-point classifier (0.86 against 0.87 held out), which
  knows it sees the end.
* ``prefix_points`` (pooled, 0.005 m): 3, 4, 8 points give log-loss 0.857, 0.873, 0.879
  and phase error 3.2 %, 2.5 %, 2.1 %. 3 points miss the hand slowing down (phase error
  at the reach's end 4.6 % against 1.9 % for 4), and 8 make the [3P, 3P] covariances
  four times larger for 0.4 points of phase error. Hence 4, as with the per-intention
  covariances (there 0.949, 0.959, 0.994).
* ``duration_hypotheses``: 9, 15 and 25 gave the same log-loss and phase error (within
  0.001), pooled at 0.005 m as per intention at 0.012 m; 15 (a spacing of 0.43 prior
  std, about 6 % of the duration) leaves a margin. ``duration_range_std``: pooled at
  0.005 m, ±2 costs 0.057 nats and ±4, ±5 gain 0.030, 0.036 over ±3 (per intention at
  0.012 m ±4 gained 0.002), four fifths of it over the last 30 % of the reach. Kept at
  ±3 when the covariance was chosen, with only the noise re-tuned: the next candidate.
* ``min_prefix_samples`` is ``min_samples``' 12 (0.1 s at 120 Hz): by then a 1 s
  minimum-jerk reach has covered < 1 % of its path (< 5 mm), so nothing is lost, and at
  ``before_end = 0`` the length rule is :func:`~jaxintent.gesture.predict_episodes`'.

Everything is written for one prefix of a fixed number P of points (:func:`prefix_posterior`,
jit-able, vmapped over intentions and hypotheses inside); :func:`predict_prefixes` cuts
many reaches on the host, pads each prefix to P points with a validity mask and runs one
jitted, vmapped call per chunk of fixed size, so new reaches and new cut times never
recompile.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax.scipy.linalg import solve_triangular

from jaxintent.gesture import _promp as promp
from jaxintent.gesture._config import PREFIX_COVARIANCES
from jaxintent.gesture._interaction import (
    HUMAN_DOFS,
    MoIPParams,
)


class PrefixPosterior(NamedTuple):
    """What a partial reach says (:func:`prefix_posterior`), for one prefix."""

    log_probs: jax.Array  # [K] log p(k | prefix), marginalised over durations
    phase: jax.Array      # [] posterior mean of t_last / D (≤ 1): how far along the reach is
    phase_std: jax.Array  # [] its posterior standard deviation
    duration: jax.Array   # [] posterior mean total duration D (s)
    end_point: jax.Array  # [3] posterior predictive mean of the wrist at phase 1 (m)


def duration_grid(num_hypotheses: int, range_std: float) -> jax.Array:
    """[J] standard scores ``g_j`` of the duration hypotheses, evenly spaced over
    ``[−range_std, range_std]`` (a single hypothesis sits at the prior's mean, 0)."""
    if int(num_hypotheses) == 1:
        return jnp.zeros(1)
    return jnp.linspace(-range_std, range_std, int(num_hypotheses))


def _human_covariances(params: MoIPParams, covariance: str) -> jax.Array:
    """[K, 3B, 3B] the human weight covariance each intention's prefix likelihood uses.

    ``"per_intention"``: each intention's own ``Σ_k^h``. ``"pooled"``: their mean over the
    K intentions for every k (the means ``μ_k^h`` stay each intention's own).

    Raises:
      ValueError: for another ``covariance``.
    """
    if covariance not in PREFIX_COVARIANCES:
        raise ValueError(f"covariance must be one of {PREFIX_COVARIANCES}, got {covariance!r}")
    w = HUMAN_DOFS * params.centers.shape[0]
    cov = params.cov[:, :w, :w]
    if covariance == "per_intention":
        return cov
    return jnp.broadcast_to(jnp.mean(cov, axis=0), cov.shape)


@jax.jit(static_argnames=("covariance",))
def prefix_posterior(params: MoIPParams, times: jax.Array, points: jax.Array,
                     valid: jax.Array, *, grid: jax.Array, noise: jax.Array,
                     covariance: str = "pooled") -> PrefixPosterior:
    """Intention, phase, duration and end point from one partial reach.

    The model is in the module docstring: ``p(k, j | Y) ∝ π_k w_j N(Y; H_kj μ_k,
    H_kj Σ Hᵀ_kj + R)`` over intentions k and duration hypotheses ``D_kj``, Σ pooled over
    the intentions or each k's own (``covariance``). Written for one prefix; ``jax.vmap``
    over ``times, points, valid`` for batches.

    Args:
      params: a fitted mixture (with its duration prior).
      times: [P] time of each point since the reach's first sample (s).
      points: [P, 3] wrist positions (m, scene frame); entries where ``valid`` is False
        are ignored (NaN allowed there).
      valid: [P] bool, which points were observed; at least one should be.
      grid: [J] standard scores of the duration hypotheses (:func:`duration_grid`).
      noise: [] ``prefix_noise``, the standard deviation of R (m).
      covariance: ``prefix_covariance`` (static; the default is ``default_config``'s):
        ``"pooled"``, one human weight covariance for all intentions, the mean of their
        ``Σ_k^h``, or ``"per_intention"``, each its own. Each keeps its own mean.

    Raises:
      ValueError: for another ``covariance`` (when traced).

    Returns:
      :class:`PrefixPosterior`.
    """
    # Full float32 products: GPUs would otherwise round the covariances to TF32.
    with jax.default_matmul_precision("highest"):
        return _prefix_posterior(params, _human_covariances(params, covariance), times,
                                 points, valid, grid, noise)


def _prefix_posterior(params, cov, times, points, valid, grid, noise):
    """:func:`prefix_posterior` with the human covariances ``cov [K, 3B, 3B]`` given."""
    dtype = params.mean.dtype
    b = params.centers.shape[0]
    w = HUMAN_DOFS * b
    times = jnp.asarray(times, dtype)
    valid = jnp.asarray(valid, bool)
    noise = jnp.asarray(noise, dtype)
    grid = jnp.asarray(grid, dtype)
    y = jnp.where(valid[:, None], points, 0.0).astype(dtype).T.reshape(-1)   # [3P] dof-major
    durations = jnp.exp(params.human_log_duration_mean[:, None]
                        + params.human_log_duration_std[:, None] * grid[None, :])  # [K, J]

    def hypothesis(mean, cov, duration):
        return _hypothesis(mean, cov, duration, times, y, valid, params.centers,
                           params.width, noise)

    per_duration = jax.vmap(hypothesis, in_axes=(None, None, 0))
    log_lik, end = jax.vmap(per_duration)(params.mean[:, :w], cov, durations)  # [K, J], [K, J, 3]
    log_weight = jax.nn.log_softmax(-0.5 * jnp.square(grid))               # [J]
    log_joint = params.log_prior[:, None] + log_weight[None, :] + log_lik   # [K, J]
    log_probs = jax.nn.log_softmax(jax.nn.logsumexp(log_joint, axis=1))
    r = jax.nn.softmax(log_joint.reshape(-1)).reshape(log_joint.shape)     # p(k, j | Y)
    t_last = jnp.max(jnp.where(valid, times, 0.0))
    z = jnp.minimum(t_last / durations, 1.0)
    phase = jnp.sum(r * z)
    phase_var = jnp.maximum(jnp.sum(r * jnp.square(z)) - jnp.square(phase), 0.0)
    return PrefixPosterior(log_probs=log_probs, phase=phase, phase_std=jnp.sqrt(phase_var),
                           duration=jnp.sum(r * durations),
                           end_point=jnp.einsum("kj,kjd->d", r, end))


def _hypothesis(mean, cov, duration, times, y, valid, centers, width, noise):
    """``(log N(Y; H μ, H Σ Hᵀ + R) over the valid points, E[wrist at phase 1 | Y])`` under
    one intention (human weights ``mean [3B]``, ``cov [3B, 3B]``) and one duration."""
    b = centers.shape[0]
    n = y.shape[0]
    phase = jnp.minimum(times / duration, 1.0)
    phi = promp.basis_functions(phase, centers, width) * valid[:, None]    # [P, B]
    phi_end = promp.basis_functions(jnp.ones(1, phi.dtype), centers, width)[0]  # [B]
    m = mean.reshape(HUMAN_DOFS, b)
    cov4 = cov.reshape(HUMAN_DOFS, b, HUMAN_DOFS, b)
    predicted = (m @ phi.T).reshape(-1)                                    # [3P]
    right = jnp.einsum("dbec,qc->dbeq", cov4, phi)                         # Σ Hᵀ, blocked
    s = jnp.einsum("pb,dbeq->dpeq", phi, right).reshape(n, n)
    s = s + jnp.square(noise) * jnp.eye(n, dtype=s.dtype)
    cross = jnp.einsum("b,dbeq->deq", phi_end, right).reshape(HUMAN_DOFS, n)  # H₁ Σ Hᵀ
    chol = jnp.linalg.cholesky(s)
    # One triangular solve for both: L⁻¹ (Y − H μ) and L⁻¹ H Σ H₁ᵀ.
    solved = solve_triangular(chol, jnp.concatenate([(y - predicted)[:, None], cross.T],
                                                     axis=1), lower=True)   # [3P, 4]
    residual, gain = solved[:, 0], solved[:, 1:]
    masked = HUMAN_DOFS * jnp.sum(~valid)
    log_det = 2.0 * jnp.sum(jnp.log(jnp.diagonal(chol)))
    # A masked entry is N(0; 0, noise²) in every hypothesis: take its constant back out.
    log_lik = -0.5 * ((n - masked) * jnp.log(2.0 * jnp.pi) + log_det
                      - masked * jnp.log(jnp.square(noise)) + residual @ residual)
    return log_lik, m @ phi_end + gain.T @ residual


@jax.jit(static_argnames=("covariance",))
def _posterior_batch(params, times, points, valid, grid, noise, covariance):
    # The covariances depend on params only: formed once, outside the per-prefix vmap.
    cov = _human_covariances(params, covariance)

    def one(t, x, v):
        return _prefix_posterior(params, cov, t, x, v, grid, noise)

    with jax.default_matmul_precision("highest"):
        return jax.vmap(one)(times, points, valid)
