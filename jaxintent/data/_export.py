"""``to_folders``: a dataset written in the importer's plain-folder layout.

The inverse of :func:`jaxintent.data.from_folders`: ``from_folders(to_folders(d))`` holds
the same recordings (numbers are written with 17 significant digits, so they read back
exactly). It shows a complete example of the layout, filled by the simulated kitchen,
and lets a dataset be inspected or edited with ordinary tools. Keyword clips cut from
sentences have no folder form (``keywords/`` holds words spoken alone) and are left out.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np

from jaxintent.data import clock as clock_lib
from jaxintent.data._import_episodes import GAZE_COLUMNS, INFO
from jaxintent.data._parts import _safe, _write_wav_file
from jaxintent.data.types import CLOCK_STREAMS, Dataset, Episodes, ObjectPlacements
from jaxintent.scenario import Scenario


def to_folders(dataset: Dataset, root: str | Path, *, overwrite: bool = False
               ) -> dict[str, int]:
    """Writes ``dataset`` under ``root`` in the layout :func:`from_folders` reads.

    Args:
      dataset: any dataset; parts that are ``None`` are not written.
      root: the folder to write (created; it must not exist unless ``overwrite``).
      overwrite: replace an existing ``root``.

    Returns:
      ``{what: count}`` of what was written (``"keyword clips"``, ``"noise recordings"``,
      ``"reaches"``, ``"gaze recordings"``, ``"scenes"``, ``"test episodes"``,
      ``"calibration episodes"``) and ``"clips cut from sentences left out"``.

    Raises:
      ValueError: if ``root`` exists and ``overwrite`` is not set, or is a file.
    """
    root = Path(root)
    if root.exists():
        if not overwrite or not root.is_dir():
            raise ValueError(f"{root}: already exists; choose another folder or pass "
                             "overwrite=True (--overwrite) to replace it")
        shutil.rmtree(root)
    root.mkdir(parents=True)
    names = dataset.scenario.intention_names
    counts: dict[str, int] = {}
    if dataset.keywords is not None:
        k = dataset.keywords
        alone = k.isolated()
        numbered = _numbering()
        for audio, word, speaker in zip(k.audio[alone], k.words[alone], k.speakers[alone],
                                        strict=True):
            speaker = _name(speaker)
            _write_wav_file(root / "keywords" / speaker / f"{numbered((speaker, str(word)))}.wav",
                            audio)
        numbered = _numbering()
        for audio, kind in zip(k.noise, k.noise_kinds, strict=True):
            _write_wav_file(root / "noise" / f"{numbered(_name(kind))}.wav", audio)
        counts |= {"keyword clips": int(alone.sum()), "noise recordings": len(k.noise),
                   "clips cut from sentences left out": int((~alone).sum())}
    if dataset.gesture is not None:
        g, numbered = dataset.gesture, _numbering()
        for i, human in enumerate(g.human):
            stem = numbered(names[g.labels[i]])
            _csv(root / "reach" / f"{stem}.csv", human, ("x", "y", "z"))
            if g.robot is not None:
                _csv(root / "robot" / f"{stem}.csv", g.robot[i],
                     tuple(f"q{j}" for j in range(1, 8)))
        counts["reaches"] = len(g.human)
    if dataset.gaze is not None:
        z, numbered = dataset.gaze, _numbering()
        for i in range(len(z.labels)):
            _csv(root / "gaze" / f"{numbered(names[z.labels[i]])}.csv",
                 np.concatenate([z.directions[i], z.eye[i]], axis=-1), GAZE_COLUMNS)
        counts["gaze recordings"] = len(z.labels)
    if dataset.objects is not None:
        o, numbered = dataset.objects, _numbering()
        for i in range(len(o.labels)):
            _scene(root / "objects" / f"{numbered(names[o.labels[i]])}.csv", o, i,
                   dataset.scenario)
        counts["scenes"] = len(o.labels)
    for folder, field in (("test", "episodes"), ("calibration", "calibration")):
        episodes = getattr(dataset, field)
        if episodes is not None:
            _episodes(episodes, root / "episodes" / folder, dataset.scenario)
            counts[f"{folder} episodes"] = len(episodes.labels)
    return counts


def _episodes(e: Episodes, folder: Path, scenario: Scenario) -> None:
    names, numbered = scenario.intention_names, _numbering()
    gaze_length = clock_lib.lengths(e)["gaze"]
    for i, label in enumerate(np.asarray(e.labels).tolist()):
        d = folder / numbered(names[label])
        _write_wav_file(d / "sentence.wav", e.speech.audio[i])
        _csv(d / "reach.csv", e.gesture.human[i], ("x", "y", "z"))
        n = int(gaze_length[i])
        _csv(d / "gaze.csv", np.concatenate([e.gaze.directions[i, :n], e.gaze.eye[i, :n]],
                                            axis=-1), GAZE_COLUMNS)
        _scene(d / "objects.csv", e.objects, i, scenario)
        info: dict = {"speaker": str(e.speech.speakers[i]), "text": str(e.speech.texts[i])}
        if e.clock is not None:
            info["start"] = {name: float(getattr(e.clock, name)[i]) for name in CLOCK_STREAMS}
        (d / INFO).write_text(json.dumps(info, indent=1) + "\n")


def _numbering():
    """``name -> "<name>_<n>"``, ``n`` counting from 0 per name (for a tuple key, per key,
    the name being its last item)."""
    seen: dict = {}

    def next_name(key) -> str:
        seen[key] = seen.get(key, -1) + 1
        return f"{key[-1] if isinstance(key, tuple) else key}_{seen[key]}"
    return next_name


def _name(id_) -> str:
    """A file name for a speaker or noise kind: never empty, which would name the folder."""
    return _safe(str(id_)) or "_"


def _csv(path: Path, values: np.ndarray, columns: tuple[str, ...]) -> None:
    """A header line, then one row per sample; NaN (a dropout) is written as ``nan``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savetxt(path, np.asarray(values, np.float64), fmt="%.17g", delimiter=",",
               header=",".join(columns), comments="")


def _scene(path: Path, o: ObjectPlacements, i: int, scenario: Scenario) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    rows = [f"{name},{','.join(format(float(v), '.17g') for v in o.positions[i, j])}"
            for j, name in enumerate(scenario.objects) if o.present[i, j]]
    path.write_text("\n".join(["object,x,y,z", *rows]) + "\n")
