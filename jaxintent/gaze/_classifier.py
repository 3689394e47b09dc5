"""The gaze classifier: settings, fit, predictions for episodes, checkpoints."""

from __future__ import annotations

from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
from ml_collections import config_dict

from jaxintent import checkpoint, svm
from jaxintent.data import clock
from jaxintent.data.types import Episodes, GazeRecordings
from jaxintent.gaze._features import features, prefix_features
from jaxintent.modality import UNAVAILABLE
from jaxintent.scenario import Scenario, check_covered, uncovered
from jaxintent.svm import SVMParams, predict_log_proba
from jaxintent.validation import validate_labels

CHECKPOINT_FORMAT = "jaxintent.gaze.SVMParams/1"


def default_config() -> config_dict.ConfigDict:
    """Gaze-classifier settings."""
    c = config_dict.ConfigDict()
    c.C = 1.0                   # scikit-learn's default, which the paper's SVC used
    c.last_samples = 900        # the paper's window: the last 900 valid samples (3.6 s)
    # Below one second of valid data the mean ray rests on one or two fixations.
    c.min_valid_samples = 250
    # "mask": an episode with too little gaze loses the modality, not the whole run
    # (fusion's availability mask exists for this); "error" raises instead.
    c.too_few_samples = "mask"
    return c


def fit(data: GazeRecordings, scenario: Scenario, config: config_dict.ConfigDict, *,
        key: jax.Array) -> SVMParams:
    """Fits the gaze classifier on the recordings that are available.

    Args:
      data: training recordings with labels.
      scenario: locations of interest and intention names.
      config: ``default_config()`` or an override.
      key: ``jax.random`` key (the SVM's cross-validation split).

    Returns:
      The fitted ``SVMParams``; use ``predict_log_proba(params, X)``.
    """
    labels = validate_labels(data.labels, scenario.num_intentions, name="gaze labels")
    x, available = features(data, scenario, config)
    counts = np.bincount(labels[available], minlength=scenario.num_intentions)
    check_covered({"gaze recordings with enough valid samples (gaze/ files)":
                   uncovered(scenario, counts)}, where="gaze.fit")
    return svm.fit(x[available], labels[available], key=key, C=config.C,
                   num_classes=scenario.num_intentions)


def predict_episodes(params: SVMParams, episodes: Episodes, scenario: Scenario,
                     config: config_dict.ConfigDict):
    """Gaze log-probabilities for each test episode.

    A recording with too few valid samples (``config.min_valid_samples``) leaves gaze
    out of its episode: by the project's one rule (:mod:`jaxintent.modality`) its row
    holds ``UNAVAILABLE`` (0.0) in every entry -- finite, and not a distribution -- with
    ``available`` False, and fusion leaves it out through the mask.

    Args:
      params: a fitted gaze classifier.
      episodes: the test set; ``episodes.gaze`` holds one recording per episode.
      scenario: gives the K locations of interest.
      config: the ``gaze`` config.

    Returns:
      ``(log_probs [E, K], available [E] bool)``.
    """
    x, available = features(episodes.gaze, scenario, config)
    mask = jnp.asarray(available)
    # Unavailable rows of x are NaN; zeros keep the SVM's outputs finite before the mask.
    log_probs = predict_log_proba(params, jnp.asarray(np.where(available[:, None], x, 0.0),
                                                      params.mean.dtype))
    return jnp.where(mask[:, None], log_probs, UNAVAILABLE), mask


def predict_prefix(params: SVMParams, episodes: Episodes, scenario: Scenario,
                   config: config_dict.ConfigDict, times):
    """Gaze log-probabilities from the gaze seen so far, for streaming.

    Cut f of episode e sees the samples of its gaze recording taken by ``times[e, f]`` on
    the episode's clock (:mod:`jaxintent.data.clock`); the SVM sees the mean ray of the
    prefix's last ``last_samples`` valid samples, fewer early on
    (:func:`jaxintent.gaze.prefix_features`). Once the recording has ended this is
    :func:`predict_episodes`. A prefix with fewer than ``min_valid_samples`` valid samples,
    a cut before the recording's start included, is unavailable with ``UNAVAILABLE`` rows,
    whatever ``too_few_samples`` says. All cuts are one jitted, vmapped computation.

    Args:
      params: a fitted gaze classifier.
      episodes: the test set; ``episodes.gaze`` holds one recording per episode.
      scenario: gives the K locations of interest.
      config: the ``gaze`` config.
      times: [E, F] seconds on each episode's clock.

    Returns:
      ``(log_probs [E, F, K], available [E, F] bool)``.

    Raises:
      ValueError: for ``times`` that are not [E, F] or hold NaN (naming it), a bad config
        or malformed recordings.
    """
    x, available = prefix_features(episodes.gaze, scenario, config, times,
                                   start=clock.of(episodes).gaze)
    e, f, k = x.shape
    mask = jnp.asarray(available)
    # Unavailable rows of x are NaN; zeros keep the SVM's outputs finite before the mask.
    flat = np.where(available[..., None], x, 0.0).reshape(e * f, k)
    log_probs = predict_log_proba(params, jnp.asarray(flat, params.mean.dtype))
    log_probs = log_probs.reshape(e, f, params.num_classes)
    return jnp.where(mask[..., None], log_probs, UNAVAILABLE), mask


def save(params: SVMParams, path: str | Path) -> Path:
    """Writes a fitted gaze classifier to ``path`` (one ``.npz``, :mod:`jaxintent.checkpoint`).

    Returns:
      The path written.
    """
    return checkpoint.save(params, path, format=CHECKPOINT_FORMAT)


def load(path: str | Path) -> SVMParams:
    """Reads a gaze classifier written by :func:`save`.

    Raises:
      ValueError: naming the file, if it is not a gaze checkpoint (an objects checkpoint,
        also ``SVMParams``, included).
    """
    return checkpoint.load(SVMParams, path, format=CHECKPOINT_FORMAT)
