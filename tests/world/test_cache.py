"""The world cache: a cached part is the generated part; a damaged entry is regenerated;
an input that changes a part changes its entry and no other part's."""

import dataclasses
import logging

import numpy as np
import pytest

from jaxintent import cli, world
from jaxintent.config import load_config
from jaxintent.world import cache as cache_lib

PARTS = ("gesture", "objects")  # the two cheapest parts of the smoke world


def assert_same(a, b, path="part"):
    """Equal field by field, dtypes included (NaN equal to NaN)."""
    assert type(a) is type(b), path
    if dataclasses.is_dataclass(a):
        for f in dataclasses.fields(a):
            assert_same(getattr(a, f.name), getattr(b, f.name), f"{path}.{f.name}")
    elif isinstance(a, tuple):
        assert len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            assert_same(x, y, f"{path}[{i}]")
    elif isinstance(a, np.ndarray):
        assert a.dtype == b.dtype and a.shape == b.shape, path
        np.testing.assert_array_equal(a, b, err_msg=path)
    else:
        assert a == b, path


@pytest.fixture(scope="module")
def config():
    return load_config("smoke", ["world.gesture.demos_per_intention=2",
                                 "world.objects.placements_per_intention=3"])


@pytest.fixture(scope="module")
def fresh(config):
    return world.generate(config, parts=PARTS, progress=False)


def test_a_cached_part_is_the_generated_part(config, fresh, tmp_path):
    cache = world.WorldCache(tmp_path)
    first = world.generate(config, parts=PARTS, progress=False, cache=cache)
    assert cache.stats().parts == {"gesture": 1, "objects": 1}
    made = []
    again = world.generate(config, parts=PARTS, progress=False,
                           cache=_Counting(cache, made))
    assert made == [False, False]  # both from the cache
    for part in PARTS:
        assert_same(getattr(fresh, part), getattr(first, part), part)
        assert_same(getattr(fresh, part), getattr(again, part), part)


@pytest.mark.parametrize("damage", ["flip a byte", "truncate the index", "delete a file"])
def test_a_damaged_entry_is_regenerated(config, fresh, tmp_path, caplog, damage):
    cache = world.WorldCache(tmp_path)
    world.generate(config, parts=("objects",), progress=False, cache=cache)
    (entry,) = (tmp_path / "world").iterdir()
    npz = entry / "dataset" / "objects.npz"
    if damage == "flip a byte":
        raw = bytearray(npz.read_bytes())
        raw[len(raw) // 2] ^= 0xFF
        npz.write_bytes(bytes(raw))
    elif damage == "truncate the index":
        (entry / "entry.json").write_text((entry / "entry.json").read_text()[:20])
    else:
        npz.unlink()
    made = []
    with caplog.at_level(logging.WARNING, logger="jaxintent"):
        again = world.generate(config, parts=("objects",), progress=False,
                               cache=_Counting(cache, made))
    assert made == [True]
    assert "is damaged" in caplog.text and "regenerating it" in caplog.text
    assert_same(fresh.objects, again.objects, "objects")
    # The regenerated entry is whole again: the next read is a hit.
    made.clear()
    world.generate(config, parts=("objects",), progress=False, cache=_Counting(cache, made))
    assert made == [False]


def test_a_part_depends_only_on_its_own_inputs(config):
    """The stress config's world differs from the main job's only in its episode counts,
    so it shares the main job's training parts; a training part's own section, the seed,
    the scenario, the timeline or the code does change its entry."""
    stress = load_config("stress")
    main = load_config("default")
    key = {}
    for name, c in (("main", main), ("stress", stress), ("smoke", config)):
        key[name] = {part: cache_lib.part_inputs(c, part, seed=c.seed, timeline="human")
                     for part in world.PARTS if part != "voices"}
    for part in ("keywords", "gesture", "gaze", "objects"):
        assert key["main"][part] == key["stress"][part], part
        assert key["main"][part] != key["smoke"][part], part
    assert key["main"]["episodes"] != key["stress"]["episodes"]
    assert key["main"]["calibration"] != key["stress"]["calibration"]
    base = cache_lib.part_inputs(main, "gesture", seed=0, timeline="human")
    assert cache_lib.part_inputs(main, "gesture", seed=1, timeline="human") != base
    assert cache_lib.part_inputs(main, "gesture", seed=0, timeline="synchronous") != base
    assert base["code"]["source"] and base["code"]["jaxintent"]


def test_the_cache_folder_follows_the_environment(monkeypatch, tmp_path, capsys):
    monkeypatch.setenv("JAXINTENT_CACHE", "off")
    assert cache_lib.default_cache() is None
    assert cli.main(["world", "cache"]) == 0
    assert "the world cache is off" in capsys.readouterr().out
    monkeypatch.setenv("JAXINTENT_CACHE", str(tmp_path / "c"))
    assert cache_lib.default_cache().root == tmp_path / "c"
    monkeypatch.delenv("JAXINTENT_CACHE")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert cache_lib.default_dir() == tmp_path / "xdg" / "jaxintent"


def test_the_cache_command_counts_and_clears(config, monkeypatch, tmp_path, capsys):
    world.generate(config, parts=PARTS, progress=False, cache=world.WorldCache(tmp_path))
    monkeypatch.setenv("JAXINTENT_CACHE", str(tmp_path))
    assert cli.main(["world", "cache"]) == 0
    out = capsys.readouterr().out
    assert f"{tmp_path}: 2 cached world part(s)" in out and "1 gesture, 1 objects" in out
    assert cli.main(["world", "cache", "--clear"]) == 0
    assert "cleared 2 part(s)" in capsys.readouterr().out
    assert world.WorldCache(tmp_path).stats().entries == 0


class _Counting(world.WorldCache):
    """A cache that records, per part, whether it had to be made."""

    def __init__(self, cache, made):
        super().__init__(cache.root)
        self.made = made

    def part(self, inputs, scenario, make):
        value, hit = super().part(inputs, scenario, make)
        self.made.append(not hit)
        return value, hit
