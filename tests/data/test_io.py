"""The dataset format: round trip, atomic writes, and one clear error per kind of bad input."""

import dataclasses
import json
import wave

import numpy as np
import pytest

from jaxintent import data
from jaxintent.config import load_config
from jaxintent.scenario import Scenario


@pytest.fixture(scope="module")
def scenario():
    return Scenario.from_dict(load_config("smoke").scenario)


def small_dataset(scenario, seed=0):
    """A hand-made dataset of every part with random contents (the format, not the world)."""
    rng = np.random.default_rng(seed)
    k, o = scenario.num_intentions, len(scenario.objects)

    def labels(n):
        return rng.integers(0, k, n).astype(np.int32)

    def reaches(n, robot):
        return data.Reaches(
            human=tuple(rng.normal(size=(rng.integers(20, 40), 3)) for _ in range(n)),
            robot=tuple(rng.normal(size=(30, 7)) for _ in range(n)) if robot else None,
            labels=labels(n))

    def gaze(n, lab=None):
        d = rng.normal(size=(n, 50, 3))
        d /= np.linalg.norm(d, axis=-1, keepdims=True)
        d[:, 5:8] = np.nan  # a blink
        return data.GazeRecordings(directions=d, eye=rng.normal(size=(n, 50, 3)),
                                   labels=labels(n) if lab is None else lab)

    def objects(n, lab=None):
        return data.ObjectPlacements(positions=rng.normal(size=(n, o, 3)),
                                     present=rng.random((n, o)) < 0.9,
                                     labels=labels(n) if lab is None else lab)

    def episodes(n):
        lab = labels(n)
        r = reaches(n, robot=False)
        return data.Episodes(
            labels=lab,
            speech=data.Sentences(
                audio=tuple(rng.integers(-3000, 3000, rng.integers(8000, 30000)).astype(np.int16)
                            for _ in range(n)),
                texts=np.asarray([f"give me the {i}" for i in range(n)]),
                speakers=np.asarray(["f9"] * n)),
            gesture=dataclasses.replace(r, labels=lab), gaze=gaze(n, lab), objects=objects(n, lab))

    words = np.asarray(["tomato", "roll", "please"] * 2)
    return data.Dataset(
        scenario=scenario,
        keywords=data.KeywordClips(
            audio=rng.integers(-2000, 2000, (6, 16000)).astype(np.int16), words=words,
            speakers=np.asarray(["f1"] * 3 + ["m1"] * 3),
            noise=rng.integers(-500, 500, (2, 32000)).astype(np.int16),
            noise_kinds=np.asarray(["white", "pink"])),
        gesture=reaches(5, robot=True), gaze=gaze(4), objects=objects(7),
        episodes=episodes(3), calibration=episodes(2), provenance={"note": "unit test"})


def assert_same(a, b):
    """Structural equality of two datasets (arrays exactly, NaN = NaN)."""
    if dataclasses.is_dataclass(a):
        assert type(a) is type(b)
        for f in dataclasses.fields(a):
            assert_same(getattr(a, f.name), getattr(b, f.name))
    elif isinstance(a, tuple) and a and isinstance(a[0], np.ndarray):
        assert len(a) == len(b)
        for x, y in zip(a, b, strict=True):
            np.testing.assert_array_equal(x, y)
    elif isinstance(a, np.ndarray):
        np.testing.assert_array_equal(a, b)
    else:
        assert a == b


def test_round_trip(tmp_path, scenario):
    d = small_dataset(scenario)
    data.save(d, tmp_path / "ds")
    assert_same(data.load(tmp_path / "ds"), d)
    manifest = json.loads((tmp_path / "ds" / "manifest.json").read_text())
    assert manifest["format_version"] == data.FORMAT_VERSION
    assert manifest["intentions"] == list(scenario.intention_names)
    assert manifest["provenance"] == {"note": "unit test"}
    assert "test: 3 multimodal episodes" in data.summary(d)


def test_round_trip_keeps_the_episode_clock(tmp_path, scenario):
    d = small_dataset(scenario)
    clock = data.Clock(speech=np.array([0.5, 1.0, 0.0]), gesture=np.array([5.0, 5.5, 4.0]),
                       gaze=np.zeros(3))
    d = dataclasses.replace(d, episodes=dataclasses.replace(d.episodes, clock=clock))
    data.save(d, tmp_path / "ds")
    loaded = data.load(tmp_path / "ds")
    assert_same(loaded, d)
    assert loaded.calibration.clock is None           # none stored: the synchronous timeline
    # A clock key missing, or a start that is not a time: named, file and key.
    arrays = dict(np.load(tmp_path / "ds" / "test" / "episodes.npz"))
    for change, match in ((lambda a: a.pop("clock_gaze"), "has .*'clock_speech'.* but not "
                           r"\['clock_gaze'\]"),
                          (lambda a: a["clock_speech"].__setitem__(1, np.nan),
                           "episodes.npz: key 'clock_speech': NaN at 1; ")):
        bad = dict(arrays)
        bad = {k: np.array(v) for k, v in bad.items()}
        change(bad)
        np.savez(tmp_path / "ds" / "test" / "episodes.npz", **bad)
        with pytest.raises(ValueError, match=match):
            data.load(tmp_path / "ds")
    with pytest.raises(ValueError, match=r"dataset: episodes.clock.gaze: expected \[3\]"):
        data.save(dataclasses.replace(d, episodes=dataclasses.replace(
            d.episodes, clock=dataclasses.replace(clock, gaze=np.zeros(2)))), tmp_path / "x")


def test_a_version_1_dataset_loads_on_the_synchronous_timeline(tmp_path, scenario):
    d = small_dataset(scenario)
    data.save(d, tmp_path / "ds")
    manifest = json.loads((tmp_path / "ds" / "manifest.json").read_text())
    manifest["format_version"] = 1
    (tmp_path / "ds" / "manifest.json").write_text(json.dumps(manifest))
    loaded = data.load(tmp_path / "ds")
    assert loaded.episodes.clock is None
    from jaxintent.data import clock
    sync = clock.of(loaded.episodes)
    # Every stream's last sample at one instant: the end of the reach.
    ends = clock.last_samples(loaded.episodes, sync)
    np.testing.assert_allclose(ends["speech"], ends["gesture"], atol=1e-12)
    np.testing.assert_allclose(ends["gaze"], ends["gesture"], atol=1e-12)
    assert np.all(np.min(np.stack([sync.speech, sync.gesture, sync.gaze]), axis=0) == 0)


def test_round_trip_keeps_which_clips_were_cut_from_sentences(tmp_path, scenario):
    d = small_dataset(scenario)
    within = np.array([False, True, True, False, False, True])
    d = dataclasses.replace(d, keywords=dataclasses.replace(
        d.keywords, words=np.asarray(["tomato", "roll", "give me the"] * 2),
        in_sentence=within))
    data.save(d, tmp_path / "ds")
    loaded = data.load(tmp_path / "ds")
    assert_same(loaded, d)
    np.testing.assert_array_equal(loaded.keywords.isolated(), ~within)
    bad = dataclasses.replace(d, keywords=dataclasses.replace(d.keywords,
                                                              in_sentence=within[:-1]))
    with pytest.raises(ValueError, match="in_sentence"):
        data.save(bad, tmp_path / "bad")


def test_same_dataset_same_bytes(tmp_path, scenario):
    for name in ("a", "b"):
        data.save(small_dataset(scenario), tmp_path / name)
    files = sorted(p.relative_to(tmp_path / "a") for p in (tmp_path / "a").rglob("*")
                   if p.is_file())
    assert len(files) == 6 + 2 + 3 + 2 + 5 + 1  # clips, noise, sentences, npz, manifest
    for rel in files:
        assert (tmp_path / "a" / rel).read_bytes() == (tmp_path / "b" / rel).read_bytes(), rel


def test_save_refuses_to_clobber_and_overwrites_atomically(tmp_path, scenario):
    d = small_dataset(scenario)
    data.save(d, tmp_path / "ds")
    with pytest.raises(ValueError, match="already exists"):
        data.save(d, tmp_path / "ds")
    data.save(small_dataset(scenario, seed=1), tmp_path / "ds", overwrite=True)
    assert_same(data.load(tmp_path / "ds"), small_dataset(scenario, seed=1))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ds"]  # no temporaries left


def test_failed_save_leaves_nothing(tmp_path, scenario):
    d = small_dataset(scenario)
    bad = dataclasses.replace(d, objects=dataclasses.replace(
        d.objects, positions=np.full_like(d.objects.positions, np.nan)))
    with pytest.raises(ValueError, match=r"^dataset: objects.positions: NaN at \(0, 0, 0\)"):
        data.save(bad, tmp_path / "ds")
    assert list(tmp_path.iterdir()) == []

    def fail(msg):
        if msg == "gaze":
            raise RuntimeError("disk full")

    with pytest.raises(RuntimeError):
        data.save(d, tmp_path / "ds", progress=fail)
    assert list(tmp_path.iterdir()) == []


# --- bad input on disk -------------------------------------------------------------------

@pytest.fixture()
def saved(tmp_path, scenario):
    return data.save(small_dataset(scenario), tmp_path / "ds")


def first_clip(root):
    manifest = json.loads((root / "manifest.json").read_text())
    return root / manifest["parts"]["keywords"]["clips"][0]["file"]


def write_raw_wav(path, samples, *, rate=16000, channels=1, width=2):
    with wave.open(str(path), "wb") as w:
        w.setnchannels(channels)
        w.setsampwidth(width)
        w.setframerate(rate)
        w.writeframes(np.asarray(samples).tobytes())


@pytest.mark.parametrize("kwargs, samples, match", [
    ({"rate": 8000}, np.zeros(16000, np.int16), "sample rate of 16000 Hz, got 8000"),
    ({"channels": 2}, np.zeros(32000, np.int16), "mono audio, got 2 channels"),
    ({"width": 1}, np.zeros(16000, np.uint8), "16-bit PCM samples, got 8-bit"),
    ({}, np.zeros(0, np.int16), "holds no samples"),
    ({}, np.zeros(8000, np.int16), "exactly 1 s"),
])
def test_bad_wav(saved, kwargs, samples, match):
    clip = first_clip(saved)
    write_raw_wav(clip, samples, **kwargs)
    with pytest.raises(ValueError, match=match) as e:
        data.load(saved)
    assert str(clip) in str(e.value)


def test_truncated_wav(saved):
    clip = first_clip(saved)
    clip.write_bytes(clip.read_bytes()[:-1000])
    with pytest.raises(ValueError, match="truncated WAV") as e:
        data.load(saved)
    assert str(clip) in str(e.value)


@pytest.mark.parametrize("keep, reason", [
    (0, "the file is empty"), (30, "the file ends inside its header, after 30 bytes")])
def test_a_wav_cut_inside_its_header_says_so(tmp_path, keep, reason):
    path = tmp_path / "clip.wav"
    data.write_wav(path, np.zeros(16000, np.int16))
    path.write_bytes(path.read_bytes()[:keep])
    with pytest.raises(ValueError) as e:
        data.read_wav(path)
    assert str(e.value) == f"{path}: not a readable PCM WAV file ({reason})"


def edit_npz(path, **changes):
    with np.load(path) as z:
        arrays = {k: z[k] for k in z.files}
    arrays.update(changes)
    for k in [k for k, v in changes.items() if v is None]:
        del arrays[k]
    np.savez(path, **arrays)


def test_nan_in_trajectory(saved):
    with np.load(saved / "gesture.npz") as z:
        human = z["human"].copy()
    human[3, 1] = np.nan
    edit_npz(saved / "gesture.npz", human=human)
    with pytest.raises(ValueError, match=rf"^{saved / 'gesture.npz'}: key 'human': NaN at "
                       r"\(3, 1\) \(trajectory 0, sample 3\)"):
        data.load(saved)


def test_nan_in_object_positions(saved):
    with np.load(saved / "objects.npz") as z:
        pos = z["positions"].copy()
    pos[3, 1, 0] = np.nan
    edit_npz(saved / "objects.npz", positions=pos)
    with pytest.raises(ValueError, match=rf"^{saved / 'objects.npz'}: key 'positions': NaN at "
                       r"\(3, 1, 0\);"):
        data.load(saved)


def test_wrong_shape(saved):
    with np.load(saved / "gaze.npz") as z:
        eye = z["eye"][:, :, :2]
    edit_npz(saved / "gaze.npz", eye=eye)
    with pytest.raises(ValueError, match=rf"^{saved / 'gaze.npz'}: key 'eye': expected eye "
                                         r"positions as numbers, of the directions' shape"):
        data.load(saved)


def test_unknown_intention_label(saved):
    with np.load(saved / "objects.npz") as z:
        labels = z["labels"].copy().astype("<U16")
    labels[0] = "sandwich"
    edit_npz(saved / "objects.npz", labels=labels)
    with pytest.raises(ValueError, match="objects.npz: key 'labels': unknown intention "
                                         "'sandwich' at 0"):
        data.load(saved)


def test_missing_array(saved):
    edit_npz(saved / "gaze.npz", sample_rate=None)
    with pytest.raises(ValueError, match="gaze.npz: missing key 'sample_rate'"):
        data.load(saved)


@pytest.mark.parametrize("edit, match", [
    (lambda m: m.pop("scenario"), r"missing fields \['scenario'\]"),
    (lambda m: m.update(format_version=99), "format_version 99 is newer"),
    (lambda m: m.update(format="zip"), "'format' must be"),
    (lambda m: m["parts"]["keywords"]["clips"][0].pop("speaker"), "missing field 'speaker'"),
    (lambda m: m["scenario"].pop("habits"), r"scenario.*missing fields \['habits'\]"),
    (lambda m: m["parts"]["keywords"]["clips"][0].update(in_sentence="yes"),
     r"clips\[0\].*in_sentence must be true or false"),
])
def test_bad_manifest(saved, edit, match):
    path = saved / "manifest.json"
    manifest = json.loads(path.read_text())
    edit(manifest)
    path.write_text(json.dumps(manifest))
    with pytest.raises(ValueError, match=match) as e:
        data.load(saved)
    assert "manifest.json" in str(e.value)


def test_a_corrupted_manifest_is_named_whatever_byte_breaks(saved):
    # A flipped byte can break the UTF-8, the JSON, or a value; every error names the file.
    path = saved / "manifest.json"
    good = path.read_bytes()
    rng = np.random.default_rng(0)
    for position in rng.choice(len(good), 40, replace=False):
        bad = bytearray(good)
        bad[position] ^= 0x80 | int(rng.integers(1, 128))
        path.write_bytes(bytes(bad))
        try:
            data.load(saved)
        except ValueError as e:
            assert str(saved) in str(e), (int(position), str(e))


@pytest.mark.parametrize("content, match", [
    (b"", "is empty; expected a dataset manifest"),
    (b'\xef\xbb\xbf{"format": 1', "not valid JSON"),
    (b'{"format": "\xff"}', "not UTF-8 text"),
])
def test_unreadable_manifest(saved, content, match):
    (saved / "manifest.json").write_bytes(content)
    with pytest.raises(ValueError, match=match) as e:
        data.load(saved)
    assert str(e.value).startswith(str(saved / "manifest.json"))


def test_not_a_dataset(tmp_path):
    with pytest.raises(ValueError, match="not a jaxintent dataset"):
        data.load(tmp_path)


def test_episodes_must_cover_every_modality(scenario):
    d = small_dataset(scenario)
    short = dataclasses.replace(d.episodes, speech=dataclasses.replace(
        d.episodes.speech, audio=d.episodes.speech.audio[:2], texts=d.episodes.speech.texts[:2],
        speakers=d.episodes.speech.speakers[:2]))
    with pytest.raises(ValueError, match=r"^dataset: episodes.speech.audio: has 2 episodes, "
                       r"episodes.labels has 3"):
        data.check_dataset(dataclasses.replace(d, episodes=short))
