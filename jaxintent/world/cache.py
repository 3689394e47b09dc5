"""Generated world parts kept on disk, so that one command reuses what another generated.

Every part of :func:`jaxintent.world.generate`'s dataset draws from its own seed stream
and reads a known part of the config, so a part is a function of its *inputs*
(:func:`part_inputs`: the part's name, the seed, the scenario, the ``world`` section
(without the other splits' episode counts), the timeline, and the code,
:func:`jaxintent.fingerprint.code`). The cache stores each part under the digest of its
inputs: ``jaxintent reproduce`` then ``jaxintent stress`` (whose world differs only in
its episode counts) synthesise the training speech once.

Where it lives: ``$JAXINTENT_CACHE`` if set, else ``$XDG_CACHE_HOME/jaxintent`` (by
default ``~/.cache/jaxintent``); ``JAXINTENT_CACHE=off`` turns it off. Its folder can be
moved or deleted at any time (``jaxintent world cache --clear`` empties it). An entry::

    world/<digest>/entry.json    the inputs, and the sha256 of every file below
    world/<digest>/dataset/      the part, as a dataset directory (jaxintent.data format)

An entry is written whole or not at all (a temporary folder, then a rename), checked
against its file digests and the dataset format on every read, and regenerated (with a
warning) when anything is wrong with it; two processes filling one entry at once both
succeed.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import shutil
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any, NamedTuple

from ml_collections import config_dict

from jaxintent import fingerprint
from jaxintent.scenario import Scenario

log = logging.getLogger("jaxintent")

ENV = "JAXINTENT_CACHE"
OFF = ("off", "none", "0", "")
FORMAT = "jaxintent.world.cache/1"
ENTRY = "entry.json"
# The episode counts of the two evaluation splits, which no other part reads.
_COUNTS = {"episodes": "episodes_per_intention",
           "calibration": "calibration_episodes_per_intention"}


def default_dir() -> Path | None:
    """The cache folder of ``$JAXINTENT_CACHE`` (``None`` where it says ``off``), else
    ``$XDG_CACHE_HOME/jaxintent`` or ``~/.cache/jaxintent``."""
    value = os.environ.get(ENV)
    if value is not None:
        return None if value.strip().lower() in OFF else Path(value).expanduser()
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base).expanduser() / "jaxintent"


def default_cache() -> WorldCache | None:
    """The cache of :func:`default_dir` (``None`` where it is turned off): the one the
    command line uses."""
    root = default_dir()
    return None if root is None else WorldCache(root)


def part_inputs(config: config_dict.ConfigDict, part: str, *, seed: int,
                timeline: str) -> dict[str, Any]:
    """Everything the world part ``part`` of ``generate(config, seed=seed,
    timeline=timeline)`` is computed from (JSON-ready)."""
    world = config.world.to_dict()
    world["timeline"] = timeline
    for other, count in _COUNTS.items():
        if other != part:
            world.pop(count, None)
    return {"part": part, "seed": int(seed), "scenario": config.scenario.to_dict(),
            "world": world, "code": fingerprint.code()}


class Stats(NamedTuple):
    """What a cache folder holds."""

    path: Path
    entries: int
    bytes: int
    parts: dict[str, int]  # part name -> entries


class WorldCache:
    """A cache folder of world parts (see the module docstring).

    Args:
      root: the cache folder (created when the first entry is written).
    """

    def __init__(self, root: str | Path):
        self.root = Path(root)

    def __repr__(self) -> str:
        return f"WorldCache({str(self.root)!r})"

    @property
    def folder(self) -> Path:
        return self.root / "world"

    def part(self, inputs: dict[str, Any], scenario: Scenario, make: Callable[[], Any]
             ) -> tuple[Any, bool]:
        """The part of ``inputs`` from the cache, or made by ``make()`` and stored.

        Returns:
          ``(part, hit)``: ``hit`` is True where the part came from the cache.
        """
        entry = self.folder / fingerprint.digest(inputs)
        if entry.exists():
            try:
                return _read(entry, inputs), True
            except (ValueError, OSError, KeyError, TypeError) as e:
                log.warning("world cache: %s (%s) is damaged (%s); regenerating it", entry,
                            inputs["part"], e)
                shutil.rmtree(entry, ignore_errors=True)
        value = make()
        try:
            _write(entry, inputs, scenario, value)
        except OSError as e:  # a full or read-only disk costs the reuse, not the run
            log.warning("world cache: could not write %s (%s)", entry, e)
        return value, False

    def stats(self) -> Stats:
        """How many entries of which parts, and their size on disk."""
        entries, size = 0, 0
        parts: dict[str, int] = {}
        for entry in sorted(self.folder.glob("*/" + ENTRY)) if self.folder.is_dir() else ():
            entries += 1
            size += sum(f.stat().st_size for f in entry.parent.rglob("*") if f.is_file())
            try:
                part = json.loads(entry.read_text())["inputs"]["part"]
            except (ValueError, KeyError, TypeError):
                part = "(damaged)"
            parts[part] = parts.get(part, 0) + 1
        return Stats(self.root, entries, size, parts)

    def clear(self) -> int:
        """Deletes every entry; returns how many there were."""
        count = self.stats().entries
        shutil.rmtree(self.folder, ignore_errors=True)
        return count


def _read(entry: Path, inputs: dict[str, Any]) -> Any:
    from jaxintent import data

    record = json.loads((entry / ENTRY).read_text())
    if record.get("format") != FORMAT:
        raise ValueError(f"format {record.get('format')!r}, expected {FORMAT!r}")
    if fingerprint.canonical(record["inputs"]) != fingerprint.canonical(inputs):
        raise ValueError("its inputs are not this part's")
    files = _files(entry / "dataset")
    if set(files) != set(record["files"]):
        odd = sorted(set(files) ^ set(record["files"]))
        raise ValueError(f"its files are not the ones written ({', '.join(odd[:3])})")
    for name, path in files.items():
        if _sha256(path) != record["files"][name]:
            raise ValueError(f"{name} has changed since it was written")
    value = getattr(data.load(entry / "dataset"), inputs["part"])
    if value is None:
        raise ValueError(f"its dataset holds no {inputs['part']}")
    return value


def _write(entry: Path, inputs: dict[str, Any], scenario: Scenario, value: Any) -> None:
    from jaxintent import data
    from jaxintent.data.types import Dataset

    entry.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{entry.name}.tmp-", dir=entry.parent))
    try:
        data.save(Dataset(scenario=scenario, **{inputs["part"]: value}), tmp / "dataset")
        files = {name: _sha256(path) for name, path in _files(tmp / "dataset").items()}
        (tmp / ENTRY).write_text(json.dumps({"format": FORMAT, "inputs": inputs,
                                             "files": files}, indent=1) + "\n")
        try:
            tmp.rename(entry)
        except OSError:
            if not (entry / ENTRY).is_file():  # not a concurrent writer's finished entry
                raise
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _files(root: Path) -> dict[str, Path]:
    return {p.relative_to(root).as_posix(): p for p in sorted(root.rglob("*")) if p.is_file()}


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with path.open("rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()
