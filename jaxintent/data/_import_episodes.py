"""Multimodal test and calibration episodes from folders, one folder per episode.

Layout (paths relative to the recordings' root; ``calibration/`` is optional)::

    episodes/test/<intention>_<n>/sentence.wav   the command sentence, 16 kHz mono int16
    episodes/test/<intention>_<n>/reach.csv      x,y,z wrist positions (m), tracker rate
    episodes/test/<intention>_<n>/gaze.csv       dx,dy,dz,eye_x,eye_y,eye_z, gaze rate;
                                                 empty cells are dropouts
    episodes/test/<intention>_<n>/objects.csv    one scene: rows object,x,y,z (m)
    episodes/test/<intention>_<n>/episode.json   optional: {"speaker": "p03",
                                                 "text": "could you pass the tomato",
                                                 "start": {"speech": 0.8,
                                                           "gesture": 1.2, "gaze": 0.0}}
    episodes/calibration/<intention>_<n>/...     the same, for fitting fusion reliability

The folder name gives the label, as the other folders' file names do. ``start`` places
each recording on the episode's clock (:mod:`jaxintent.data.clock`): the time of its
first sample, in seconds; an episode without it lies on the synchronous timeline (every
stream ends with the reach), and a split must give it for every episode or none. Gaze
recordings may differ in length (the shorter are padded with dropouts after their end).
Calibration and test episodes must not share a speaker.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from jaxintent.data._json import read_json
from jaxintent.data._recordings import NUMBERED, order, read_csv, read_scene
from jaxintent.data.types import (
    CLOCK_STREAMS,
    Clock,
    Episodes,
    GazeRecordings,
    ObjectPlacements,
    Reaches,
    Sentences,
)
from jaxintent.data.wav import read_wav
from jaxintent.scenario import Scenario

SPLITS = {"test": "episodes", "calibration": "calibration"}   # folder → Dataset field
FILES = ("sentence.wav", "reach.csv", "gaze.csv", "objects.csv")
INFO = "episode.json"
GAZE_COLUMNS = ("dx", "dy", "dz", "eye_x", "eye_y", "eye_z")


def read_episodes(root: Path, scenario: Scenario, *, tracker_rate: float,
                  gaze_rate: float) -> dict[str, Episodes]:
    """``{"episodes": test, "calibration": ...}`` from ``root/episodes/``.

    Raises:
      ValueError: naming the folder or file, for an unknown or missing split, an episode
        folder without ``<intention>_<n>``, a missing or unknown file, any error of the
        files' own readers (with line and column), a malformed ``episode.json``, a split
        that times some episodes and not others, or a speaker in both splits.
    """
    folder = root / "episodes"
    entries = [p for p in folder.iterdir() if not p.name.startswith(".")]
    loose = sorted(p for p in entries if not p.is_dir())
    if loose:
        raise ValueError(f"{loose[0]}: episodes/ holds only the folders "
                         f"{', '.join(s + '/' for s in SPLITS)} (one folder per episode in each)")
    unknown = sorted(p.name for p in entries if p.name not in SPLITS)
    if unknown:
        raise ValueError(f"{folder}: unknown folder(s) {unknown}; episodes/ holds "
                         f"{', '.join(s + '/' for s in SPLITS)}")
    if not (folder / "test").is_dir():
        raise ValueError(f"{folder / 'test'}: no such folder; the test episodes are the ones "
                         "every result is reported on")
    splits = {SPLITS[p.name]: _split(p, scenario, tracker_rate, gaze_rate)
              for p in sorted(entries)}
    if "calibration" in splits:
        shared = sorted((set(splits["episodes"].speech.speakers.tolist())
                         & set(splits["calibration"].speech.speakers.tolist())) - {""})
        if shared:
            raise ValueError(f"{folder}: speaker(s) {shared} appear in both test/ and "
                             "calibration/; the splits must not share speakers (fusion fitted "
                             "on calibration episodes is reported on the test episodes)")
    return splits


def _split(folder: Path, scenario: Scenario, tracker_rate: float, gaze_rate: float
           ) -> Episodes:
    entries = [p for p in folder.iterdir() if not p.name.startswith(".")]
    loose = sorted(p for p in entries if not p.is_dir())
    if loose:
        raise ValueError(f"{loose[0]}: {folder.name}/ holds one folder per episode "
                         f"(<intention>_<n>/ with {', '.join(FILES)})")
    if not entries:
        raise ValueError(f"{folder}: the folder holds no episode folders "
                         f"(<intention>_<n>/ with {', '.join(FILES)})")
    folders = sorted(entries, key=order)
    episodes = [_episode(p, scenario) for p in folders]
    timed = [p for p, e in zip(folders, episodes, strict=True) if e["start"] is not None]
    if timed and len(timed) < len(episodes):
        untimed = next(p for p, e in zip(folders, episodes, strict=True)
                       if e["start"] is None)
        raise ValueError(f"{untimed}: gives no start times, but {timed[0]}/{INFO} does; "
                         "give every episode of a split its start times or none (the "
                         "synchronous timeline)")
    labels = np.asarray([e["label"] for e in episodes], np.int32)
    width = max(len(e["gaze"]) for e in episodes)
    gaze = np.full((len(episodes), width, len(GAZE_COLUMNS)), np.nan)
    for i, e in enumerate(episodes):
        gaze[i, :len(e["gaze"])] = e["gaze"]
    return Episodes(
        labels=labels,
        speech=Sentences(audio=tuple(e["audio"] for e in episodes),
                         texts=np.asarray([e["text"] for e in episodes], dtype=str),
                         speakers=np.asarray([e["speaker"] for e in episodes], dtype=str)),
        gesture=Reaches(human=tuple(e["reach"] for e in episodes), robot=None, labels=labels,
                        sample_rate=float(tracker_rate)),
        gaze=GazeRecordings(directions=gaze[..., :3], eye=gaze[..., 3:], labels=labels,
                            sample_rate=float(gaze_rate)),
        objects=ObjectPlacements(positions=np.stack([e["objects"][0] for e in episodes]),
                                 present=np.stack([e["objects"][1] for e in episodes]),
                                 labels=labels),
        clock=Clock(**{name: np.asarray([e["start"][name] for e in episodes], np.float64)
                       for name in CLOCK_STREAMS}) if timed else None)


def _episode(folder: Path, scenario: Scenario) -> dict[str, Any]:
    m = NUMBERED.match(folder.name)
    if m is None:
        raise ValueError(f"{folder}: expected an episode folder named <intention>_<n> (the "
                         "repetition number after the last underscore), e.g. stand_up_0")
    try:
        label = scenario.intention_index(m["label"])
    except ValueError as e:
        raise ValueError(f"{folder}: {e} (episode folders are <intention>_<n>)") from None
    names = {p.name for p in folder.iterdir() if not p.name.startswith(".")}
    missing = [f for f in FILES if f not in names]
    if missing:
        raise ValueError(f"{folder}: no {', '.join(missing)}; every episode holds "
                         f"{', '.join(FILES)} (and optionally {INFO})")
    extra = sorted(names - set(FILES) - {INFO})
    if extra:
        raise ValueError(f"{folder / extra[0]}: unknown file; an episode holds "
                         f"{', '.join(FILES)} and optionally {INFO}")
    info = _info(folder / INFO) if INFO in names else {}
    return {"label": label, "audio": read_wav(folder / "sentence.wav"),
            "reach": read_csv(folder / "reach.csv", ("x", "y", "z"), dropouts=False),
            "gaze": read_csv(folder / "gaze.csv", GAZE_COLUMNS, dropouts=True),
            "objects": read_scene(folder / "objects.csv", scenario),
            "speaker": info.get("speaker", ""), "text": info.get("text", ""),
            "start": info.get("start")}


def _info(path: Path) -> dict[str, Any]:
    what = 'an object {"speaker": ..., "text": ..., "start": {"speech": s, ...}}'
    info = read_json(path, what=what)
    if not isinstance(info, dict):
        raise ValueError(f"{path}: expected {what}, got {type(info).__name__}")
    unknown = sorted(set(info) - {"speaker", "text", "start"})
    if unknown:
        raise ValueError(f"{path}: unknown field(s) {unknown}; expected speaker, text, start")
    for field in ("speaker", "text"):
        if field in info and not isinstance(info[field], str):
            raise ValueError(f"{path}: field {field!r} must be a string, got "
                             f"{info[field]!r}")
    if "start" in info:
        start = info["start"]
        if not isinstance(start, dict) or set(start) != set(CLOCK_STREAMS):
            got = sorted(start) if isinstance(start, dict) else repr(start)
            raise ValueError(f"{path}: field 'start' must give the time of the first sample "
                             f"of each of {list(CLOCK_STREAMS)} in seconds, got {got}")
        for name in CLOCK_STREAMS:
            v = start[name]
            if isinstance(v, bool) or not isinstance(v, int | float) or not np.isfinite(v):
                raise ValueError(f"{path}: start.{name} must be a finite number of seconds, "
                                 f"got {v!r}")
    return info
