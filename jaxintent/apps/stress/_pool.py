"""The observation pool: classified world episodes under each noise level."""

from __future__ import annotations

import functools
from typing import NamedTuple

import numpy as np
from ml_collections import config_dict

from jaxintent import progress as progress_lib
from jaxintent import seeds
from jaxintent.data.outputs import ClassifierOutputs
from jaxintent.data.outputs import concatenate as concatenate_outputs
from jaxintent.pipeline import Classifiers, predict
from jaxintent.scenario import Scenario


class StreamPool(NamedTuple):
    """What the robot could know at F cuts of each pool episode: before the reach, along
    it, and at the episode's end (the last cut)."""

    log_probs: np.ndarray       # [P, F, M, K] per-modality log-probabilities
    mask: np.ndarray            # [P, F, M] bool
    end_points: np.ndarray      # [P, F, 3] the gesture model's predicted wrist end point
    #                             (NaN where it had none); the last cut: the observed one
    since_onset: np.ndarray     # [P, F] s from the reach's onset of each cut
    reach_duration: np.ndarray  # [P] s
    end: np.ndarray             # [P] s from the reach's onset to the episode's end (every
    #                             stream over: the last cut, the batch prediction)


class ObservationPool(NamedTuple):
    """Classified world episodes to draw observations from (P episodes, M modalities)."""

    outputs: ClassifierOutputs  # [P] every modality's log-probabilities, availability and
    #                             quality signals, with the true intentions
    level: np.ndarray       # [P] noise-level index
    end_points: np.ndarray  # [P, 3] observed wrist end point (last tracked sample, m)
    hands: np.ndarray       # [P, 3] palm position: where the object is handed over (m)
    # The streaming predictions, with ``stress.anticipation.enabled`` only (else None): at
    # ``stress.anticipation.lead_times`` before the reach's onset, then at its
    # ``fractions`` (the last one 1.0, its end).
    stream: StreamPool | None = None


# Per pool split: its seed streams (episodes, degradation).
SPLITS = {"calibration": ("stress_calibration_pool_episodes",
                          "stress_calibration_pool_degradation"),
          "test": ("stress_pool_episodes", "stress_pool_degradation")}


def build_pool(config: config_dict.ConfigDict, classifiers: Classifiers, scenario: Scenario,
               *, split: str = "test", partition, replicate: int = 0,
               noise: np.ndarray | None = None, progress: bool = True) -> ObservationPool:
    """Generates, degrades and classifies ``pool_per_intention`` episodes per intention and
    noise level (step 2 of :mod:`jaxintent.apps.stress`).

    The calibration and the test pool share nothing but the classifiers: their sentences
    are spoken by the calibration or the test side of ``partition`` (the replicate's own
    split of the world's held-out voices), their speech is degraded with
    that split's own noise recordings (``jaxintent.world.evaluation_noise``, never the
    keyword spotter's training noise), and every draw comes from the split's own seed
    streams (indexed by ``replicate``).

    Args:
      config: the full stress config.
      classifiers: trained by :func:`jaxintent.pipeline.train`.
      scenario: the kitchen scenario.
      split: ``"calibration"`` or ``"test"``.
      partition: the held-out voices' split, a ``jaxintent.world.speech.VoicePartition``
        (``jaxintent.world.voice_partition(config, replicate=replicate)``); the
        calibration and the test pool of a replicate take the same one.
      replicate: which replicate's seed streams to draw from.
      noise: the split's ``jaxintent.world.evaluation_noise`` (synthesised here if
        ``None``; pass it to reuse one synthesis across replicates).
      progress: progress bar on stderr.
    """
    from jaxintent import world as world_lib
    from jaxintent.world.degrade import check_level, degrade_episodes
    from jaxintent.world.reaching import handover_point

    if split not in SPLITS:
        raise ValueError(f"build_pool: split must be one of {list(SPLITS)}, got {split!r}")
    episode_stream, degradation_stream = SPLITS[split]
    if noise is None:
        noise = world_lib.evaluation_noise(config, split)
    s = config.stress
    k = scenario.num_intentions
    labels = np.repeat(np.arange(k, dtype=np.int32), s.pool.per_intention)
    parts = []
    world = config.world
    # Each level's episodes draw from their own stream: generated side by side, their
    # sentence chains share the synthesis workers.
    generated = world_lib.concurrently([functools.partial(
        world_lib.generate_episodes, scenario, world, labels,
        seeds.stream(config.seed, episode_stream, replicate, i), split=split,
        partition=partition) for i in range(len(s.pool.levels))])
    levels = progress_lib.bar(list(s.pool.levels.items()), desc=f"{split} pool", unit="level",
                              disable=not progress)
    for i, ((name, level), episodes) in enumerate(zip(levels, generated, strict=True)):
        degradation = check_level(level, f"stress.pool.levels.{name}")
        if degradation:
            episodes = degrade_episodes(
                episodes, noise=noise,
                rng=seeds.rng(config.seed, degradation_stream, replicate, i), **degradation)
        predictions = predict(classifiers, episodes, scenario, config)
        ends = np.stack([np.asarray(h, np.float64)[-1] for h in episodes.gesture.human])
        hands = np.stack([handover_point(scenario, world.gesture, e) for e in ends])
        stream = (_stream(config, classifiers, episodes, scenario, predictions, ends)
                  if s.anticipation.enabled else None)
        parts.append(ObservationPool(outputs=predictions,
                                     level=np.full(len(labels), i, np.int32),
                                     end_points=ends, hands=hands, stream=stream))
    return concatenate(parts)


def concatenate(parts: list[ObservationPool]) -> ObservationPool:
    """One pool of the episodes of ``parts`` (their streams too, where all have one)."""
    fields = {f: np.concatenate([getattr(p, f) for p in parts])
              for f in ("level", "end_points", "hands")}
    streams = [p.stream for p in parts]
    stream = (None if any(x is None for x in streams) else
              StreamPool(*(np.concatenate(x) for x in zip(*streams, strict=True))))
    return ObservationPool(outputs=concatenate_outputs([p.outputs for p in parts]), **fields,
                           stream=stream)


def _stream(config, classifiers: Classifiers, episodes, scenario: Scenario,
            predictions, ends: np.ndarray) -> StreamPool:
    """Every modality's prediction and the predicted end point at the anticipation cuts."""
    from jaxintent.data import clock
    from jaxintent.gesture import predict_prefixes
    from jaxintent.pipeline import predict_stream

    a = config.stress.anticipation
    fractions = np.asarray(a.fractions, np.float64)
    leads = np.asarray(a.lead_times, np.float64)
    duration = clock.reach_duration(episodes)
    onset = clock.reach_onset(episodes)
    # The episode ends once every stream is over, the reach's too (never before it: the
    # maximum only absorbs the rounding of two sums of the same times).
    end = np.maximum(clock.episode_end(episodes) - onset, duration)
    since_onset = np.concatenate([np.broadcast_to(-leads, (len(duration), len(leads))),
                                  fractions[None, :] * duration[:, None], end[:, None]],
                                 axis=1)
    stream = predict_stream(classifiers, episodes, scenario, config,
                            onset[:, None] + since_onset, final=predictions)
    # Seconds before the reach's end; a cut after it (the episode's end, when the sentence
    # outlasts the reach on the human timeline) sees the whole reach.
    before_end = np.maximum(duration[:, None] - since_onset, 0.0)
    prefix = predict_prefixes(classifiers.params["gesture"], episodes.gesture.human,
                              before_end, config.gesture, episodes.gesture.sample_rate)
    end_points = np.where(np.asarray(prefix.available)[..., None],
                          np.asarray(prefix.end_point, np.float64), np.nan)
    over = since_onset >= duration[:, None] - 1e-9    # the reach is over: what was observed
    end_points = np.where(over[..., None], ends[:, None], end_points)
    return StreamPool(stream.log_probs, stream.mask, end_points, since_onset, duration, end)
