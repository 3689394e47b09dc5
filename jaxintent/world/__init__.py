"""The simulated kitchen: seeded generators of all four modalities and of whole datasets.

Each modality's generator lives in its own module (``speech``, ``reaching``, ``gaze``,
``placements``) and documents its assumptions; this module only composes them. Every part
of a dataset draws from its own child of ``np.random.SeedSequence(seed)``, so the same
seed gives the same bytes and changing one part's size leaves the others untouched.
"""

from __future__ import annotations

import numpy as np
from ml_collections import config_dict
from tqdm.auto import tqdm

from jaxintent.data.types import Dataset, Episodes
from jaxintent.scenario import Scenario

# The order of the seed streams; append new parts at the end to keep old datasets.
PARTS = ("keywords", "gesture", "gaze", "objects", "episodes", "calibration")


def generate(config: config_dict.ConfigDict, *, seed: int | None = None,
             progress: bool = True) -> Dataset:
    """Generates a whole kitchen dataset.

    Args:
      config: a full experiment config (``scenario`` and ``world`` sections are read).
      seed: overrides ``config.seed``.
      progress: show a progress bar on stderr.

    Returns:
      Training data of every modality, the multimodal test episodes
      (``world.episodes_per_intention`` per intention) and a disjoint set of calibration
      episodes (``world.calibration_episodes_per_intention``).
    """
    from jaxintent.world import gaze, placements, reaching, speech

    scenario = Scenario.from_dict(config.scenario)
    world = config.world
    seed = int(config.seed if seed is None else seed)
    streams = dict(zip(PARTS, np.random.SeedSequence(seed).spawn(len(PARTS)), strict=True))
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
            streams["calibration"])),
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
                    "world": world.to_dict()})


def generate_episodes(scenario: Scenario, world: config_dict.ConfigDict, labels: np.ndarray,
                      seed: np.random.SeedSequence) -> Episodes:
    """Multimodal episodes: for each label one sentence, reach, gaze stream and placement.

    The four recordings of an episode share only its intention (the modalities are
    conditionally independent given the intention, the assumption the opinion pool makes);
    each modality draws from its own child stream of ``seed``, independent of training data.
    """
    from jaxintent.world import gaze, placements, reaching, speech

    s_speech, s_gesture, s_gaze, s_objects = (np.random.default_rng(s) for s in seed.spawn(4))
    return Episodes(
        labels=labels,
        speech=speech.synthesize_sentences(scenario, world.speech, labels, s_speech),
        gesture=reaching.generate_reaches(scenario, world.gesture, labels, s_gesture),
        gaze=gaze.generate_gaze(scenario, world.gaze, labels, s_gaze),
        objects=placements.generate_placements(scenario, world.objects, labels, s_objects))


def _labels(num_intentions: int, per_intention: int) -> np.ndarray:
    return np.repeat(np.arange(num_intentions, dtype=np.int32), per_intention)
