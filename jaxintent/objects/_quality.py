"""Quality signals of a scene: how many objects were detected, how many in the area.

Read from the placements alone, for fusion weights that follow the context
(:mod:`jaxintent.reliability`).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from ml_collections import config_dict

from jaxintent.data.types import Episodes, ObjectPlacements
from jaxintent.objects._features import checked, in_area
from jaxintent.scenario import Scenario
from jaxintent.svm import SVMParams

QUALITY_NAMES = ("detected", "in_area")


def _counts(positions, present, center, radius):
    """[2] detected objects and detected objects in the working area of one scene."""
    inside = in_area(positions, present, center, radius)
    return jnp.stack([jnp.sum(present), jnp.sum(inside)]).astype(jnp.float32)


_scene_counts = jax.jit(jax.vmap(_counts, in_axes=(0, 0, None, None)))


def quality_signals(placements: ObjectPlacements, scenario: Scenario,
                    config: config_dict.ConfigDict) -> np.ndarray:
    """[N, 2] float32 ``detected`` and ``in_area`` of each scene.

    ``detected``: the objects with ``present`` True; ``in_area``: those of them within
    the working area, by the rule of the features (:func:`~jaxintent.objects.in_area`).
    Every scene is available, so no row is ``UNAVAILABLE``; an empty table counts 0.

    Raises:
      ValueError: as :func:`~jaxintent.objects.features` does.
    """
    positions, present = checked(placements, scenario, config)
    dtype = jnp.result_type(float)
    # Undetected objects may have NaN positions; zeros keep the distances finite.
    positions = np.where(present[..., None], positions, 0.0)
    return np.asarray(_scene_counts(jnp.asarray(positions, dtype), jnp.asarray(present),
                                    jnp.asarray(scenario.working_area_center, dtype),
                                    scenario.working_area_radius), np.float32)


def quality(params: SVMParams, episodes: Episodes, scenario: Scenario,
            config: config_dict.ConfigDict) -> np.ndarray:
    """[E, 2] :func:`quality_signals` of every episode's scene.

    ``Modality.quality`` for the scene objects: the arguments of
    :func:`~jaxintent.objects.predict_episodes`; ``params`` is not needed (the signals are
    the scene's, not the classifier's).
    """
    del params
    return quality_signals(episodes.objects, scenario, config)
