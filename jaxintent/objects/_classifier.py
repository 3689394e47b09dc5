"""The scene-object classifier: settings, fit, predictions for episodes, checkpoints."""

from __future__ import annotations

from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
from ml_collections import config_dict

from jaxintent import checkpoint, svm
from jaxintent.data.clock import check_times
from jaxintent.data.types import Episodes, ObjectPlacements
from jaxintent.objects._features import features
from jaxintent.scenario import Scenario, check_covered, uncovered
from jaxintent.svm import SVMParams, predict_log_proba
from jaxintent.validation import validate_labels

CHECKPOINT_FORMAT = "jaxintent.objects.SVMParams/1"


def default_config() -> config_dict.ConfigDict:
    """Scene-object classifier settings."""
    c = config_dict.ConfigDict()
    c.C = 1.0                   # scikit-learn's default, which the paper's SVC used
    # Beyond any in-area distance (the kitchen's radius is 0.17 m) and about as far as
    # put-away objects stand; must exceed the working-area radius.
    c.outside_distance = 0.5    # m
    return c


def fit(data: ObjectPlacements, scenario: Scenario, config: config_dict.ConfigDict, *,
        key: jax.Array) -> SVMParams:
    """Fits the scene-object classifier.

    Args:
      data: training scenes with labels.
      scenario: objects, working area and intention names.
      config: ``default_config()`` or an override.
      key: ``jax.random`` key (the SVM's cross-validation split).

    Returns:
      The fitted ``SVMParams``; use ``predict_log_proba(params, X)``.
    """
    labels = validate_labels(data.labels, scenario.num_intentions, name="objects labels")
    check_covered({"object scenes (objects/ files)": uncovered(
        scenario, np.bincount(labels, minlength=scenario.num_intentions))}, where="objects.fit")
    x, _ = features(data, scenario, config)
    return svm.fit(x, labels, key=key, C=config.C, num_classes=scenario.num_intentions)


def predict_episodes(params: SVMParams, episodes: Episodes, scenario: Scenario,
                     config: config_dict.ConfigDict):
    """Scene-object log-probabilities of each test episode.

    Every scene is available (an empty table is information too), so no row is ever
    ``UNAVAILABLE``, the project's one rule for rows without an observation
    (:mod:`jaxintent.modality`).

    Args:
      params: a fitted scene-object classifier.
      episodes: the test set; ``episodes.objects`` holds one scene per episode.
      scenario: the objects and the working area.
      config: the ``objects`` config.

    Returns:
      ``(log_probs [E, K], available [E] bool)``; ``available`` is all True.
    """
    x, available = features(episodes.objects, scenario, config)
    return predict_log_proba(params, jnp.asarray(x, params.mean.dtype)), jnp.asarray(available)


def predict_prefix(params: SVMParams, episodes: Episodes, scenario: Scenario,
                   config: config_dict.ConfigDict, times):
    """Scene-object log-probabilities at each time of a stream: the batch prediction.

    The scene is visible throughout the episode, so every time, however early, sees all
    of it: the row of :func:`predict_episodes`, available where it is.

    Args:
      params, episodes, scenario, config: as for :func:`predict_episodes`.
      times: [E, F] seconds on each episode's clock (:mod:`jaxintent.data.clock`).

    Returns:
      ``(log_probs [E, F, K], available [E, F] bool)``.

    Raises:
      ValueError: for ``times`` that are not [E, F] or hold NaN (naming it).
    """
    b = check_times(times, np.shape(episodes.objects.positions)[0], name="objects: times")
    log_probs, available = predict_episodes(params, episodes, scenario, config)
    e, f = b.shape
    return (jnp.broadcast_to(log_probs[:, None], (e, f, log_probs.shape[-1])),
            jnp.broadcast_to(available[:, None], (e, f)))


def save(params: SVMParams, path: str | Path) -> Path:
    """Writes a fitted scene-object classifier to ``path`` (one ``.npz``,
    :mod:`jaxintent.checkpoint`).

    Returns:
      The path written.
    """
    return checkpoint.save(params, path, format=CHECKPOINT_FORMAT)


def load(path: str | Path) -> SVMParams:
    """Reads a scene-object classifier written by :func:`save`.

    Raises:
      ValueError: naming the file, if it is not an objects checkpoint (a gaze checkpoint,
        also ``SVMParams``, included).
    """
    return checkpoint.load(SVMParams, path, format=CHECKPOINT_FORMAT)
