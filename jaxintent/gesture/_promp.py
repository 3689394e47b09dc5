"""Probabilistic Movement Primitives (Paraschos et al., NeurIPS 2013), in JAX.

A trajectory of D degrees of freedom over phase z in [0, 1] is ``y_d(z) = φ(z)ᵀ w_d``,
with φ(z) [B] normalised Gaussian radial basis functions; a ProMP is a Gaussian over the
stacked weights ``w = [w_1; ...; w_D]`` [D·B] (dof-major: dof d owns entries
``d·B ... (d+1)·B − 1``). Demonstrations of different lengths are first brought to one
phase grid (:func:`time_normalise`, host side, where inputs are validated); everything
after that is jit-able and written for one trajectory, batched with ``jax.vmap``.

Example:
  >>> import jax.numpy as jnp
  >>> phase = jnp.linspace(0.0, 1.0, 50)
  >>> demos = jnp.stack([jnp.stack([phase * s, phase**2], axis=-1) for s in (0.9, 1.0, 1.1)])
  >>> p = fit(demos, num_basis=8, width=0.08, ridge=1e-6, regularization=1e-8)
  >>> mean, cov = trajectory_distribution(p, phase)
  >>> mean.shape, cov.shape
  ((50, 2), (50, 2, 2))
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jaxintent.gaussian import condition_gaussian


class ProMP(NamedTuple):
    """A Gaussian over basis-function weights."""

    mean: jax.Array     # [D * B] weight mean, dof-major
    cov: jax.Array      # [D * B, D * B] weight covariance
    centers: jax.Array  # [B] basis centres over phase [0, 1]
    width: jax.Array    # [] basis standard deviation, in phase units

    @property
    def num_dofs(self) -> int:
        return self.mean.shape[-1] // self.centers.shape[-1]


def centers(num_basis: int) -> jax.Array:
    """[B] basis centres evenly spaced over phase [0, 1], both ends included."""
    return jnp.linspace(0.0, 1.0, num_basis)


def basis_functions(phase: jax.Array, centers: jax.Array, width: jax.Array) -> jax.Array:
    """Normalised Gaussian radial basis functions.

    ``φ_b(z) = exp(−(z − c_b)² / 2h²) / Σ_j exp(−(z − c_j)² / 2h²)``, computed as a
    softmax over the log-activations, so no activation underflows to a 0/0.

    Args:
      phase: [T] phases in [0, 1].
      centers: [B] centres.
      width: [] standard deviation h.

    Returns:
      [T, B] activations; each row sums to one.
    """
    log_act = -0.5 * jnp.square((phase[:, None] - centers[None, :]) / width)
    return jax.nn.softmax(log_act, axis=-1)


def observation_matrix(phase: jax.Array, centers: jax.Array, width: jax.Array,
                       num_dofs: int) -> jax.Array:
    """[D, D·B] matrix H with ``H w = y(phase)``: the block-diagonal ``I_D ⊗ φ(phase)ᵀ``."""
    phi = basis_functions(jnp.reshape(phase, (1,)), centers, width)  # [1, B]
    return jnp.kron(jnp.eye(num_dofs, dtype=phi.dtype), phi)


def time_normalise(trajectories: Sequence[np.ndarray], num_samples: int, *, num_dofs: int,
                   min_samples: int = 2, name: str = "trajectories") -> np.ndarray:
    """Resamples recordings of any lengths onto one phase grid (host side, validated).

    Phase is time divided by duration, ``z = t / t_end``; each recording is interpolated
    linearly at ``num_samples`` evenly spaced phases (both ends kept exactly).

    Args:
      trajectories: N arrays [T_i, D].
      num_samples: samples of the common phase grid.
      num_dofs: the expected D.
      min_samples: the fewest samples a recording may have.
      name: what the recordings are, for error messages.

    Returns:
      [N, num_samples, D] float64.

    Raises:
      ValueError: naming the recording, for a wrong shape, too few samples or non-finite
        values.
    """
    if len(trajectories) == 0:
        raise ValueError(f"{name}: no recordings given")
    grid = np.linspace(0.0, 1.0, num_samples)
    out = np.empty((len(trajectories), num_samples, num_dofs))
    for i, trajectory in enumerate(trajectories):
        x = check_trajectory(trajectory, num_dofs, f"{name}[{i}]", min_samples)
        source = np.linspace(0.0, 1.0, len(x))
        for d in range(num_dofs):
            out[i, :, d] = np.interp(grid, source, x[:, d])
    return out


def check_trajectory(trajectory, num_dofs: int, name: str, min_samples: int) -> np.ndarray:
    """Returns ``trajectory`` as a float64 [T, D] array, or raises a ``ValueError``.

    Raises:
      ValueError: if it is not [T, num_dofs], has fewer than ``min_samples`` samples, or
        holds NaN or infinite values.
    """
    problem = trajectory_problem(trajectory, num_dofs, min_samples)
    if problem:
        raise ValueError(f"{name}: {problem}")
    return np.asarray(trajectory, dtype=np.float64)


def trajectory_problem(trajectory, num_dofs: int, min_samples: int) -> str | None:
    """What is wrong with a recording [T, num_dofs], or None if it can be used."""
    x = np.asarray(trajectory)
    if x.ndim != 2 or x.shape[1] != num_dofs:
        return f"expected an array [T, {num_dofs}], got shape {x.shape}"
    if not np.issubdtype(x.dtype, np.number):
        return f"expected numbers, got dtype {x.dtype}"
    if len(x) < min_samples:
        return f"has {len(x)} samples, fewer than the {min_samples} a movement needs"
    if not np.all(np.isfinite(x)):
        rows = np.flatnonzero(~np.all(np.isfinite(x), axis=1))
        return f"holds NaN or infinite values (first at sample {rows[0]} of {len(x)})"
    return None


def fit_weights(trajectory: jax.Array, centers: jax.Array, width: jax.Array,
                ridge: float) -> jax.Array:
    """Ridge-regression weights of one time-normalised trajectory.

    ``w_d = (Φᵀ Φ + λ I)⁻¹ Φᵀ y_d`` for each dof, Φ [T, B] the basis on the trajectory's
    evenly spaced phase grid (vmapped over dofs; the Gram matrix does not depend on the
    dof, so it is factorised once). Batch over demonstrations with ``jax.vmap``.

    Args:
      trajectory: [T, D] on the phase grid ``linspace(0, 1, T)``.
      centers: [B] basis centres.
      width: [] basis width.
      ridge: λ.

    Returns:
      [D, B] weights.
    """
    phi = basis_functions(jnp.linspace(0.0, 1.0, trajectory.shape[0]), centers, width)
    gram = phi.T @ phi + ridge * jnp.eye(phi.shape[1], dtype=phi.dtype)
    chol = jnp.linalg.cholesky(gram)

    def one_dof(y):
        return jax.scipy.linalg.cho_solve((chol, True), phi.T @ y)

    return jax.vmap(one_dof, in_axes=1)(trajectory)


def weight_distribution(weights: jax.Array, regularization: float,
                        mask: jax.Array | None = None) -> tuple[jax.Array, jax.Array]:
    """Maximum-likelihood Gaussian of weight vectors, with a ridge on the covariance.

    ``μ = Σ_i m_i w_i / n``, ``Σ = Σ_i m_i (w_i − μ)(w_i − μ)ᵀ / n + ε I`` over the
    demonstrations selected by ``m`` (all by default). With fewer demonstrations than
    weights the sample covariance is singular; ``ε`` (``regularization``) makes it
    positive definite, the maximum a-posteriori estimate under a vague prior that puts
    variance ε on every weight. Written with a mask so that one call per class vmaps.

    Args:
      weights: [N, W] one weight vector per demonstration.
      regularization: ε, added to the diagonal (units of the weights squared).
      mask: [N] bool, which demonstrations to use.

    Returns:
      ``(mean [W], cov [W, W])``.
    """
    m = jnp.ones(weights.shape[0], weights.dtype) if mask is None else mask.astype(weights.dtype)
    n = jnp.sum(m)
    mean = m @ weights / n
    centred = (weights - mean[None, :]) * jnp.sqrt(m)[:, None]
    cov = centred.T @ centred / n
    return mean, cov + regularization * jnp.eye(weights.shape[1], dtype=weights.dtype)


@jax.jit(static_argnames="num_basis")
def fit(trajectories: jax.Array, *, num_basis: int, width: float, ridge: float,
        regularization: float) -> ProMP:
    """A ProMP from time-normalised demonstrations [N, T, D] (:func:`time_normalise`)."""
    c = centers(num_basis).astype(trajectories.dtype)
    w = jnp.asarray(width, trajectories.dtype)
    weights = jax.vmap(fit_weights, in_axes=(0, None, None, None))(trajectories, c, w, ridge)
    mean, cov = weight_distribution(weights.reshape(weights.shape[0], -1), regularization)
    return ProMP(mean=mean, cov=cov, centers=c, width=w)


@jax.jit
def trajectory_distribution(promp: ProMP, phase: jax.Array) -> tuple[jax.Array, jax.Array]:
    """Mean and per-phase covariance of the trajectories of ``promp``.

    ``y(z) ~ N(H(z) μ, H(z) Σ H(z)ᵀ)``; a 2σ confidence band of dof d is
    ``mean[:, d] ± 2 sqrt(cov[:, d, d])``.

    Args:
      promp: the primitive.
      phase: [T] phases.

    Returns:
      ``(mean [T, D], cov [T, D, D])``.
    """
    d, b = promp.num_dofs, promp.centers.shape[0]
    phi = basis_functions(phase, promp.centers, promp.width)                  # [T, B]
    mean = phi @ promp.mean.reshape(d, b).T
    cov = jnp.einsum("tb,dbec,tc->tde", phi, promp.cov.reshape(d, b, d, b), phi)
    return mean, cov


@jax.jit
def condition(promp: ProMP, phase: jax.Array, y: jax.Array, noise_cov: jax.Array) -> ProMP:
    """The ProMP conditioned on passing through ``y`` at ``phase`` (a via- or end point).

    Args:
      promp: the primitive.
      phase: [] phase of the observation (1.0 for the end point).
      y: [D] desired position.
      noise_cov: [D, D] its uncertainty (small for a hard via-point).

    Returns:
      The conditioned :class:`ProMP` (same basis).
    """
    H = observation_matrix(phase, promp.centers, promp.width, promp.num_dofs)
    mean, cov = condition_gaussian(promp.mean, promp.cov, H, y, noise_cov)
    return promp._replace(mean=mean, cov=cov)


@jax.jit(static_argnames="num_samples")
def sample(promp: ProMP, key: jax.Array, phase: jax.Array, num_samples: int) -> jax.Array:
    """[num_samples, T, D] trajectories drawn from ``promp`` at ``phase`` [T]."""
    d, b = promp.num_dofs, promp.centers.shape[0]
    chol = jnp.linalg.cholesky(promp.cov)
    z = jax.random.normal(key, (num_samples, promp.mean.shape[0]), promp.mean.dtype)
    weights = promp.mean[None, :] + z @ chol.T
    phi = basis_functions(phase, promp.centers, promp.width)
    return jnp.einsum("tb,sdb->std", phi, weights.reshape(num_samples, d, b))
