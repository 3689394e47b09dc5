"""A tiny keyword world shared by the speech tests: 3 keywords, 6 speakers, one model."""

import jax
import numpy as np
import pytest

from jaxintent import speech
from jaxintent.configs import kitchen
from jaxintent.data.types import Episodes, Sentences
from jaxintent.scenario import Scenario
from jaxintent.world import speech as world_speech
from tests.speech.helpers import clip_of, sentence_of


@pytest.fixture(scope="session")
def tiny_scenario():
    d = kitchen.get_scenario().to_dict()
    keep = [0, 1, 6]  # board, tomato, coke: distinct sounds
    d["intentions"] = [d["intentions"][i] for i in keep]
    d["habits"] = [d["habits"][i] for i in keep]
    d["unknown_words"] = ["please", "give", "the"]
    return Scenario.from_dict(d)


@pytest.fixture(scope="session")
def tiny_clips(tiny_scenario):
    c = world_speech.default_config()
    c.female_speakers = c.male_speakers = 4   # 8 speakers: 6 train, 1 dev, 1 test
    c.styles_per_speaker = 1
    c.repetitions = 5
    c.training_sentences = 0  # isolated words only: the tests' reference behaviour
    c.noise_per_kind = 1
    c.noise_seconds = 2.0
    return world_speech.synthesize_keywords(tiny_scenario, c, np.random.default_rng(0))


@pytest.fixture(scope="session")
def tiny_config():
    c = speech.default_config()
    # ~120 steps: Adam gets there in fewer steps than Honk's SGD, which needs hundreds.
    c.epochs = 30
    c.batch_size = 32
    c.optimizer = "adam"
    c.learning_rate = 3e-3
    c.pool_temperature = 0.0  # the paper's rule, which the spotting tests check against
    c.eval_batch_size = 32
    return c


@pytest.fixture(scope="session")
def tiny_model(tiny_clips, tiny_scenario, tiny_config):
    return speech.fit(tiny_clips, tiny_scenario, tiny_config, key=jax.random.key(0),
                      progress=False)


@pytest.fixture(scope="session")
def mixed_episodes(tiny_clips):
    """Three episodes: a sentence, an empty recording (unavailable), one isolated word."""
    audio = (sentence_of(tiny_clips, "board", "f00"), np.zeros(0, np.int16),
             clip_of(tiny_clips, "coke", "f00"))
    sentences = Sentences(audio=audio, texts=np.array(["", "", ""]),
                          speakers=np.array(["f00"] * 3))
    return Episodes(labels=np.array([0, 1, 2]), speech=sentences, gesture=None, gaze=None,
                    objects=None)
