"""The Modality interface: a fifth modality, defined here, for the whole main job.

"Pointing" reads the direction of the reach in the table plane a little after it starts
(from the wrist's first sample towards its sample at 40 % of the reach) and compares it
with each intention's mean direction in the training demonstrations. Nothing in the
library knows it; registering it is all it takes.
"""

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from ml_collections import config_dict

from jaxintent import checkpoint, modality
from jaxintent.pipeline import registry

FORMAT = "tests.pointing/1"


class PointingParams(NamedTuple):
    directions: jax.Array  # [K, 2] unit mean direction per intention
    kappa: jax.Array       # [] concentration of the von Mises-like score


def _direction(reach: np.ndarray, fraction: float) -> np.ndarray:
    reach = np.asarray(reach, np.float64)
    step = reach[int(fraction * (len(reach) - 1))] - reach[0]
    return step[:2] / max(np.linalg.norm(step[:2]), 1e-9)


def fit(reaches, scenario, config, *, key, progress=False):
    del key, progress  # closed form
    d = np.stack([_direction(h, config.fraction) for h in reaches.human])
    labels = np.asarray(reaches.labels)
    means = np.stack([d[labels == k].mean(axis=0) for k in range(scenario.num_intentions)])
    means /= np.linalg.norm(means, axis=1, keepdims=True)
    return PointingParams(jnp.asarray(means, jnp.float32), jnp.float32(config.kappa))


def predict_episodes(params, episodes, scenario, config):
    usable = np.array([len(h) >= 2 for h in episodes.gesture.human])
    d = np.stack([_direction(h, config.fraction) if ok else np.zeros(2)
                  for h, ok in zip(episodes.gesture.human, usable, strict=True)])
    scores = params.kappa * (jnp.asarray(d, jnp.float32) @ params.directions.T)
    log_probs = jax.nn.log_softmax(scores, axis=-1)
    return jnp.where(jnp.asarray(usable)[:, None], log_probs, modality.UNAVAILABLE), usable


POINTING = modality.Modality(
    name="pointing", train_field="gesture", episode_field="gesture",
    default_config=lambda: config_dict.ConfigDict({"fraction": 0.4, "kappa": 4.0}),
    fit=fit, predict_episodes=predict_episodes,
    save=functools.partial(checkpoint.save, format=FORMAT),
    load=functools.partial(checkpoint.load, PointingParams, format=FORMAT))


def test_registering_twice_or_a_non_modality_is_refused():
    with registry.registered(POINTING):
        with pytest.raises(ValueError, match="already registered"):
            registry.register(POINTING)
        assert registry.names()[-1] == "pointing"
    assert "pointing" not in registry.names()
    with pytest.raises(TypeError, match="Modality"):
        registry.register({"name": "x"})
    with pytest.raises(KeyError, match="registered: "):
        registry.get("pointing")


def test_checkpoints_round_trip(tmp_path):
    params = PointingParams(jnp.eye(2, dtype=jnp.float32), jnp.float32(3.0))
    back = POINTING.load(POINTING.save(params, tmp_path / "p.npz"))
    np.testing.assert_array_equal(back.directions, params.directions)
    with pytest.raises(ValueError, match="p.npz"):
        checkpoint.load(PointingParams, tmp_path / "p.npz", format="other/1")


# The fifth modality runs through the main job in tests/test_scenario.py, on a scenario of
# four intentions (one end-to-end run for both).
