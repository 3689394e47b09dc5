"""Training, calibration and test data share no voice, noise recording or seed stream.

Checked on data generated from every shipped config, shrunken only in sizes that no voice
depends on (repetitions, recordings per intention, noise length), never in a voice list or
the speaker counts.
"""

import itertools

import numpy as np
import pytest

from jaxintent import seeds, speech, world
from jaxintent.config import load_config
from jaxintent.world import speech as world_speech

CONFIGS = ("default", "paper", "smoke", "stress")
SHRINK = [
    "world.speech.repetitions=1", "world.speech.noise_per_kind=1",
    "world.speech.noise_seconds=3.0",
    "world.episodes_per_intention=1", "world.calibration_episodes_per_intention=1",
    "world.gaze.recordings_per_intention=1", "world.objects.placements_per_intention=1",
    "world.gesture.demos_per_intention=1", "world.gesture.ik_iterations=60",
]
ONE_SECOND = 16_000


@pytest.fixture(scope="module", params=CONFIGS)
def generated(request):
    config = load_config(request.param, SHRINK)
    dataset = world.generate(config, progress=False)
    noise = {split: world.evaluation_noise(config, split)
             for split in ("calibration", "test")}
    return request.param, config, dataset, noise


def _variants(voices: dict[str, str], speakers) -> set[str]:
    return {world_speech.voice_variant(voices[str(s)]) for s in speakers}


def test_keyword_calibration_and_test_voices_are_pairwise_disjoint(generated):
    name, config, dataset, _ = generated
    voices = dataset.provenance["voices"]
    keyword_speakers = sorted(set(dataset.keywords.speakers.tolist()))
    assert len(keyword_speakers) == (config.world.speech.female_speakers
                                     + config.world.speech.male_speakers), name
    # The spotter's own split: train, dev and test keyword speakers.
    split = speech.split_by_speaker(keyword_speakers, config.speech.split)
    groups = {f"keywords/{part}": _variants(voices, np.asarray(keyword_speakers)[split == i])
              for i, part in enumerate(("train", "dev", "test"))}
    groups["calibration"] = _variants(voices, dataset.calibration.speech.speakers)
    groups["test"] = _variants(voices, dataset.episodes.speech.speakers)
    # Every speaker the config defines, not only those the few episodes happened to draw.
    groups["calibration (all)"] = _variants(
        voices, [s for s in voices if s.startswith(("cf", "cm"))])
    groups["test (all)"] = _variants(voices, [s for s in voices if s.startswith(("sf", "sm"))])
    assert all(groups.values()), (name, groups)
    for (a, va), (b, vb) in itertools.combinations(groups.items(), 2):
        if a.split(" ")[0] == b.split(" ")[0]:
            continue  # a split and its configured speakers
        assert not va & vb, (name, a, b, va & vb)
    # Each keyword speaker has a variant of its own.
    assert len(_variants(voices, keyword_speakers)) == len(keyword_speakers), name
    # Babble talkers are no speaker.
    babble = {world_speech.voice_variant(v)
              for v in dataset.provenance["world"]["speech"]["babble_voices"]}
    assert not babble & _variants(voices, voices), name
    # Speaker ids name their split.
    assert all(s.startswith(("cf", "cm")) for s in dataset.calibration.speech.speakers)
    assert all(s.startswith(("sf", "sm")) for s in dataset.episodes.speech.speakers)


def _contains(haystack: np.ndarray, needle: np.ndarray) -> bool:
    """Whether ``needle`` occurs as a contiguous run of samples inside ``haystack``."""
    if len(needle) > len(haystack):
        return False
    head = np.lib.stride_tricks.sliding_window_view(haystack, 8)[: len(haystack) - len(needle) + 1]
    for start in np.flatnonzero(np.all(head == needle[:8], axis=1)):
        if np.array_equal(haystack[start:start + len(needle)], needle):
            return True
    return False


def test_evaluation_noise_shares_no_recording_with_training_or_the_other_split(generated):
    name, config, dataset, noise = generated
    training = dataset.keywords.noise
    s = config.world.speech
    shape = (len(s.noise_kinds) * s.noise_per_kind, int(s.noise_seconds * ONE_SECOND))
    sets = {"training": training, **noise}
    for label, recordings in sets.items():
        assert recordings.dtype == np.int16 and recordings.shape == shape, (name, label)
        assert np.all(np.abs(recordings).max(axis=1) > 0), (name, label)
    for (a, ra), (b, rb) in itertools.combinations(sets.items(), 2):
        for x, y in itertools.product(ra, rb):
            assert not np.array_equal(x, y), (name, a, b)
            # No recording's first second is a stretch of another (a cut-out segment).
            assert not _contains(y, x[:ONE_SECOND]), (name, a, b)
            assert not _contains(x, y[:ONE_SECOND]), (name, a, b)
    # Deterministic given the seed, different with another.
    np.testing.assert_array_equal(world.evaluation_noise(config, "test"), noise["test"])
    other = world.evaluation_noise(config, "test", config.seed + 1)
    assert not np.array_equal(other, noise["test"]), name


def test_calibration_and_test_episodes_draw_from_independent_streams(generated):
    name, _, dataset, _ = generated
    cal, test = dataset.calibration, dataset.episodes
    np.testing.assert_array_equal(cal.labels, test.labels)  # same sizes, so compare
    assert not np.array_equal(np.concatenate(cal.gesture.human),
                              np.concatenate(test.gesture.human)), name
    assert not np.array_equal(cal.gaze.directions, test.gaze.directions, equal_nan=True), name
    assert not np.array_equal(cal.objects.positions, test.objects.positions), name
    assert not any(np.array_equal(a, b) for a, b in zip(cal.speech.audio, test.speech.audio,
                                                        strict=True)), name


def test_evaluation_noise_streams_are_named_and_new():
    assert {"world_calibration_noise", "world_test_noise"} <= set(seeds.STREAMS)
    assert len(set(seeds.STREAMS.values())) == len(seeds.STREAMS)
    with pytest.raises(ValueError, match="split"):
        world.evaluation_noise(load_config("smoke"), "train")
