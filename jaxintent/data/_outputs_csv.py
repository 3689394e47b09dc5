"""Classifier outputs as a CSV file: one row per episode and modality, as a spreadsheet
of your own classifiers' probabilities holds them.

::

    episode,modality,label,board,tomato,potato,speech.snr_db
    e1,speech,tomato,0.2,0.5,0.3,12.5
    e1,gesture,tomato,0.1,0.8,0.1,
    e2,speech,board,0.7,0.2,0.1,3.0
    e2,gesture,board,,,,

* ``episode``, ``modality`` and ``label`` (the episode's true intention, the same on each
  of its rows) may stand in any order; every other column is an intention, in the order
  of the K axis, or, with a dot in its name, a quality signal ``MODALITY.SIGNAL`` (the
  names of ``jaxintent fuse --quality``), filled on that modality's rows only.
* Values are probabilities. A modality that was not available in an episode has no row,
  or a row whose intention cells are all empty.
* Episodes and modalities take the order in which they first appear. Episode names are
  not kept: a file written by ``save_outputs`` names them 0, 1, ….

A UTF-8 byte-order mark (as spreadsheet programs write) is accepted. Errors name the file,
the line and the column.
"""

from __future__ import annotations

import csv
import io
from pathlib import Path
from typing import NamedTuple

import numpy as np

from jaxintent.data import _csv
from jaxintent.validation import first_problem

RESERVED = ("episode", "modality", "label")


class Table(NamedTuple):
    """A long outputs CSV as arrays (checked: every value of the file is accounted for)."""

    episodes: tuple[str, ...]                     # [N] names, in order of appearance
    modalities: tuple[str, ...]                   # [M]
    intentions: tuple[str, ...]                   # [K]
    probs: np.ndarray                             # [N, M, K] float64, 0 where unavailable
    mask: np.ndarray                              # [N, M] bool
    labels: np.ndarray                            # [N] int32 into intentions
    quality: np.ndarray | None                    # [N, M, Q] float32, or None
    quality_names: tuple[tuple[str, ...], ...]    # per modality its signals (column order)
    lines: np.ndarray                             # [N, M] the line of each row, 0 if none


def is_outputs_csv(path: Path) -> bool:
    """Whether the CSV ``path``'s header names an ``episode`` column (the long form)."""
    try:
        _, header = next(_csv.records(path), (0, []))
    except ValueError:
        return False
    return "episode" in (h.strip().lower() for h in header)


def read(path: Path) -> Table:
    """Reads and checks a long outputs CSV.

    Raises:
      ValueError: naming the file and the line and column of the first problem.
    """
    header, rows = _csv.table(path)
    columns = _columns(path, header)
    intentions = tuple(header[c] for c in columns.intentions)
    episodes: dict[str, int] = {}
    modalities: dict[str, int] = {}
    cells: dict[tuple[int, int], tuple[int, list[str], list[str]]] = {}
    labels: dict[int, tuple[str, int]] = {}
    for line, record in rows:
        name = {k: record[c] for k, c in columns.reserved.items()}
        for k in RESERVED:
            if not name[k]:
                raise ValueError(f"{path}: line {line}, column {header[columns.reserved[k]]!r}:"
                                 " empty")
        label_column = header[columns.reserved["label"]]
        if name["label"] not in intentions:
            raise ValueError(f"{path}: line {line}, column {label_column!r}: "
                             f"{name['label']!r} is not an intention of the header "
                             f"{list(intentions)}")
        e = episodes.setdefault(name["episode"], len(episodes))
        m = modalities.setdefault(name["modality"], len(modalities))
        if (e, m) in cells:
            raise ValueError(f"{path}: line {line}: episode {name['episode']!r} has a "
                             f"{name['modality']!r} row already (line {cells[e, m][0]})")
        label, first = labels.setdefault(e, (name["label"], line))
        if label != name["label"]:
            raise ValueError(f"{path}: line {line}, column {label_column!r}: "
                             f"{name['label']!r}, but line {first} gives episode "
                             f"{name['episode']!r} the label {label!r}")
        cells[e, m] = (line, [record[c] for c in columns.intentions],
                       [record[c] for c in columns.quality])
    if not cells:
        raise ValueError(f"{path}: holds no rows")
    return _arrays(path, header, columns, tuple(episodes), tuple(modalities), intentions,
                   cells, labels)


class _Columns(NamedTuple):
    reserved: dict[str, int]                  # "episode" / "modality" / "label" -> column
    intentions: list[int]
    quality: list[int]
    signals: list[tuple[str, str]]            # of each quality column: (modality, signal)


def _columns(path: Path, header: list[str]) -> _Columns:
    seen: dict[str, int] = {}
    for column, name in enumerate(header, start=1):
        if not name:
            raise ValueError(f"{path}: column {column} of the header has no name")
        if name.lower() in seen:
            raise ValueError(f"{path}: column {name!r} appears twice in the header "
                             f"(columns {seen[name.lower()]} and {column})")
        seen[name.lower()] = column
    reserved = {k: seen[k] - 1 for k in RESERVED if k in seen}
    missing = [k for k in RESERVED if k not in reserved]
    if missing:
        raise ValueError(f"{path}: the header must name the columns 'episode', 'modality' "
                         f"and 'label', then one column per intention; missing {missing} "
                         f"in {','.join(header)!r}")
    rest = [c for c in range(len(header)) if c not in reserved.values()]
    quality = [c for c in rest if "." in header[c]]
    signals = [(modality, signal) for modality, _, signal in
               (header[c].partition(".") for c in quality)]
    for c, (modality, signal) in zip(quality, signals, strict=True):
        if not modality or not signal:
            raise ValueError(f"{path}: column {header[c]!r}: a quality column is named "
                             "MODALITY.SIGNAL")
    intentions = [c for c in rest if c not in quality]
    if not intentions:
        raise ValueError(f"{path}: the header names no intention columns")
    return _Columns(reserved, intentions, quality, signals)


def _arrays(path, header, columns, episodes, modalities, intentions, cells, labels) -> Table:
    n, m, k = len(episodes), len(modalities), len(intentions)
    own = [[q for q, (mod, _) in enumerate(columns.signals) if mod == name]
           for name in modalities]
    width = max(map(len, own), default=0)
    probs = np.zeros((n, m, k))
    quality = np.zeros((n, m, width), np.float32)
    mask = np.zeros((n, m), bool)
    lines = np.zeros((n, m), int)
    for (e, j), (line, values, signals) in cells.items():
        lines[e, j] = line
        filled = [bool(v) for v in values]
        for q, v in enumerate(signals):
            if v and q not in own[j]:
                raise ValueError(f"{path}: line {line}, column "
                                 f"{header[columns.quality[q]]!r}: a signal of "
                                 f"{columns.signals[q][0]!r} on a {modalities[j]!r} row")
        if not any(filled):
            continue  # the modality was not available in this episode
        if not all(filled):
            empty = header[columns.intentions[filled.index(False)]]
            raise ValueError(f"{path}: line {line}, column {empty!r}: empty; leave every "
                             "intention cell of a row empty where the modality was not "
                             "available, or none")
        mask[e, j] = True
        for i, v in enumerate(values):
            probs[e, j, i] = _number(v, path, line, header[columns.intentions[i]])
        for slot, q in enumerate(own[j]):
            name = header[columns.quality[q]]
            if not signals[q]:
                raise ValueError(f"{path}: line {line}, column {name!r}: empty; every "
                                 f"{modalities[j]!r} row with probabilities needs its "
                                 "quality signals")
            quality[e, j, slot] = value = _number(signals[q], path, line, name)
            if not np.isfinite(value):
                raise ValueError(f"{path}: line {line}, column {name!r}: quality signals "
                                 f"must be finite, got {signals[q]!r}")
    problem = first_problem(probs[mask], log=False)
    if problem is not None:
        row = problem.position[0]
        at = f"line {lines[mask][row]}"
        if not problem.row:
            at += f", column {intentions[problem.position[1]]!r}"
        raise ValueError(f"{path}: {problem.text(at)}")
    for c, (modality, _) in zip(columns.quality, columns.signals, strict=True):
        if modality not in modalities:
            raise ValueError(f"{path}: column {header[c]!r}: no row has modality "
                             f"{modality!r} (the rows' modalities: {list(modalities)})")
    names = tuple(tuple(columns.signals[q][1] for q in row) for row in own)
    label_index = np.asarray([intentions.index(labels[e][0]) for e in range(n)], np.int32)
    return Table(episodes, modalities, intentions, probs, mask, label_index,
                 quality if width else None, names if width else (), lines)


def write(path: Path, *, log_probs, mask, labels, modalities, intentions, quality,
          quality_names) -> None:
    """Writes flat outputs ([N, M, K] log-probabilities) in the form above: each
    probability as the shortest decimal that reads back as the same float32
    log-probability, empty cells where unavailable."""
    quality_names = quality_names or ((),) * len(modalities)
    columns = [f"{m}.{s}" for m, names in zip(modalities, quality_names, strict=True)
               for s in names]
    out = io.StringIO(newline="")
    w = csv.writer(out, lineterminator="\n")
    w.writerow(["episode", "modality", "label", *intentions, *columns])
    probs = _shortest(np.where(mask[..., None], log_probs, 0.0))
    for e in range(len(labels)):
        for j, modality in enumerate(modalities):
            row = [str(e), modality, intentions[labels[e]]]
            signals = [""] * len(columns)
            if mask[e, j]:
                row += list(probs[e, j])
                for slot, s in enumerate(quality_names[j]):
                    # The shortest text of the float32 signal (str of a numpy float32).
                    signals[columns.index(f"{modality}.{s}")] = str(
                        np.float32(quality[e, j, slot]))
            else:
                row += [""] * len(intentions)
            w.writerow(row + signals)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(out.getvalue(), encoding="utf-8")


def _shortest(log_probs: np.ndarray) -> np.ndarray:
    """[...] a short decimal text of each ``exp(log_probs)`` whose log, in float32, is the
    float32 log-probability: the fewest significant digits from 6 on (``%g`` drops
    trailing zeros, so 0.25 stays 0.25), ``repr`` of the float where none is shorter."""
    target = np.asarray(log_probs).astype(np.float32).ravel()
    probs = np.exp(target.astype(np.float64))
    out = np.array([repr(float(p)) for p in probs], dtype=object)
    todo = np.arange(len(probs))
    for digits in range(6, 17):
        texts = [f"{probs[i]:.{digits}g}" for i in todo]
        with np.errstate(divide="ignore"):
            back = np.log(np.asarray(texts, np.float64)).astype(np.float32)
        done = back == target[todo]
        out[todo[done]] = np.asarray(texts, dtype=object)[done]
        todo = todo[~done]
        if not len(todo):
            break
    return out.reshape(np.shape(log_probs))


def _number(v: str, path: Path, line: int, column: str) -> float:
    try:
        return float(v)
    except ValueError:
        raise ValueError(f"{path}: expected a number; {v!r} at line {line}, column "
                         f"{column!r}") from None
