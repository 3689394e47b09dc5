"""Training, calibration and test data share no voice, noise recording or seed stream.

Checked on data generated from every shipped config, shrunken only in sizes that no voice
depends on (repetitions, styles, training sentences, recordings per intention, noise
length), never in a voice list or the speaker counts. The calibration and test speakers
are a random, gender-stratified split of one held-out pool, redrawn per seed and per
stress replicate.
"""

import itertools

import numpy as np
import pytest

from jaxintent import seeds, speech, world
from jaxintent.config import load_config
from jaxintent.world import speech as world_speech

CONFIGS = ("default", "paper", "smoke", "stress")
# A keyword speaker's styles keep its voice variant, and sentence windows come from the
# same speakers: neither changes who speaks.
SHRINK = [
    "world.speech.repetitions=1", "world.speech.styles_per_speaker=1",
    "world.speech.training_sentences=0", "world.speech.noise_per_kind=1",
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
    # Every speaker of each side, not only those the few episodes happened to draw.
    partition = dataset.provenance["voice_partition"]
    assert partition == {side: list(speakers) for side, speakers
                         in world.voice_partition(config)._asdict().items()}, name
    groups["calibration (all)"] = _variants(voices, partition["calibration"])
    groups["test (all)"] = _variants(voices, partition["test"])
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
    # Sentences come from their side of the partition, which the provenance names in full.
    assert set(dataset.calibration.speech.speakers) <= set(partition["calibration"]), name
    assert set(dataset.episodes.speech.speakers) <= set(partition["test"]), name
    pool = [s for s in voices if s.startswith(("hf", "hm"))]
    assert sorted(partition["calibration"] + partition["test"]) == sorted(pool), name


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


def _pool(config) -> dict[str, str]:
    return {s: v for s, v in world_speech.speaker_voices(config.world.speech).items()
            if s.startswith(("hf", "hm"))}


@pytest.mark.parametrize("name", CONFIGS)
def test_each_side_holds_at_least_eight_held_out_speakers_of_both_genders(name):
    config = load_config(name)
    s = config.world.speech
    for seed in range(3):
        partition = world.voice_partition(config, seed)
        for side in partition:
            assert len(side) >= 8, (name, seed, side)
            assert any(x.startswith("hf") for x in side), (name, seed, side)
            assert any(x.startswith("hm") for x in side), (name, seed, side)
        assert not set(partition.calibration) & set(partition.test)
        assert sorted(partition.calibration + partition.test) == sorted(_pool(config))
        assert all(list(side) == sorted(side) for side in partition)
    assert len(s.held_out_female_voices) >= 4 and len(s.held_out_male_voices) >= 16


@pytest.mark.parametrize("name", CONFIGS)
def test_the_partition_is_redrawn_per_seed_and_stays_apart_from_keyword_and_babble(name):
    config = load_config(name)
    s = config.world.speech
    pool = _pool(config)
    keyword = {world_speech.voice_variant(v)
               for v in world_speech.speaker_voices(s, "keywords").values()}
    babble = {world_speech.voice_variant(v) for v in s.babble_voices}
    partitions = [world.voice_partition(config, seed) for seed in range(4)]
    assert len({p.calibration for p in partitions}) >= 2, name
    for p in partitions:
        for side in p:
            variants = {world_speech.voice_variant(pool[x]) for x in side}
            assert not variants & keyword and not variants & babble, (name, side)
    # The same seed, the same partition; config.seed is the default seed.
    assert world.voice_partition(config, 2) == partitions[2]
    assert world.voice_partition(config) == world.voice_partition(config, config.seed)


def test_partition_voices_is_stratified_by_gender():
    s = world_speech.default_config()
    for seed in range(20):
        rng = np.random.default_rng(seed)
        p = world_speech.partition_voices(s, rng)
        for prefix, field in (("hf", "held_out_female_voices"),
                              ("hm", "held_out_male_voices")):
            n = len(s[field])
            calibration = sum(x.startswith(prefix) for x in p.calibration)
            test = sum(x.startswith(prefix) for x in p.test)
            assert (calibration, test) == (n // 2, n - n // 2), (seed, prefix)
    # An odd pool gives the test side the extra speaker.
    s.held_out_female_voices = s.held_out_female_voices[:3]
    p = world_speech.partition_voices(s, np.random.default_rng(0))
    assert sum(x.startswith("hf") for x in p.calibration) == 1
    assert sum(x.startswith("hf") for x in p.test) == 2
    # Every speaker lands on each side under some draw (a random split, not a fixed one).
    sides = [world_speech.partition_voices(world_speech.default_config(),
                                           np.random.default_rng(seed)) for seed in range(40)]
    for speaker in _pool(load_config("default")):
        assert any(speaker in p.calibration for p in sides), speaker
        assert any(speaker in p.test for p in sides), speaker


def test_stress_replicates_redraw_the_partition():
    config = load_config("stress")
    by_replicate = [world.voice_partition(config, replicate=r) for r in range(5)]
    assert len(set(by_replicate)) >= 2
    assert world.voice_partition(config, replicate=3) == by_replicate[3]
    # A stream of its own: replicate 0 is not the dataset's partition by construction.
    assert "stress_voice_partition" in seeds.STREAMS
    rng = seeds.rng(config.seed, "stress_voice_partition", 1)
    assert world_speech.partition_voices(config.world.speech, rng) == by_replicate[1]


def test_speaker_voices_of_a_held_out_side_need_a_partition():
    s = world_speech.default_config()
    partition = world_speech.partition_voices(s, np.random.default_rng(0))
    test = world_speech.speaker_voices(s, "test", partition)
    assert list(test) == list(partition.test)
    assert test == {x: world_speech.speaker_voices(s)[x] for x in partition.test}
    for split in ("calibration", "test"):
        with pytest.raises(ValueError, match="partition"):
            world_speech.speaker_voices(s, split)
    with pytest.raises(ValueError, match="split must be 'keywords'"):
        world_speech.speaker_voices(s, "train", partition)
    with pytest.raises(ValueError, match="not speakers"):
        world_speech.speaker_voices(s, "test", world_speech.VoicePartition(("hf00",),
                                                                           ("hm99",)))
    # The voices of every speaker (and of the keyword speakers) need no partition.
    assert set(world_speech.speaker_voices(s)) >= set(partition.calibration)
    assert all(x.startswith(("f", "m")) for x in world_speech.speaker_voices(s, "keywords"))
