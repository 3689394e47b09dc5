"""Scene-object features: each object's distance to the working-area centre.

The rule for objects outside the area or undetected is described in
:mod:`jaxintent.objects`.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from ml_collections import config_dict

from jaxintent.data.types import ObjectPlacements
from jaxintent.scenario import Scenario


def area_distances(positions: jax.Array, present: jax.Array, center: jax.Array,
                   radius: float, outside_distance: float) -> jax.Array:
    """[n_objects] features of one scene.

    Args:
      positions: [n_objects, 3] object positions (only x, y are used).
      present: [n_objects] bool, False for an undetected object.
      center: [2] working-area centre; radius: its radius.
      outside_distance: the value of an object outside the area or not detected.

    Returns:
      ``|xy - center|`` where an object is detected and within ``radius``, else
      ``outside_distance``.
    """
    distance = jnp.linalg.norm(positions[:, :2] - center[None], axis=-1)
    return jnp.where(in_area(positions, present, center, radius), distance, outside_distance)


def in_area(positions: jax.Array, present: jax.Array, center: jax.Array,
            radius: float) -> jax.Array:
    """[n_objects] bool: detected and within ``radius`` of ``center`` horizontally.

    Args:
      positions, present, center, radius: as for :func:`area_distances`.
    """
    distance = jnp.linalg.norm(positions[:, :2] - center[None], axis=-1)
    return present & (distance <= radius)


_area_distances = jax.jit(jax.vmap(area_distances, in_axes=(0, 0, None, None, None)))


def features(placements: ObjectPlacements, scenario: Scenario,
             config: config_dict.ConfigDict):
    """Scene-object features of each scene.

    Returns:
      ``(X [N, n_objects], available [N])`` numpy arrays; every scene is available.

    Raises:
      ValueError: for malformed placements or ``outside_distance`` not beyond the radius.
    """
    positions, present = checked(placements, scenario, config)
    dtype = jnp.result_type(float)
    x = _area_distances(jnp.asarray(positions, dtype), jnp.asarray(present),
                        jnp.asarray(scenario.working_area_center, dtype),
                        scenario.working_area_radius, config.outside_distance)
    return np.asarray(x), np.ones(positions.shape[0], bool)


def checked(placements: ObjectPlacements, scenario: Scenario,
            config: config_dict.ConfigDict) -> tuple[np.ndarray, np.ndarray]:
    """``(positions [N, n_objects, 3], present [N, n_objects] bool)`` numpy arrays.

    Raises:
      ValueError: for malformed placements or ``outside_distance`` not beyond the radius.
    """
    radius = scenario.working_area_radius
    if not config.outside_distance > radius:
        raise ValueError(f"objects.outside_distance must exceed the working-area radius "
                         f"{radius} m, got {config.outside_distance}")
    positions = np.asarray(placements.positions)
    present = np.asarray(placements.present)
    n_objects = len(scenario.objects)
    if positions.ndim != 3 or positions.shape[1:] != (n_objects, 3):
        raise ValueError(f"object placements: positions must be [N, {n_objects}, 3] (the "
                         f"scenario's objects {list(scenario.objects)}), got {positions.shape}")
    if present.shape != positions.shape[:2] or present.dtype != bool:
        raise ValueError(f"object placements: present must be a bool array of shape "
                         f"{positions.shape[:2]}, got {present.dtype} {present.shape}")
    if not np.isfinite(positions[present]).all():
        raise ValueError("object placements: positions of detected objects must be finite")
    return positions, present
