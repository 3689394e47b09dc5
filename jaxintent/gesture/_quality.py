"""The quality signal of a reach: how well its end point fits the best primitive.

Read from the trajectory alone (never from the degradation behind it), for fusion weights
that follow the context (:mod:`jaxintent.reliability`).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from jaxintent.data.types import Episodes
from jaxintent.gesture._interaction import (
    HUMAN_DOFS,
    MoIPParams,
    end_point_log_likelihoods,
    episode_end_points,
)
from jaxintent.modality import UNAVAILABLE
from jaxintent.scenario import Scenario

QUALITY_NAMES = ("log_likelihood",)


@jax.jit
def _best_log_likelihood(params: MoIPParams, ends):
    """[E] ``max_k log N(y; H μ_k, H Σ_k Hᵀ + R) / 3`` of end points [E, 3]."""
    per_intention = jax.vmap(end_point_log_likelihoods, in_axes=(None, 0))(params, ends)
    best = jnp.max(per_intention, axis=-1) / HUMAN_DOFS
    # A point so far away that its Mahalanobis distance overflows stays finite.
    return jnp.maximum(best, jnp.finfo(best.dtype).min)


def quality(params: MoIPParams, episodes: Episodes, scenario: Scenario, config
            ) -> np.ndarray:
    """``log_likelihood`` of every episode's reach: [E, 1] float32.

    The wrist end point y under the best-fitting primitive,
    ``max_k log N(y; H μ_k, H Σ_k Hᵀ + R) / 3`` (nats per coordinate; the per-intention
    likelihood of :func:`~jaxintent.gesture.end_point_log_proba`, before the prior and the
    softmax). A reach that ends where no demonstration did, a tracker offset, a person
    doing something else, has a low value, though the softmax may still be confident.

    A trajectory with tracking gaps (NaN) is unavailable to this classifier, as one too
    short is, so a gap fraction would be the same (zero) on every available row: that
    signal is deliberately not offered.

    Args:
      params, episodes, scenario, config: as for :func:`~jaxintent.gesture.predict_episodes`.

    Returns:
      [E, 1]; unavailable rows (as for ``predict_episodes``, too short or NaN) hold
      ``UNAVAILABLE``.

    Raises:
      ValueError: as :func:`~jaxintent.gesture.predict_episodes` does.
    """
    ends, available = episode_end_points(params, episodes, scenario, config)
    best = np.asarray(_best_log_likelihood(params, jnp.asarray(ends, params.mean.dtype)),
                      np.float32)
    return np.where(available, best, np.float32(UNAVAILABLE))[:, None]
