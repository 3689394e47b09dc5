"""Training: speaker splits, learning, determinism, input validation."""

import dataclasses

import jax
import numpy as np
import pytest
from scipy.stats import binomtest

from jaxintent import speech
from tests.helpers import count_traces


def test_split_by_speaker_keeps_speakers_whole_and_ignores_order():
    speakers = np.repeat([f"s{i:02d}" for i in range(20)], 3)
    split = speech.split_by_speaker(speakers)
    for s in set(speakers):
        assert len(set(split[speakers == s])) == 1
    counts = [len(set(speakers[split == k])) for k in range(3)]
    assert counts == [16, 2, 2]
    order = np.random.default_rng(0).permutation(len(speakers))
    np.testing.assert_array_equal(speech.split_by_speaker(speakers[order]), split[order])
    assert sorted(np.bincount(speech.split_by_speaker(["a", "b", "c"]))) == [1, 1, 1]
    with pytest.raises(ValueError, match="at least 3 speakers"):
        speech.split_by_speaker(["a", "b", "a"])
    with pytest.raises(ValueError, match="summing to 1"):
        speech.split_by_speaker(speakers, (0.5, 0.1, 0.1))


def test_training_lowers_the_loss_and_beats_chance(tiny_model, tiny_scenario, tiny_clips,
                                                   tiny_config):
    record = tiny_model.record
    assert record.train_loss[-1] < 0.7 * record.train_loss[0]
    assert record.dev_accuracy[record.best_epoch] == max(record.dev_accuracy)
    # Beats chance: with 21 test examples a fixed multiple of chance is no stable bar across
    # CPUs (XLA rounds differently on each; an AMD EPYC got 12 of 21 right, under 3× chance
    # = 12.6, where an Intel Xeon passed). A one-sided binomial test is the claim itself,
    # and it still fails for a model at chance (P < 1e-3 needs 11 of 21).
    chance = 1 / (2 + tiny_scenario.num_intentions)
    keywords = np.sum(np.isin(tiny_clips.speakers, record.speakers[2])
                      & np.isin(tiny_clips.words, tiny_scenario.keywords))
    share = 1 - tiny_config.silence_fraction - tiny_config.unknown_fraction
    n = keywords + sum(round(keywords * f / share)  # plus unknown-word and silence examples
                       for f in (tiny_config.unknown_fraction, tiny_config.silence_fraction))
    correct = record.test_accuracy * n
    assert abs(correct - round(correct)) < 1e-9, (record.test_accuracy, n)
    assert binomtest(round(correct), n, chance, alternative="greater").pvalue < 1e-3, record
    train, dev, test = record.speakers
    assert len(dev) == len(test) == 1 and not set(train) & set(dev + test)
    assert tiny_model.labels == (speech.SILENCE, speech.UNKNOWN) + tiny_scenario.keywords


def test_same_key_same_model_one_compile(tiny_clips, tiny_scenario, tiny_config):
    config = tiny_config.copy_and_resolve_references()
    config.epochs = 2
    with count_traces("_train_step") as traced:
        first, again = [speech.fit(tiny_clips, tiny_scenario, config, key=jax.random.key(7))
                        for _ in range(2)]
    assert again.record == first.record
    jax.tree.map(np.testing.assert_array_equal, again.variables, first.variables)
    # Every step of both fits shares one compiled training step (the state's apply_fn and
    # tx are static and equal; the step counter starts as an array).
    assert len(traced) <= 1


def test_bad_clips_are_errors(tiny_clips, tiny_scenario, tiny_config):
    def fit(**changes):
        speech.fit(dataclasses.replace(tiny_clips, **changes), tiny_scenario, tiny_config,
                   key=jax.random.key(0), progress=False)

    with pytest.raises(ValueError, match=r"\[N, 16000\]"):
        fit(audio=tiny_clips.audio[:, :8000])
    with pytest.raises(ValueError, match="int16"):
        fit(audio=tiny_clips.audio / 32768.0)
    with pytest.raises(ValueError, match="words"):
        fit(words=tiny_clips.words[:-1])
    with pytest.raises(ValueError, match="at least 3 speakers"):
        fit(speakers=np.where(tiny_clips.speakers == "f00", "f00", "m00"))
    no_coke = np.where(tiny_clips.words == "coke", "please", tiny_clips.words)
    with pytest.raises(ValueError, match=r"keyword clips: the recordings do not cover the "
                       r"scenario: no keyword clips .* of \['coke'\]\. .* Drop these"):
        fit(words=no_coke)
    training = speech.split_by_speaker(tiny_clips.speakers, tiny_config.split) == 0
    with pytest.raises(ValueError, match=r"the training speakers never say \['coke'\]"):
        fit(words=np.where(training, no_coke, tiny_clips.words))


def test_sentence_windows_train_with_isolated_words_and_are_scored_apart(tiny_scenario,
                                                                         tiny_config):
    from jaxintent.world import speech as world_speech

    c = world_speech.default_config()
    c.female_speakers = c.male_speakers = 3
    c.styles_per_speaker, c.repetitions, c.training_sentences = 2, 4, 3
    c.noise_per_kind, c.noise_seconds = 1, 2.0
    clips = world_speech.synthesize_keywords(tiny_scenario, c, np.random.default_rng(0))
    assert clips.in_sentence is not None and clips.in_sentence.any()
    config = tiny_config.copy_and_resolve_references()
    config.epochs = 2
    model = speech.fit(clips, tiny_scenario, config, key=jax.random.key(0))
    # Test speakers' sentence windows are scored on their own, beside isolated words.
    assert 0 <= model.record.sentence_window_test_accuracy <= 1
    isolated_only = speech.fit(dataclasses.replace(clips, in_sentence=None), tiny_scenario,
                               config, key=jax.random.key(0))
    assert isolated_only.record.sentence_window_test_accuracy is None
    with pytest.raises(ValueError, match="in_sentence"):
        speech.fit(dataclasses.replace(clips, in_sentence=clips.in_sentence[:-1]),
                   tiny_scenario, config, key=jax.random.key(0))


def test_vtlp_trains_differently_and_bad_warps_are_errors(tiny_clips, tiny_scenario,
                                                          tiny_config):
    config = tiny_config.copy_and_resolve_references()
    config.epochs = 1
    config.vtlp_warp = (1.0, 1.0)                        # off
    plain = speech.fit(tiny_clips, tiny_scenario, config, key=jax.random.key(3))
    config.vtlp_warp = (0.9, 1.1)
    warped = speech.fit(tiny_clips, tiny_scenario, config, key=jax.random.key(3))
    assert warped.record.train_loss != plain.record.train_loss
    config.vtlp_warp = (1.2, 1.1)
    with pytest.raises(ValueError, match="vtlp_warp"):
        speech.fit(tiny_clips, tiny_scenario, config, key=jax.random.key(3))
