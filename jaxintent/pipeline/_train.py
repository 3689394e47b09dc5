"""Training and applying every registered modality's classifier."""

from __future__ import annotations

import logging
from typing import Any, NamedTuple

import jax
import numpy as np
from ml_collections import config_dict

from jaxintent.data.types import Dataset, Episodes
from jaxintent.modality import Modality, check_predictions, training_data
from jaxintent.pipeline import registry
from jaxintent.scenario import Scenario
from jaxintent.timing import Timings

log = logging.getLogger("jaxintent")


class Classifiers(NamedTuple):
    """Trained classifiers: the modalities (in registry order) and their parameters."""

    modalities: tuple[Modality, ...]
    params: dict[str, Any]  # modality name -> fitted parameters

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(m.name for m in self.modalities)

    def summary(self) -> dict[str, dict[str, Any]]:
        """What each fit recorded about itself, by modality name (JSON-ready)."""
        return {m.name: m.summary(self.params[m.name]) for m in self.modalities}


class Predictions(NamedTuple):
    """Per-modality log-probabilities of a set of episodes."""

    log_probs: np.ndarray       # [E, M, K] float32; unavailable rows hold 0
    mask: np.ndarray            # [E, M] bool availability
    modalities: tuple[str, ...]  # the M names


def train(dataset: Dataset, config: config_dict.ConfigDict, *, key: jax.Array,
          modalities: tuple[Modality, ...] | None = None, progress: bool = False,
          timings: Timings | None = None) -> Classifiers:
    """Fits every modality on its training data.

    Args:
      dataset: holds each modality's ``train_field``.
      config: a full experiment config with one section per modality (its name).
      key: split into one key per modality, in registry order.
      modalities: which to train; ``None`` is the whole registry.
      progress: progress bars of long fits on stderr.
      timings: where ``fit_<name>`` durations are recorded.

    Returns:
      The trained :class:`Classifiers`.

    Raises:
      ValueError: if the dataset lacks a modality's training data or the config its
        section.
    """
    modalities = registry.modalities() if modalities is None else tuple(modalities)
    timings = Timings() if timings is None else timings
    keys = jax.random.split(key, len(modalities))
    data = {m.name: training_data(m, dataset) for m in modalities}
    params = {}
    for modality, k in zip(modalities, keys, strict=True):
        with timings.timed(f"fit_{modality.name}"):
            params[modality.name] = modality.fit(
                data[modality.name], dataset.scenario, _section(config, modality), key=k,
                progress=progress)
        log.info("trained %s in %.1f s", modality.name, timings.seconds[f"fit_{modality.name}"])
    return Classifiers(modalities, params)


def predict(classifiers: Classifiers, episodes: Episodes, scenario: Scenario,
            config: config_dict.ConfigDict, *, reuse: tuple[Episodes, Predictions] | None = None
            ) -> Predictions:
    """Every modality's log-probabilities for a set of episodes.

    Args:
      classifiers: from :func:`train`.
      episodes: the episodes to classify.
      scenario: the intentions (K) of the result.
      config: the experiment config (each modality reads its section).
      reuse: ``(clean_episodes, clean_predictions)``: a modality whose ``episode_field``
        is the same object in ``episodes`` as in ``clean_episodes`` (a degradation that
        left it untouched) keeps its clean predictions instead of being recomputed.

    Returns:
      :class:`Predictions`, modalities in the classifiers' order.
    """
    e, k = len(episodes.labels), scenario.num_intentions
    log_probs = np.zeros((e, len(classifiers.modalities), k), np.float32)
    mask = np.zeros((e, len(classifiers.modalities)), bool)
    for i, modality in enumerate(classifiers.modalities):
        field = modality.episode_field
        if reuse is not None and getattr(episodes, field) is getattr(reuse[0], field):
            log_probs[:, i], mask[:, i] = reuse[1].log_probs[:, i], reuse[1].mask[:, i]
            continue
        lp, available = modality.predict_episodes(
            classifiers.params[modality.name], episodes, scenario, _section(config, modality))
        log_probs[:, i], mask[:, i] = check_predictions(modality, lp, available, e, k)
    return Predictions(log_probs, mask, classifiers.names)


def _section(config: config_dict.ConfigDict, modality: Modality) -> config_dict.ConfigDict:
    if modality.name not in config:
        raise ValueError(f"the config has no {modality.name!r} section for the "
                         f"{modality.name} modality (add {modality.name}.default_config())")
    return config[modality.name]
