"""An episode's recordings on its clock, on either of the world's timelines.

:func:`generate_episodes` composes one sentence, reach, gaze recording and scene per
label; on the ``"human"`` timeline it places them on the episode's clock as
:mod:`jaxintent.world.timeline` says people's cues come, on the ``"synchronous"`` one it
makes every recording end with the reach (``Episodes.clock`` None). The gaze classifier's
training recordings follow the same timeline (:func:`training_gaze`).
"""

from __future__ import annotations

import numpy as np
from ml_collections import config_dict

from jaxintent.data.types import GAZE_RATE, SAMPLE_RATE, Clock, Episodes, GazeRecordings
from jaxintent.scenario import Scenario
from jaxintent.world import timeline as timeline_lib
from jaxintent.world.timeline import timeline_of


def generate_episodes(scenario: Scenario, world: config_dict.ConfigDict, labels: np.ndarray,
                      seed: np.random.SeedSequence, *, split: str = "test", partition,
                      timeline: str | None = None, workers: int | None = None) -> Episodes:
    """Multimodal episodes: for each label one sentence, reach, gaze stream and placement.

    The four recordings of an episode share only its intention and, on the human
    timeline, its cue times (the modalities are conditionally independent given the
    intention, the assumption the opinion pool makes, and the timing carries no
    intention); each modality draws from its own child stream of ``seed``, independent of
    training data, so the sentences, reaches and scenes of a seed are the same on both
    timelines and only the gaze and the clock differ.

    Args:
      scenario: the scenario.
      world: the config's ``world`` section.
      labels: [E] intention indices.
      seed: the episodes' own stream (never one that made other data).
      split: whose voices speak the sentences, ``"test"`` or ``"calibration"``: that
        side of ``partition``; see ``speech.synthesize_sentences``.
      partition: the held-out speakers' split, a ``speech.VoicePartition`` (a dataset's
        is ``jaxintent.world.voice_partition``).
      timeline: ``"human"`` or ``"synchronous"``; ``None``: ``world.timeline``.
      workers: processes that speak the sentences (``speech.synthesize_commands``); the
        episodes do not depend on it.

    Returns:
      The episodes; on the human timeline with their ``clock``, gaze recorded from
      ``world.timing.lead_in`` before the reach's onset to the episode's end and the
      sentence placed so that its keyword begins when
      :func:`jaxintent.world.timeline.draw_events` says.
    """
    from jaxintent.world import gaze, placements, reaching, speech

    name = timeline_of(world, timeline)
    s_speech, s_gesture, s_gaze, s_objects, s_timing = (
        np.random.default_rng(s) for s in seed.spawn(5))
    commands = speech.synthesize_commands(scenario, world.speech, labels, s_speech,
                                          split=split, partition=partition, workers=workers)
    reaches = reaching.generate_reaches(scenario, world.gesture, labels, s_gesture)
    objects = placements.generate_placements(scenario, world.objects, labels, s_objects)
    if name == "synchronous":
        return Episodes(labels=labels, speech=commands.sentences, gesture=reaches,
                        gaze=gaze.generate_gaze(scenario, world.gaze, labels, s_gaze),
                        objects=objects)
    duration = np.array([(len(h) - 1) / reaches.sample_rate for h in reaches.human])
    events = timeline_lib.draw_events(world.timing, duration, s_timing)
    # Seconds from the reach's onset: the sentence's first and last samples.
    audio_start = events.keyword - commands.keyword_onsets
    audio_end = audio_start + np.array([(len(a) - 1) / SAMPLE_RATE
                                        for a in commands.sentences.audio])
    lead_in = float(world.timing.lead_in)
    recordings = gaze.generate_timed_gaze(scenario, world.gaze, labels, events,
                                          np.full(len(labels), -lead_in),
                                          np.maximum(duration, audio_end), s_gaze)
    origin = np.minimum(-lead_in, audio_start)   # the episode's first sample: clock 0
    return Episodes(labels=labels, speech=commands.sentences, gesture=reaches,
                    gaze=recordings, objects=objects,
                    clock=Clock(speech=audio_start - origin, gesture=-origin,
                                gaze=-lead_in - origin))


def training_gaze(scenario: Scenario, world: config_dict.ConfigDict, labels: np.ndarray,
                  rng: np.random.Generator, *, timeline: str | None = None
                  ) -> GazeRecordings:
    """The gaze classifier's training recordings, ``world.gaze.duration`` seconds each.

    On the synchronous timeline the stationary recordings of
    :func:`jaxintent.world.gaze.generate_gaze`; on the human timeline the last
    ``duration`` seconds before the end of a reach (where the original study's system
    decided), of a person whose gaze follows :mod:`jaxintent.world.timeline`, the reach's
    duration drawn as :mod:`jaxintent.world.reaching` draws it.
    """
    from jaxintent.world import gaze, reaching

    if timeline_of(world, timeline) == "synchronous":
        return gaze.generate_gaze(scenario, world.gaze, labels, rng)
    samples = int(round(world.gaze.duration * GAZE_RATE))
    rate = float(world.gesture.sample_rate)
    duration = np.array([(reaching.reach_samples(reaching.draw_duration(world.gesture, rng),
                                                 rate) - 1) / rate for _ in labels])
    events = timeline_lib.draw_events(world.timing, duration, rng)
    return gaze.generate_timed_gaze(scenario, world.gaze, labels, events,
                                    duration - (samples - 1) / GAZE_RATE, duration, rng)
