"""The simulated kitchen: seeded generators of all four modalities and of whole datasets.

Each modality's generator lives in its own module (``speech``, ``reaching``, ``gaze``,
``placements``) and documents its assumptions; this module only composes them. Every part
of a dataset draws from its own child of ``np.random.SeedSequence(seed)``, so the same
seed gives the same bytes and changing one part's size leaves the others untouched.

Training, calibration and test data are disjoint in voices, noise recordings and seeds:
keyword clips, calibration sentences and test sentences are spoken by three sets of
voices with no eSpeak variant in common (``dataset.provenance["voices"]`` records each
speaker's), the two evaluation sets draw from their own streams, and
:func:`evaluation_noise` gives each evaluation split background noise of its own for
degraded conditions, never the recordings the keyword spotter trained on.
"""

from __future__ import annotations

import numpy as np
from ml_collections import config_dict
from tqdm.auto import tqdm

from jaxintent import seeds
from jaxintent.data.types import Dataset, Episodes
from jaxintent.scenario import Scenario

# The order of the seed streams; append new parts at the end to keep old datasets.
PARTS = ("keywords", "gesture", "gaze", "objects", "episodes", "calibration")


def part_streams(seed: int) -> dict[str, np.random.SeedSequence]:
    """The seed sequence of each part of :func:`generate`'s dataset under ``seed`` (to
    regenerate one part alone, e.g. the keyword clips, exactly as the dataset holds it)."""
    return dict(zip(PARTS, np.random.SeedSequence(int(seed)).spawn(len(PARTS)), strict=True))


def generate(config: config_dict.ConfigDict, *, seed: int | None = None,
             progress: bool = True) -> Dataset:
    """Generates a whole kitchen dataset.

    Args:
      config: a full experiment config (``scenario`` and ``world`` sections are read).
      seed: overrides ``config.seed``.
      progress: show a progress bar on stderr.

    Returns:
      Training data of every modality, the multimodal test episodes
      (``world.episodes_per_intention`` per intention, test voices) and a disjoint set of
      calibration episodes (``world.calibration_episodes_per_intention``, calibration
      voices); ``provenance["voices"]`` maps every speaker id to its eSpeak voice.
    """
    from jaxintent.world import gaze, placements, reaching, speech

    scenario = Scenario.from_dict(config.scenario)
    world = config.world
    seed = int(config.seed if seed is None else seed)
    streams = part_streams(seed)
    rng = {name: np.random.default_rng(s) for name, s in streams.items()}
    k = scenario.num_intentions
    steps = [
        ("speech clips", lambda: speech.synthesize_keywords(scenario, world.speech,
                                                            rng["keywords"])),
        ("reaching demos", lambda: reaching.generate_demonstrations(scenario, world.gesture,
                                                                    rng["gesture"])),
        ("gaze streams", lambda: gaze.generate_gaze(
            scenario, world.gaze, _labels(k, world.gaze.recordings_per_intention),
            rng["gaze"])),
        ("object placements", lambda: placements.generate_placements(
            scenario, world.objects, _labels(k, world.objects.placements_per_intention),
            rng["objects"])),
        ("test episodes", lambda: generate_episodes(
            scenario, world, _labels(k, world.episodes_per_intention), streams["episodes"])),
        ("calibration episodes", lambda: generate_episodes(
            scenario, world, _labels(k, world.calibration_episodes_per_intention),
            streams["calibration"], split="calibration")),
    ]
    parts = {}
    with tqdm(steps, desc="world", unit="part", disable=not progress) as bar:
        for (name, make), field in zip(bar, PARTS, strict=True):
            bar.set_postfix_str(name)
            parts[field] = make()
    return Dataset(
        scenario=scenario, keywords=parts["keywords"], gesture=parts["gesture"],
        gaze=parts["gaze"], objects=parts["objects"], episodes=parts["episodes"],
        calibration=parts["calibration"],
        provenance={"generator": "jaxintent.world.generate", "seed": seed,
                    "world": world.to_dict(),
                    "voices": speech.speaker_voices(world.speech)})


def generate_episodes(scenario: Scenario, world: config_dict.ConfigDict, labels: np.ndarray,
                      seed: np.random.SeedSequence, *, split: str = "test") -> Episodes:
    """Multimodal episodes: for each label one sentence, reach, gaze stream and placement.

    The four recordings of an episode share only its intention (the modalities are
    conditionally independent given the intention, the assumption the opinion pool makes);
    each modality draws from its own child stream of ``seed``, independent of training data.

    Args:
      scenario: the scenario.
      world: the config's ``world`` section.
      labels: [E] intention indices.
      seed: the episodes' own stream (never one that made other data).
      split: whose voices speak the sentences, ``"test"`` (``sf00 …``) or
        ``"calibration"`` (``cf00 …``); see ``speech.synthesize_sentences``.
    """
    from jaxintent.world import gaze, placements, reaching, speech

    s_speech, s_gesture, s_gaze, s_objects = (np.random.default_rng(s) for s in seed.spawn(4))
    return Episodes(
        labels=labels,
        speech=speech.synthesize_sentences(scenario, world.speech, labels, s_speech,
                                           split=split),
        gesture=reaching.generate_reaches(scenario, world.gesture, labels, s_gesture),
        gaze=gaze.generate_gaze(scenario, world.gaze, labels, s_gaze),
        objects=placements.generate_placements(scenario, world.objects, labels, s_objects))


def evaluation_noise(config: config_dict.ConfigDict, split: str,
                     seed: int | None = None) -> np.ndarray:
    """Background-noise recordings for degrading one evaluation split's episodes.

    The same kinds, number, length and level as the training noise
    (``dataset.keywords.noise``, which the keyword spotter trained and augmented on), but
    synthesised from the split's own seed stream (``world_calibration_noise`` or
    ``world_test_noise`` in :data:`jaxintent.seeds.STREAMS`): the calibration and the test
    split each get recordings of their own, and neither shares one with training, so a
    "noisy kitchen" condition measures robustness to noise the spotter has not heard.

    Args:
      config: a full experiment config (``scenario`` and ``world.speech`` are read).
      split: ``"calibration"`` or ``"test"``.
      seed: the run's root seed; ``config.seed`` if ``None``.

    Returns:
      [B, L] int16 recordings, ``world.speech.noise_per_kind`` of each of
      ``world.speech.noise_kinds`` in that order, ``noise_seconds`` long at 16 kHz.
    """
    from jaxintent.world import speech

    if split not in speech.HELD_OUT_SPLITS:
        raise ValueError(f"evaluation_noise: split must be one of "
                         f"{list(speech.HELD_OUT_SPLITS)}, got {split!r}")
    seed = int(config.seed if seed is None else seed)
    noise, _ = speech.synthesize_noise(Scenario.from_dict(config.scenario), config.world.speech,
                                       seeds.rng(seed, f"world_{split}_noise"))
    return noise


def _labels(num_intentions: int, per_intention: int) -> np.ndarray:
    return np.repeat(np.arange(num_intentions, dtype=np.int32), per_intention)
