"""Parallel speech synthesis: the same bytes for any number of workers, and clean workers.

Serial generation (``workers=1``, nothing started) is the reference; the serial bytes
themselves are pinned by the reproducibility tests (``test_generate.py``) and by the
committed results computed from these worlds.
"""

import dataclasses
import subprocess
import sys

import numpy as np
import pytest

from jaxintent.config import load_config
from jaxintent.configs import kitchen
from jaxintent.scenario import Scenario
from jaxintent.world import _espeak, _pool, generate_episodes, voice_partition
from jaxintent.world import speech as world_speech

WORKERS = (2, 3)


@pytest.fixture(scope="module", autouse=True)
def _close_workers():
    yield
    _pool.shutdown()


@pytest.fixture(scope="module")
def scenario():
    return Scenario.from_dict(kitchen.get_scenario().to_dict())


@pytest.fixture(scope="module")
def config():
    c = world_speech.default_config()
    c.female_speakers = c.male_speakers = 1
    c.repetitions = 1
    c.styles_per_speaker = 2
    c.training_sentences = 4
    c.noise_per_kind = 1
    c.noise_seconds = 2.0  # babble too: talkers speak until their stream is full
    return c


def _fields(value, name=""):
    """Every array of a dataset part, by its path (tuples of arrays item by item)."""
    if dataclasses.is_dataclass(value):
        for f in dataclasses.fields(value):
            yield from _fields(getattr(value, f.name), f"{name}.{f.name}")
    elif isinstance(value, tuple) and not hasattr(value, "_fields"):
        for i, item in enumerate(value):
            yield from _fields(item, f"{name}[{i}]")
    elif hasattr(value, "_fields"):  # a NamedTuple
        for field in value._fields:
            yield from _fields(getattr(value, field), f"{name}.{field}")
    elif value is not None:
        yield name, value


def _assert_same(actual, expected):
    a, b = dict(_fields(actual)), dict(_fields(expected))
    assert a.keys() == b.keys()
    for name in b:
        if isinstance(b[name], np.ndarray):
            assert a[name].dtype == b[name].dtype, name
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)


def _keywords(scenario, config, workers):
    rng = np.random.default_rng(0)
    clips = world_speech.synthesize_keywords(scenario, config, rng, workers=workers)
    return clips, rng.bit_generator.state


@pytest.fixture(scope="module")
def serial_keywords(scenario, config):
    return _keywords(scenario, config, 1)


@pytest.mark.parametrize("workers", WORKERS)
def test_keyword_clips_are_the_serial_bytes(scenario, config, serial_keywords, workers):
    clips, state = _keywords(scenario, config, workers)
    _assert_same(clips, serial_keywords[0])
    # Utterances spoken ahead and not needed were undrawn: rng ends where serial leaves it.
    assert state == serial_keywords[1]


@pytest.fixture(scope="module")
def smoke():
    config = load_config("smoke")
    return (config, Scenario.from_dict(config.scenario), voice_partition(config),
            np.arange(9, dtype=np.int32))


def _episodes(smoke, workers, timeline):
    config, scenario, partition, labels = smoke
    return generate_episodes(scenario, config.world, labels, np.random.SeedSequence(5),
                             partition=partition, timeline=timeline, workers=workers)


def test_episodes_are_the_serial_bytes(smoke):
    """On the human timeline (the synchronous one speaks the same sentences: the timeline
    moves recordings on the clock, it says nothing to the synthesiser), with more workers
    than cores."""
    _assert_same(_episodes(smoke, 3, "human"), _episodes(smoke, 1, "human"))


def test_one_worker_starts_no_process(scenario, config, monkeypatch):
    def refuse(*args, **kwargs):
        raise AssertionError("workers=1 started a process")

    monkeypatch.setattr(subprocess, "Popen", refuse)
    assert _pool.get(1) is _pool.INLINE
    world_speech.synthesize_noise(scenario, config, np.random.default_rng(1), workers=1)


def test_workers_default_to_the_environment_then_the_cpus(monkeypatch):
    monkeypatch.setenv(_pool.ENV_WORKERS, "3")
    assert _pool.resolve(None) == 3
    assert _pool.resolve(2) == 2
    monkeypatch.delenv(_pool.ENV_WORKERS)
    assert _pool.resolve(None) >= 1
    for bad in ("0", "two"):
        monkeypatch.setenv(_pool.ENV_WORKERS, bad)
        with pytest.raises(ValueError):
            _pool.resolve(None)


def test_a_worker_error_reaches_the_caller_and_the_pool_goes_on():
    synth = _pool.get(2)
    bad = _espeak.Utterance(text="tomato", voice="xx-none", pitch=50, pitch_range=50,
                            rate=175, seed=1, level_dbfs=-20.0, studio=True)
    with pytest.raises(ValueError, match="no voice"):
        synth.submit(bad).result()
    good = bad._replace(voice="en-us+f1")
    speech, _ = synth.submit(good).result()
    np.testing.assert_array_equal(speech, _espeak.utter(good)[0])


def test_workers_load_no_jaxintent_and_no_jax():
    code = ("import runpy, sys; runpy.run_path(sys.argv[1]); "
            "print(sorted(m for m in sys.modules if m.split('.')[0] in ('jax', 'jaxintent')))")
    out = subprocess.run([sys.executable, "-c", code, _espeak.__file__], check=True,
                         capture_output=True, text=True)
    assert out.stdout.strip() == "[]"


def test_a_whole_dataset_made_part_beside_part_is_the_serial_bytes():
    """``generate`` makes its parts side by side where the workers speak in parallel."""
    from jaxintent import world
    from tests.helpers import SMALLEST

    config = load_config("smoke", [o for o in SMALLEST if o.startswith("world.")]
                         + ["world.speech.training_sentences=1"])
    serial = world.generate(config, progress=False, workers=1)
    parallel = world.generate(config, progress=False, workers=2)
    for part in world.PARTS[:-1]:  # the dataset's parts ("voices" is the partition's stream)
        _assert_same(getattr(parallel, part), getattr(serial, part))
    assert parallel.provenance == serial.provenance
