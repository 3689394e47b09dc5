"""The simulated kitchen: seeded generators of all four modalities and of whole datasets.

Each modality's generator lives in its own module (``speech``, ``reaching``, ``gaze``,
``placements``) and documents its assumptions; :mod:`jaxintent.world.timeline` says when
an episode's cues come (on the ``"human"`` timeline gaze and speech lead the hand as
people's do; on the ``"synchronous"`` one every recording ends with the reach), and this
module only composes them. Every part
of a dataset draws from its own child of ``np.random.SeedSequence(seed)``, so the same
seed gives the same bytes and changing one part's size leaves the others untouched.

Training, calibration and test data are disjoint in voices, noise recordings and seeds:
keyword clips are spoken by keyword speakers, the command sentences by one pool of
held-out voices with no eSpeak variant in common with them, which each seed splits at
random, half of each gender to either side, into calibration and test speakers
(:func:`voice_partition`; the two sides are disjoint and, under that draw,
exchangeable). ``dataset.provenance["voices"]`` records each speaker's voice and
``dataset.provenance["voice_partition"]`` the split. The two evaluation sets draw from
their own streams, and :func:`evaluation_noise` gives each evaluation split background
noise of its own for degraded conditions, never the recordings the keyword spotter
trained on.
"""

from __future__ import annotations

import functools
import logging

import numpy as np
from ml_collections import config_dict

from jaxintent import progress as progress_lib
from jaxintent import seeds
from jaxintent.data.types import Dataset
from jaxintent.scenario import Scenario
from jaxintent.world import _pool
from jaxintent.world._episodes import generate_episodes, timeline_of, training_gaze
from jaxintent.world._pool import concurrently
from jaxintent.world.cache import WorldCache, part_inputs
from jaxintent.world.timeline import TIMELINES

log = logging.getLogger("jaxintent")

__all__ = ["PARTS", "TIMED_PARTS", "TIMELINES", "WorldCache", "concurrently",
           "evaluation_noise", "generate",
           "generate_episodes", "part_streams", "timeline_of", "training_gaze",
           "voice_partition"]

# The order of the seed streams; append new parts at the end to keep old datasets.
PARTS = ("keywords", "gesture", "gaze", "objects", "episodes", "calibration", "voices")
# The parts whose recordings depend on the timeline (``world.timeline``).
TIMED_PARTS = ("gaze", "episodes", "calibration")


def part_streams(seed: int) -> dict[str, np.random.SeedSequence]:
    """The seed sequence of each part of :func:`generate`'s dataset under ``seed`` (to
    regenerate one part alone, e.g. the keyword clips, exactly as the dataset holds it)."""
    return dict(zip(PARTS, np.random.SeedSequence(int(seed)).spawn(len(PARTS)), strict=True))


def generate(config: config_dict.ConfigDict, *, seed: int | None = None,
             progress: bool = True, parts=None, timeline: str | None = None,
             cache: WorldCache | None = None, workers: int | None = None) -> Dataset:
    """Generates a whole kitchen dataset.

    Args:
      config: a full experiment config (``scenario`` and ``world`` sections are read).
      seed: overrides ``config.seed``.
      progress: show a progress bar on stderr.
      parts: which parts to make (of ``PARTS`` but ``"voices"``); ``None``: all. A part
        left out is ``None``; every part made is the same as in the whole dataset.
      timeline: overrides ``world.timeline`` (``"human"`` or ``"synchronous"``; see
        :mod:`jaxintent.world.timeline`); the parts of ``TIMED_PARTS`` depend on it.
      cache: a :class:`~jaxintent.world.cache.WorldCache` to take parts from where an
        earlier call made them with the same inputs, and to store the others in; the
        dataset is the same either way.
      workers: processes that synthesise speech in parallel; ``None``: the environment
        variable ``JAXINTENT_WORKERS``, else ``os.cpu_count()``; 1: all in this process,
        none started. The dataset is the same bytes for any number (``world.speech``).

    Returns:
      Training data of every modality, the multimodal test episodes
      (``world.episodes_per_intention`` per intention, test voices) and a disjoint set of
      calibration episodes (``world.calibration_episodes_per_intention``, calibration
      voices); ``provenance["voices"]`` maps every speaker id (the whole held-out pool
      too) to its eSpeak voice, ``provenance["voice_partition"]`` lists the calibration
      and the test speakers (the seed's :func:`voice_partition`).
    """
    from jaxintent.world import placements, reaching, speech

    scenario = Scenario.from_dict(config.scenario)
    world = config.world
    timeline = timeline_of(world, timeline)
    seed = int(config.seed if seed is None else seed)
    made = [part for part in PARTS if part != "voices"]  # the partition is drawn below
    wanted = made if parts is None else list(parts)
    unknown = sorted(set(wanted) - set(made))
    if unknown:
        raise ValueError(f"world.generate: parts {unknown} are not parts of a dataset; "
                         f"choose from {made}")
    streams = part_streams(seed)
    rng = {name: np.random.default_rng(s) for name, s in streams.items()}
    k = scenario.num_intentions
    partition = speech.partition_voices(world.speech, rng["voices"])
    steps = [
        ("speech clips", lambda: speech.synthesize_keywords(scenario, world.speech,
                                                            rng["keywords"], workers=workers)),
        ("reaching demos", lambda: reaching.generate_demonstrations(scenario, world.gesture,
                                                                    rng["gesture"])),
        ("gaze streams", lambda: training_gaze(
            scenario, world, _labels(k, world.gaze.recordings_per_intention), rng["gaze"],
            timeline=timeline)),
        ("object placements", lambda: placements.generate_placements(
            scenario, world.objects, _labels(k, world.objects.placements_per_intention),
            rng["objects"])),
        ("test episodes", lambda: generate_episodes(
            scenario, world, _labels(k, world.episodes_per_intention), streams["episodes"],
            partition=partition, timeline=timeline, workers=workers)),
        ("calibration episodes", lambda: generate_episodes(
            scenario, world, _labels(k, world.calibration_episodes_per_intention),
            streams["calibration"], split="calibration", partition=partition,
            timeline=timeline, workers=workers)),
    ]
    chosen = [(step, field) for step, field in zip(steps, made, strict=True)
              if field in wanted]
    def part(name, make, field):
        if cache is None:
            return make()
        value, hit = cache.part(part_inputs(config, field, seed=seed, timeline=timeline),
                                scenario, make)
        if hit:
            log.info("world: %s from the cache (%s)", name, cache.folder)
        return value

    out = dict.fromkeys(made)
    # Each part draws from its own stream, so the parts may be made side by side: the
    # sentence chains of the keyword clips and of both episode sets then share the workers.
    values = _pool.concurrently([functools.partial(part, name, make, field)
                                 for (name, make), field in chosen], workers)
    with progress_lib.bar(chosen, desc="world", unit="part", disable=not progress) as bar:
        for ((name, _), field), value in zip(bar, values, strict=True):
            bar.set_postfix_str(name)
            out[field] = value
    return Dataset(
        scenario=scenario, keywords=out["keywords"], gesture=out["gesture"],
        gaze=out["gaze"], objects=out["objects"], episodes=out["episodes"],
        calibration=out["calibration"],
        provenance={"generator": "jaxintent.world.generate", "seed": seed,
                    "world": world.to_dict(), "timeline": timeline,
                    "voices": speech.speaker_voices(world.speech),
                    "voice_partition": {"calibration": list(partition.calibration),
                                        "test": list(partition.test)}})


def voice_partition(config: config_dict.ConfigDict, seed: int | None = None, *,
                    replicate: int | None = None):
    """Which held-out speakers speak the calibration and which the test sentences.

    Args:
      config: a full experiment config (``world.speech`` is read).
      seed: the root seed; ``config.seed`` if ``None``.
      replicate: ``None`` for the partition that :func:`generate`'s dataset of ``seed``
        uses (its ``"voices"`` part stream); a stress replicate's index for that
        replicate's own draw (stream ``stress_voice_partition`` of
        :data:`jaxintent.seeds.STREAMS`), so each replicate redraws the split.

    Returns:
      a ``speech.VoicePartition`` (see ``speech.partition_voices``).
    """
    from jaxintent.world import speech

    seed = int(config.seed if seed is None else seed)
    rng = (np.random.default_rng(part_streams(seed)["voices"]) if replicate is None
           else seeds.rng(seed, "stress_voice_partition", replicate))
    return speech.partition_voices(config.world.speech, rng)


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
