"""``from_folders``: a dataset from a plain folder of WAV and CSV recordings.

Layout (every folder optional, at least one present; paths relative to ``root``)::

    keywords/<speaker>/<word>_<n>.wav   1 s keyword / unknown-word clips, 16 kHz mono int16
    noise/<kind>_<n>.wav, noise/<kind>.wav   background noise (≥ 1 s each)
    reach/<intention>_<n>.csv           wrist positions x,y,z (m, scene frame), one row per
                                        sample at ``tracker_rate``
    robot/<intention>_<n>.csv           7 robot joint angles (rad) per row; one per reach/
                                        file, paired by file name
    gaze/<intention>_<n>.csv            gaze direction x,y,z then eye position x,y,z per row
                                        at ``gaze_rate``; empty cells are dropouts; every
                                        file has the same number of rows
    objects/<intention>_<n>.csv         one scene: rows ``object,x,y,z`` (m); an object of
                                        the scenario without a row was not detected (a file
                                        with only the header: no object was)
    episodes/test/<intention>_<n>/      one multimodal test episode: sentence.wav,
                                        reach.csv, gaze.csv, objects.csv as above, and
                                        optionally episode.json (speaker, text, start times)
    episodes/calibration/<intention>_<n>/   the same, for fitting fusion reliability

(:mod:`jaxintent.data._import_episodes` details the episodes.)

A label is the file stem up to its *last* underscore, which must be followed by the
repetition number: ``stand_up_0.csv`` is intention ``stand_up``, ``roll_12.wav`` the word
``roll``. CSV files are comma-separated, UTF-8 (a byte-order mark is accepted) and may
start with one header line.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from jaxintent.data._import_episodes import read_episodes
from jaxintent.data._recordings import NUMBERED, intention, label, order, read_csv, read_scene
from jaxintent.data.types import (
    GAZE_RATE,
    SAMPLE_RATE,
    TRACKER_RATE,
    Dataset,
    GazeRecordings,
    KeywordClips,
    ObjectPlacements,
    Reaches,
)
from jaxintent.data.wav import read_wav
from jaxintent.scenario import Scenario

FOLDERS = ("keywords", "noise", "reach", "robot", "gaze", "objects", "episodes")


def from_folders(root: str | Path, scenario: Scenario, *, tracker_rate: float = TRACKER_RATE,
                 gaze_rate: float = GAZE_RATE, provenance: dict[str, Any] | None = None,
                 ) -> Dataset:
    """Reads recordings laid out in plain folders (see the module docstring or README).

    Args:
      root: the folder holding ``keywords/``, ``noise/``, ``reach/``, ``robot/``,
        ``gaze/``, ``objects/`` and ``episodes/`` (any of them).
      scenario: the scenario the intention and object names must belong to.
      tracker_rate: Hz of the wrist samples in ``reach/``.
      gaze_rate: Hz of the eye-tracker samples in ``gaze/``.
      provenance: notes for the manifest; ``imported_from`` (``root``) is added.

    Returns:
      A ``Dataset`` with the parts whose folders exist.
      Noise recordings of different lengths are cut to the shortest, as ``load`` does.

    Raises:
      ValueError: naming the file (and line) for a missing or empty folder, a file name
        without ``_<n>``, an unknown intention or object, a bad WAV, a CSV row with the
        wrong number of values or a non-finite trajectory, a reach without its robot
        demonstration, an empty objects file, or a malformed episode folder.
    """
    root = Path(root)
    if not root.is_dir():
        raise ValueError(f"{root}: no such folder")
    present = {p.name for p in root.iterdir() if p.is_dir() and not p.name.startswith(".")}
    unknown = sorted(present - set(FOLDERS))
    if unknown:
        raise ValueError(f"{root}: unknown folder(s) {unknown}; the importer reads "
                         f"{', '.join(f + '/' for f in FOLDERS)}")
    if not present:
        raise ValueError(f"{root}: holds none of {', '.join(f + '/' for f in FOLDERS)}; "
                         "see the README's section on the dataset format for the layout")
    if "noise" in present and "keywords" not in present:
        raise ValueError(f"{root / 'noise'}: found, but no {root / 'keywords'}; background "
                         "noise belongs to the keyword clips")
    if "robot" in present and "reach" not in present:
        raise ValueError(f"{root / 'robot'}: found, but no {root / 'reach'}; robot "
                         "demonstrations are paired with reaches by file name")
    episodes = (read_episodes(root, scenario, tracker_rate=tracker_rate, gaze_rate=gaze_rate)
                if "episodes" in present else {})
    return Dataset(
        scenario=scenario,
        keywords=_keywords(root, scenario) if "keywords" in present else None,
        gesture=_reaches(root, scenario, tracker_rate) if "reach" in present else None,
        gaze=_gaze(root, scenario, gaze_rate) if "gaze" in present else None,
        objects=_objects(root, scenario) if "objects" in present else None,
        episodes=episodes.get("episodes"), calibration=episodes.get("calibration"),
        provenance={"imported_from": str(root), **(provenance or {})},
    )


# --- files and names ------------------------------------------------------------------

def _files(folder: Path, suffix: str) -> list[Path]:
    """The ``suffix`` files of ``folder``, sorted; hidden files are ignored, others refused."""
    files: list[Path] = []
    other: list[Path] = []
    for p in folder.iterdir():
        if p.name.startswith("."):
            continue
        (files if p.is_file() and p.suffix.lower() == suffix else other).append(p)
    if other:
        raise ValueError(f"{sorted(other)[0]}: {folder.name}/ holds only {suffix} files "
                         f"({len(other)} other entries found)")
    if not files:
        raise ValueError(f"{folder}: the folder holds no {suffix} files")
    return sorted(files, key=order)


# --- speech ---------------------------------------------------------------------------

def _keywords(root: Path, scenario: Scenario) -> KeywordClips:
    folder = root / "keywords"
    loose = sorted(p for p in folder.iterdir() if p.is_file() and not p.name.startswith("."))
    if loose:
        raise ValueError(f"{loose[0]}: keyword clips go in keywords/<speaker>/, one folder "
                         "per speaker")
    speakers = sorted(p for p in folder.iterdir() if p.is_dir() and not p.name.startswith("."))
    if not speakers:
        raise ValueError(f"{folder}: the folder holds no speaker folders "
                         "(keywords/<speaker>/<word>_<n>.wav)")
    # An intention named differently from its keyword ("stand_up", said "stand") would
    # silently become an unknown word, and the keyword would never be trained.
    said = {i.name: i.keyword for i in scenario.intentions if i.name != i.keyword}
    audio, words, who = [], [], []
    for speaker in speakers:
        for p in _files(speaker, ".wav"):
            word = label(p, "word")
            if word in said and word not in scenario.keywords + scenario.unknown_words:
                raise ValueError(f"{p}: {word!r} is an intention; name keyword clips by the "
                                 f"word spoken, here {said[word]!r} ({said[word]}_<n>.wav)")
            words.append(word)
            a = read_wav(p)
            if len(a) != SAMPLE_RATE:
                raise ValueError(f"{p}: keyword clips must be exactly 1 s ({SAMPLE_RATE} "
                                 f"samples at {SAMPLE_RATE} Hz), got {len(a)} samples")
            audio.append(a)
            who.append(speaker.name)
    noise, kinds = [], []
    if (root / "noise").is_dir():
        for p in _files(root / "noise", ".wav"):
            a = read_wav(p)
            if len(a) < SAMPLE_RATE:
                raise ValueError(f"{p}: noise recordings must last at least 1 s "
                                 f"({SAMPLE_RATE} samples), got {len(a)} samples")
            noise.append(a)
            m = NUMBERED.match(p.stem)
            kinds.append(m["label"] if m else p.stem)
    length = min((len(a) for a in noise), default=SAMPLE_RATE)
    return KeywordClips(
        audio=np.stack(audio), words=np.asarray(words, dtype=str),
        speakers=np.asarray(who, dtype=str),
        noise=(np.stack([a[:length] for a in noise]) if noise
               else np.zeros((0, SAMPLE_RATE), np.int16)),
        noise_kinds=np.asarray(kinds, dtype=str))


def _reaches(root: Path, scenario: Scenario, rate: float) -> Reaches:
    reach = _files(root / "reach", ".csv")
    if not (root / "robot").is_dir():
        raise ValueError(f"{root / 'robot'}: no such folder; every training reach needs its "
                         "robot demonstration (robot/<same file name>.csv, 7 joint angles "
                         "per row)")
    robot = {p.name: p for p in _files(root / "robot", ".csv")}
    extra = sorted(set(robot) - {p.name for p in reach})
    if extra:
        raise ValueError(f"{robot[extra[0]]}: no reach/{extra[0]} to pair it with (robot "
                         "demonstrations are paired with reaches by file name)")
    missing = [p for p in reach if p.name not in robot]
    if missing:
        raise ValueError(f"{missing[0]}: no robot/{missing[0].name}; every training reach "
                         "needs its robot demonstration (7 joint angles per row)")
    labels = np.asarray([intention(p, scenario) for p in reach], np.int32)
    return Reaches(
        human=tuple(read_csv(p, ("x", "y", "z"), dropouts=False) for p in reach),
        robot=tuple(read_csv(robot[p.name], tuple(f"q{i}" for i in range(1, 8)),
                              dropouts=False) for p in reach),
        labels=labels, sample_rate=float(rate))


def _gaze(root: Path, scenario: Scenario, rate: float) -> GazeRecordings:
    files = _files(root / "gaze", ".csv")
    labels = np.asarray([intention(p, scenario) for p in files], np.int32)
    columns = ("dx", "dy", "dz", "eye_x", "eye_y", "eye_z")
    streams = [read_csv(p, columns, dropouts=True) for p in files]
    for p, s in zip(files, streams, strict=True):
        if len(s) != len(streams[0]):
            raise ValueError(f"{p}: {len(s)} rows, but {files[0]} has {len(streams[0])}; "
                             "every gaze recording must have the same number of samples "
                             "(pad with empty rows or trim)")
    stacked = np.stack(streams)
    return GazeRecordings(directions=stacked[..., :3], eye=stacked[..., 3:], labels=labels,
                          sample_rate=float(rate))


def _objects(root: Path, scenario: Scenario) -> ObjectPlacements:
    files = _files(root / "objects", ".csv")
    scenes = [read_scene(p, scenario) for p in files]
    labels = np.asarray([intention(p, scenario) for p in files], np.int32)
    return ObjectPlacements(positions=np.stack([xyz for xyz, _ in scenes]),
                            present=np.stack([seen for _, seen in scenes]), labels=labels)
