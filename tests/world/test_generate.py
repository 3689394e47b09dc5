"""``jaxintent world generate``: the test set's shape and byte-for-byte determinism."""

import hashlib

import numpy as np
import pytest

from jaxintent import cli, data

pytestmark = pytest.mark.slow

# The smoke world's training sets with the paper's test set of 10 episodes per intention.
ARGS = ["world", "generate", "--config", "smoke", "--set", "world.episodes_per_intention=10",
        "--quiet"]


def _digests(root):
    return {str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def datasets(tmp_path_factory):
    """Seed 0 twice, the first without the world cache and the second through it (the
    session's cache: its parts are generated there or by an earlier test of the same
    inputs), and seed 1: the determinism tests compare fresh generation with fresh or
    cached generation, byte for byte."""
    root = tmp_path_factory.mktemp("world")
    for name, seed, cache in (("a", 0, "off"), ("b", 0, None), ("c", 1, None)):
        with pytest.MonkeyPatch.context() as patch:
            if cache is not None:
                patch.setenv("JAXINTENT_CACHE", cache)
            assert cli.main([*ARGS, "--seed", str(seed), "--out", str(root / name)]) == 0
    return root


def test_the_test_set_has_90_episodes_with_all_four_modalities(datasets):
    dataset = data.load(datasets / "a")
    episodes = dataset.episodes
    assert len(episodes.labels) == 90
    np.testing.assert_array_equal(np.bincount(episodes.labels, minlength=9), np.full(9, 10))
    assert len(episodes.speech.audio) == 90
    assert all(a.dtype == np.int16 and a.ndim == 1 and a.size > 0
               for a in episodes.speech.audio)
    assert len(episodes.gesture.human) == 90 and episodes.gesture.robot is None
    assert episodes.gaze.directions.shape[0] == 90
    assert episodes.objects.positions.shape[0] == 90
    # Sentences come from voices never used for keyword training, and calibration
    # sentences from other voices than test sentences; the saved provenance names them.
    calibration = set(dataset.calibration.speech.speakers)
    assert not set(episodes.speech.speakers) & set(dataset.keywords.speakers)
    assert not calibration & (set(episodes.speech.speakers) | set(dataset.keywords.speakers))
    voices = dataset.provenance["voices"]
    assert set(dataset.keywords.speakers) | calibration | set(episodes.speech.speakers) \
        <= set(voices)
    assert len(set(voices.values())) == len(voices)


def test_same_seed_gives_identical_files_and_another_seed_different_ones(datasets):
    a, b, c = (_digests(datasets / name) for name in "abc")
    assert a == b
    # How many windows a sentence gives (1-3) depends on its drawn template.
    fixed = {p for p in a if "/sentence-" not in p}
    assert fixed == {p for p in c if "/sentence-" not in p} and len(fixed) < len(a)
    changed = {path for path in a if path not in c or a[path] != c[path]}
    # Every generated array and every sound differs with the seed.
    for path in ("gesture.npz", "gaze.npz", "objects.npz", "test/episodes.npz"):
        assert path in changed, path
    assert any(p.startswith("speech/keywords/") for p in changed)
    assert any(p.startswith("test/sentences/") for p in changed)
