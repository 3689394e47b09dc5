"""The on-disk dataset format: a directory with ``manifest.json``, WAV files and ``.npz`` arrays.

Layout (every path relative to the dataset directory)::

    manifest.json                      format, version, scenario, sample rates, file index,
                                       provenance
    speech/keywords/<speaker>/<word>-<n>.wav   1 s keyword / unknown-word clips
    speech/keywords/<speaker>/sentence-<n>.wav 1 s windows cut from spoken sentences
    speech/noise/<kind>-<n>.wav        background noise (≥ 1 s each)
    gesture.npz                        training reaches (human + robot demonstrations)
    gaze.npz                           training gaze recordings
    objects.npz                        training object placements
    test/episodes.npz, test/sentences/<n>.wav                multimodal test episodes
    calibration/episodes.npz, calibration/sentences/<n>.wav  calibration episodes

WAVs are mono 16-bit PCM at 16 kHz. In ``.npz`` files ragged trajectories are stored
concatenated with a ``*_lengths`` array, and labels as intention names, so a dataset does
not depend on the order of intentions. Every part is optional. ``load`` checks everything
and raises ``ValueError`` naming the file, the key in it (or the manifest's field), the
first offending index and the expected form; ``save`` runs the same checks before writing
and writes atomically (a temporary directory, then a rename), so a failed write never
leaves half a dataset.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from jaxintent.data import _checks, _manifest, _parts
from jaxintent.data._atomic import replaced_folder
from jaxintent.data._manifest import EPISODE_SPLITS, MANIFEST
from jaxintent.data._manifest import FORMAT as FORMAT
from jaxintent.data._manifest import FORMAT_VERSION as FORMAT_VERSION
from jaxintent.data._manifest import REQUIRED_FIELDS as REQUIRED_FIELDS
from jaxintent.data._npz import write_npz
from jaxintent.data.types import Dataset

# FORMAT, FORMAT_VERSION and REQUIRED_FIELDS (and write_npz) stay
# importable from here: they were defined in this module before it was split.

# --- saving ---------------------------------------------------------------------------

def save(dataset: Dataset, path: str | Path, *, overwrite: bool = False,
         progress: Callable[[str], None] | None = None) -> Path:
    """Writes ``dataset`` to the directory ``path`` atomically.

    Args:
      dataset: the dataset; checked first with ``check_dataset``.
      path: destination directory; must not exist unless ``overwrite``.
      overwrite: replace an existing dataset directory.
      progress: called with a short message before each part is written.

    Returns:
      The dataset directory.
    """
    path = Path(path)
    check_dataset(dataset)
    if path.exists() and not overwrite:
        raise ValueError(f"{path}: already exists (pass overwrite=True / --overwrite to "
                         "replace it)")
    with replaced_folder(path) as tmp:
        manifest = _write_parts(dataset, tmp, progress or (lambda _: None))
        (tmp / MANIFEST).write_text(json.dumps(manifest, indent=1) + "\n")
    return path


def _write_parts(d: Dataset, root: Path, progress) -> dict[str, Any]:
    names = np.asarray(d.scenario.intention_names)
    parts: dict[str, Any] = {}
    if d.keywords is not None:
        progress("speech clips")
        parts["keywords"] = _parts.write_keywords(d.keywords, root)
    if d.gesture is not None:
        progress("gesture")
        write_npz(root / "gesture.npz", _parts.reaches_arrays(d.gesture, names, ""))
        parts["gesture"] = {"file": "gesture.npz"}
    if d.gaze is not None:
        progress("gaze")
        write_npz(root / "gaze.npz", _parts.gaze_arrays(d.gaze, names, ""))
        parts["gaze"] = {"file": "gaze.npz"}
    if d.objects is not None:
        progress("objects")
        write_npz(root / "objects.npz", _parts.objects_arrays(d.objects, names, ""))
        parts["objects"] = {"file": "objects.npz"}
    for field, folder in EPISODE_SPLITS.items():
        episodes = getattr(d, field)
        if episodes is not None:
            progress(f"{folder} episodes")
            parts[field] = _parts.write_episodes(episodes, names, root, folder)
    return _manifest.build_manifest(d, parts)


# --- loading --------------------------------------------------------------------------

def load(path: str | Path) -> Dataset:
    """Loads and checks a dataset directory written by ``save`` (or by hand, see README).

    Raises:
      ValueError: naming the file, the key in it (or the manifest's field), the first
        offending index and the expected form, e.g. ``"<path>/objects.npz: key
        'positions': NaN at (3, 1, 0); ..."``.
    """
    root = Path(path)
    manifest, scenario = _manifest.read_manifest(root)
    parts = manifest["parts"]
    loader = _parts.Loader(root, scenario)
    dataset = Dataset(
        scenario=scenario,
        keywords=loader.keywords(parts["keywords"]) if "keywords" in parts else None,
        gesture=loader.reaches(parts["gesture"]) if "gesture" in parts else None,
        gaze=loader.gaze(parts["gaze"]) if "gaze" in parts else None,
        objects=loader.objects(parts["objects"]) if "objects" in parts else None,
        **{field: loader.episodes(parts[field], field) if field in parts else None
           for field in EPISODE_SPLITS},
        provenance=manifest.get("provenance", {}),
    )
    _check(dataset, lambda part: loader.where(parts, part))
    return dataset


# --- checks (shared by save and load) -------------------------------------------------

def check_dataset(d: Dataset, *, where: str = "dataset") -> None:
    """Checks shapes, finiteness, labels and sample rates of every part of ``d``.

    Raises:
      ValueError: ``"<where>: <part>.<field>: <problem>; expected <form>"``, with the first
        offending index, e.g. ``"dataset: objects.positions: NaN at (3, 1, 0); ..."``.
    """
    _check(d, lambda part: _checks.Where.memory(where, part))


def _check(d: Dataset, place: Callable[[str], _checks.Where]) -> None:
    """The checks of ``check_dataset``, each part named by ``place(part)`` (``"gaze"``,
    ``"episodes"``, ``"episodes.gaze"``, ...): in memory, or in the file it was read from."""
    k = d.scenario.num_intentions
    n_objects = len(d.scenario.objects)
    if d.keywords is not None:
        _checks.check_keywords(d.keywords, place("keywords"))
    if d.gesture is not None:
        _checks.check_reaches(d.gesture, k, place("gesture"), robot_required=True)
    if d.gaze is not None:
        _checks.check_gaze(d.gaze, k, place("gaze"))
    if d.objects is not None:
        _checks.check_objects(d.objects, k, n_objects, place("objects"))
    for field in EPISODE_SPLITS:
        e = getattr(d, field)
        if e is None:
            continue
        episode = place(field)
        _checks.check_labels(e.labels, k, episode)
        n = len(e.labels)
        _checks.check_reaches(e.gesture, k, place(f"{field}.gesture"), robot_required=False)
        _checks.check_gaze(e.gaze, k, place(f"{field}.gaze"))
        _checks.check_objects(e.objects, k, n_objects, place(f"{field}.objects"))
        _checks.check_sentences(e.speech, place(f"{field}.speech"))
        for part, key, m in (("speech", "audio", len(e.speech.audio)),
                             ("gesture", "human", len(e.gesture.human)),
                             ("gaze", "directions", len(e.gaze.directions)),
                             ("objects", "positions", len(e.objects.positions))):
            if m != n:
                raise ValueError(f"{place(f'{field}.{part}').of(key)}: has {m} episodes, "
                                 f"{episode.ref('labels')} has {n}; every modality needs "
                                 "one recording per episode")
        for part in ("gesture", "gaze", "objects"):
            if not np.array_equal(getattr(e, part).labels, e.labels):
                raise ValueError(f"{place(f'{field}.{part}').of('labels')}: differ from the "
                                 f"episode labels ({episode.ref('labels')})")
        if e.clock is not None:
            _checks.check_clock(e.clock, n, place(f"{field}.clock"))


def summary(d: Dataset) -> str:
    """A few lines saying what a dataset holds."""
    lines = [f"scenario: {d.scenario.num_intentions} intentions "
             f"({', '.join(d.scenario.intention_names)})"]
    if d.keywords is not None:
        windows = int(np.sum(~d.keywords.isolated()))
        lines.append(f"speech: {len(d.keywords.audio) - windows} keyword clips "
                     + (f"and {windows} sentence windows " if windows else "")
                     + f"from {len(set(d.keywords.speakers.tolist()))} speakers, "
                     f"{len(d.keywords.noise)} noise recordings")
    if d.gesture is not None:
        lines.append(f"gesture: {len(d.gesture.human)} reaches with robot demonstrations")
    if d.gaze is not None:
        lines.append(f"gaze: {len(d.gaze.directions)} recordings of "
                     f"{d.gaze.directions.shape[1]} samples")
    if d.objects is not None:
        lines.append(f"objects: {len(d.objects.positions)} placements")
    for field, folder in EPISODE_SPLITS.items():
        e = getattr(d, field)
        if e is not None:
            timeline = ("synchronous timeline, every stream ending with the reach"
                        if e.clock is None else "start times on the episode clock")
            lines.append(f"{folder}: {len(e.labels)} multimodal episodes ({timeline})")
    return "\n".join(lines)
