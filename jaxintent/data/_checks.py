"""The checks ``check_dataset`` runs on each part, shared by ``save`` and ``load``.

Each raises ``ValueError`` with a message that starts with ``name``, where the part sits
in the dataset (``"dataset: gesture"``), and says what was expected.
"""

from __future__ import annotations

import numpy as np

from jaxintent.data.types import (
    SAMPLE_RATE,
    GazeRecordings,
    KeywordClips,
    ObjectPlacements,
    Reaches,
    Sentences,
)


def check_labels(labels, k: int, name: str):
    labels = np.asarray(labels)
    if labels.ndim != 1 or labels.dtype.kind not in "iu":
        raise ValueError(f"{name}: expected [N] integer intention indices, got "
                         f"{labels.dtype} {labels.shape}")
    if labels.size and (labels.min() < 0 or labels.max() >= k):
        raise ValueError(f"{name}: intention indices must lie in [0, {k})")


def check_keywords(c: KeywordClips, name: str):
    audio = np.asarray(c.audio)
    if audio.dtype != np.int16 or audio.ndim != 2 or audio.shape[1] != SAMPLE_RATE:
        raise ValueError(f"{name}.audio: expected [N, {SAMPLE_RATE}] int16 (1 s at "
                         f"{SAMPLE_RATE} Hz), got {audio.dtype} {audio.shape}")
    if not len(c.words) == len(c.speakers) == len(audio):
        raise ValueError(f"{name}: audio, words and speakers must have the same length, got "
                         f"{len(audio)}, {len(c.words)}, {len(c.speakers)}")
    noise = np.asarray(c.noise)
    if noise.dtype != np.int16 or noise.ndim != 2 or (len(noise) and noise.shape[1]
                                                        < SAMPLE_RATE):
        raise ValueError(f"{name}.noise: expected [B, L ≥ {SAMPLE_RATE}] int16, got "
                         f"{noise.dtype} {noise.shape}")
    if len(c.noise_kinds) != len(noise):
        raise ValueError(f"{name}.noise_kinds: expected {len(noise)} entries, got "
                         f"{len(c.noise_kinds)}")


def check_sentences(s: Sentences, name: str):
    if not len(s.audio) == len(s.texts) == len(s.speakers):
        raise ValueError(f"{name}: audio, texts and speakers must have the same length")
    for i, a in enumerate(s.audio):
        a = np.asarray(a)
        if a.dtype != np.int16 or a.ndim != 1 or len(a) == 0:
            raise ValueError(f"{name}.audio[{i}]: expected a non-empty [T] int16 waveform, "
                             f"got {a.dtype} {a.shape}")


def check_reaches(r: Reaches, k: int, name: str, *, robot_required: bool):
    check_labels(r.labels, k, f"{name}.labels")
    if len(r.human) != len(r.labels):
        raise ValueError(f"{name}.human: {len(r.human)} trajectories for {len(r.labels)} labels")
    if not r.sample_rate > 0:
        raise ValueError(f"{name}.sample_rate: must be positive, got {r.sample_rate}")
    for i, h in enumerate(r.human):
        _check_trajectory(h, 3, f"{name}.human[{i}]", "wrist positions (m)")
    if r.robot is None:
        if robot_required:
            raise ValueError(f"{name}.robot: training reaches need paired robot "
                             "demonstrations [T, 7]")
        return
    if len(r.robot) != len(r.human):
        raise ValueError(f"{name}.robot: {len(r.robot)} demonstrations for {len(r.human)} "
                         "human trajectories")
    for i, q in enumerate(r.robot):
        _check_trajectory(q, 7, f"{name}.robot[{i}]", "joint angles (rad)")


def _check_trajectory(x, width: int, name: str, what: str):
    x = np.asarray(x)
    if x.ndim != 2 or x.shape[1] != width or x.shape[0] < 2:
        raise ValueError(f"{name}: expected [T ≥ 2, {width}] {what}, got shape {x.shape}")
    if not np.isfinite(x).all():
        bad = int(np.nonzero(~np.isfinite(x).all(1))[0][0])
        raise ValueError(f"{name}: NaN or inf at sample {bad}; trajectories must be finite "
                         "(interpolate tracker dropouts first)")


def check_gaze(g: GazeRecordings, k: int, name: str):
    check_labels(g.labels, k, f"{name}.labels")
    d, e = np.asarray(g.directions), np.asarray(g.eye)
    if d.ndim != 3 or d.shape[-1] != 3:
        raise ValueError(f"{name}.directions: expected [N, T, 3] gaze directions, got {d.shape}")
    if e.shape != d.shape:
        raise ValueError(f"{name}.eye: expected eye positions of the directions' shape "
                         f"{d.shape}, got {e.shape}")
    if len(d) != len(g.labels):
        raise ValueError(f"{name}: {len(d)} recordings for {len(g.labels)} labels")
    if np.isinf(d).any() or np.isinf(e).any():
        raise ValueError(f"{name}: inf in directions or eye positions (dropouts are NaN)")
    if not g.sample_rate > 0:
        raise ValueError(f"{name}.sample_rate: must be positive, got {g.sample_rate}")


def check_objects(o: ObjectPlacements, k: int, n_objects: int, name: str):
    check_labels(o.labels, k, f"{name}.labels")
    p = np.asarray(o.positions)
    if p.ndim != 3 or p.shape[1:] != (n_objects, 3):
        raise ValueError(f"{name}.positions: expected [N, {n_objects}, 3] (one position per "
                         f"scene object), got {p.shape}")
    if len(p) != len(o.labels):
        raise ValueError(f"{name}: {len(p)} placements for {len(o.labels)} labels")
    if not np.isfinite(p).all():
        raise ValueError(f"{name}.positions: NaN or inf; positions must be finite (mark an "
                         "undetected object with present=False instead)")
    if np.asarray(o.present).shape != p.shape[:2]:
        raise ValueError(f"{name}.present: expected [N, {n_objects}] bool, got "
                         f"{np.asarray(o.present).shape}")

