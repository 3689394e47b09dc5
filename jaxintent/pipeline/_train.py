"""Training and applying every registered modality's classifier."""

from __future__ import annotations

import logging
from typing import Any, NamedTuple

import jax
import numpy as np
from ml_collections import config_dict

from jaxintent.data.coverage import check_coverage
from jaxintent.data.outputs import ClassifierOutputs
from jaxintent.data.types import Dataset, Episodes
from jaxintent.modality import Modality, check_predictions, check_quality, training_data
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


def quality_names(modalities) -> tuple[tuple[str, ...], ...]:
    """Each modality's quality-signal names, in the order of ``modalities``."""
    return tuple(tuple(m.quality_names) if m.quality is not None else ()
                 for m in modalities)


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
        section, or if the training data do not cover the scenario (an intention without
        examples in some part: the error names them all, before anything trains).
    """
    modalities = registry.modalities() if modalities is None else tuple(modalities)
    timings = Timings() if timings is None else timings
    keys = jax.random.split(key, len(modalities))
    data = {m.name: training_data(m, dataset) for m in modalities}
    check_coverage(dataset, [m.train_field for m in modalities])
    params = {}
    for modality, k in zip(modalities, keys, strict=True):
        with timings.timed(f"fit_{modality.name}"):
            params[modality.name] = modality.fit(
                data[modality.name], dataset.scenario, _section(config, modality), key=k,
                progress=progress)
        log.info("trained %s in %.1f s", modality.name, timings.seconds[f"fit_{modality.name}"])
    return Classifiers(modalities, params)


def predict(classifiers: Classifiers, episodes: Episodes, scenario: Scenario,
            config: config_dict.ConfigDict, *,
            reuse: tuple[Episodes, ClassifierOutputs] | None = None,
            quality: bool = True) -> ClassifierOutputs:
    """Every modality's log-probabilities for a set of episodes.

    Args:
      classifiers: from :func:`train`.
      episodes: the episodes to classify.
      scenario: the intentions (K) of the result.
      config: the experiment config (each modality reads its section).
      reuse: ``(clean_episodes, clean_predictions)``: a modality whose ``episode_field``
        is the same object in ``episodes`` as in ``clean_episodes`` (a degradation that
        left it untouched) keeps its clean predictions (and quality) instead of being
        recomputed.
      quality: also compute each modality's quality signals (``Modality.quality``).

    Returns:
      The episodes' ``ClassifierOutputs`` [E]: each modality's log-probabilities (in the
      classifiers' order; unavailable rows hold 0) with the episodes' labels and, with
      ``quality``, each observation's quality signals (``Modality.quality``; a modality's
      columns past its own signals, and unavailable rows, hold 0).
    """
    e, k = len(episodes.labels), scenario.num_intentions
    names = quality_names(classifiers.modalities)
    m = len(classifiers.modalities)
    log_probs = np.zeros((e, m, k), np.float32)
    mask = np.zeros((e, m), bool)
    signals = np.zeros((e, m, max(map(len, names), default=0)), np.float32)
    reused_quality = None if reuse is None else reuse[1].quality
    if reuse is not None and quality and reused_quality is None:
        raise ValueError("predict: quality=True, but the reused predictions have none")
    for i, modality in enumerate(classifiers.modalities):
        field = modality.episode_field
        if reuse is not None and getattr(episodes, field) is getattr(reuse[0], field):
            log_probs[:, i], mask[:, i] = reuse[1].log_probs[:, i], reuse[1].mask[:, i]
            if reused_quality is not None and quality:
                signals[:, i] = reused_quality[:, i]
            continue
        section = _section(config, modality)
        params = classifiers.params[modality.name]
        lp, available = modality.predict_episodes(params, episodes, scenario, section)
        log_probs[:, i], mask[:, i] = check_predictions(modality, lp, available, e, k)
        if quality and names[i] and modality.quality is not None:
            q = check_quality(modality, modality.quality(params, episodes, scenario, section), e)
            signals[:, i, :len(names[i])] = np.where(mask[:, i, None], q, 0.0)
    if not quality:
        return ClassifierOutputs(log_probs, mask, episodes.labels, classifiers.names,
                                 scenario.intention_names)
    return ClassifierOutputs(log_probs, mask, episodes.labels, classifiers.names,
                             scenario.intention_names, signals, names)


def _section(config: config_dict.ConfigDict, modality: Modality) -> config_dict.ConfigDict:
    if modality.name not in config:
        raise ValueError(f"the config has no {modality.name!r} section for the "
                         f"{modality.name} modality (add {modality.name}.default_config())")
    return config[modality.name]
