"""Reading per-modality distributions written by people's own classifiers.

The format of ``jaxintent fuse FILE`` — one row per modality, one named column per
intention:

CSV (header row, then one row per modality; extra whitespace is ignored)::

    modality,board,tomato,potato
    speech,0.2,0.5,0.3
    gesture,0.1,0.8,0.1

JSON (an object of modality → object of intention → value)::

    {"speech": {"board": 0.2, "tomato": 0.5, "potato": 0.3},
     "gesture": {"board": 0.1, "tomato": 0.8, "potato": 0.1}}

Values are probabilities (or log-probabilities when the caller says so); every modality
must name the same intentions.

A CSV of classifier outputs, one row per episode and modality (its header names
``episode``, ``modality`` and ``label``; see ``jaxintent.data.outputs``), holds one such
table per episode: name the episode to fuse (``--episode``); its label is not read.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from jaxintent.data import _csv, _outputs_csv
from jaxintent.data._json import read_json
from jaxintent.validation import first_problem


def read_distribution_table(path: str | Path, *, log: bool = False,
                            episode: str | None = None
                            ) -> tuple[tuple[str, ...], tuple[str, ...], np.ndarray]:
    """Reads and validates a modality × intention table.

    Args:
      path: a ``.csv`` or ``.json`` file in the format above.
      log: whether the values are log-probabilities.
      episode: the episode to read from a CSV of classifier outputs (its available
        modalities' rows); ``None`` where the file holds one episode, or a plain table.

    Returns:
      ``(modalities, intentions, values)`` with values [M, K] as given (probabilities or
      log-probabilities), rows in file order.

    Raises:
      ValueError: naming the file, and the row (modality) and column (intention) of the
        first bad value, e.g. ``"d.csv: probabilities must be ≥ 0; -0.1 at row 'speech',
        column 'board'"``.
    """
    path = Path(path)
    if path.is_dir():
        raise ValueError(f"{path}: is a directory; expected a .csv or .json file")
    if not path.is_file():
        raise ValueError(f"{path}: no such file")
    suffix = path.suffix.lower()
    if suffix == ".csv" and _outputs_csv.is_outputs_csv(path):
        return _read_episode(path, episode, log)
    if episode is not None:
        raise ValueError(f"{path}: an episode is named ({episode!r}), but the file is one "
                         "table, not a CSV of classifier outputs with an 'episode' column")
    if suffix == ".csv":
        rows = _read_csv(path)
    elif suffix == ".json":
        rows = _read_json(path)
    else:
        raise ValueError(f"{path}: expected a .csv or .json file, got {suffix or 'no suffix'!r}")
    if not rows:
        raise ValueError(f"{path}: holds no modality rows")
    modalities = tuple(m for m, _ in rows)
    if len(set(modalities)) != len(modalities):
        raise ValueError(f"{path}: modality names repeat: {list(modalities)}")
    intentions = tuple(rows[0][1])
    if not intentions:
        raise ValueError(f"{path}: row {modalities[0]!r} names no intentions")
    values = np.empty((len(rows), len(intentions)))
    for i, (modality, row) in enumerate(rows):
        if set(row) != set(intentions):
            missing = sorted(set(intentions) - set(row))
            extra = sorted(set(row) - set(intentions))
            raise ValueError(f"{path}: row {modality!r} must name the intentions of the first "
                             f"row {list(intentions)}; missing {missing}, extra {extra}")
        for k, name in enumerate(intentions):
            values[i, k] = _number(row[name], path, modality, name)
    problem = first_problem(values, log=log)
    if problem is not None:
        at = f"row {modalities[problem.position[0]]!r}"
        if not problem.row:
            at += f", column {intentions[problem.position[1]]!r}"
        raise ValueError(f"{path}: {problem.text(at)}")
    return modalities, intentions, values


def _read_episode(path: Path, episode: str | None, log: bool
                  ) -> tuple[tuple[str, ...], tuple[str, ...], np.ndarray]:
    """One episode's available rows of a CSV of classifier outputs."""
    if log:
        raise ValueError(f"{path}: a CSV of classifier outputs holds probabilities, not "
                         "log-probabilities")
    table = _outputs_csv.read(path)
    if episode is None:
        if len(table.episodes) > 1:
            named = ", ".join(map(repr, table.episodes[:5]))
            more = ", ..." if len(table.episodes) > 5 else ""
            raise ValueError(f"{path}: holds {len(table.episodes)} episodes ({named}{more}); "
                             "name the one to fuse (jaxintent fuse --episode)")
        episode = table.episodes[0]
    if episode not in table.episodes:
        raise ValueError(f"{path}: no episode {episode!r} in the file's "
                         f"{len(table.episodes)} episodes")
    e = table.episodes.index(episode)
    available = np.flatnonzero(table.mask[e])
    if not len(available):
        raise ValueError(f"{path}: episode {episode!r} has no modality with probabilities")
    return (tuple(table.modalities[j] for j in available), table.intentions,
            table.probs[e, available])


def _number(v, path: Path, modality: str, intention: str) -> float:
    # JSON true/false would otherwise pass as 1 and 0.
    try:
        if isinstance(v, bool):
            raise TypeError
        return float(v)
    except (TypeError, ValueError):
        raise ValueError(f"{path}: expected a number; {v!r} at row {modality!r}, column "
                         f"{intention!r}") from None


def _read_csv(path: Path) -> list[tuple[str, dict]]:
    header, records = _csv.table(path)
    if len(header) < 2 or header[0].lower() != "modality":
        raise ValueError(f"{path}: the header must be 'modality,<intention>,...', got "
                         f"{','.join(header)!r}")
    seen: dict[str, int] = {}
    for column, name in enumerate(header[1:], start=2):
        if not name:
            raise ValueError(f"{path}: column {column} of the header names no intention")
        if name in seen:
            raise ValueError(f"{path}: column {name!r} appears twice in the header "
                             f"(columns {seen[name]} and {column}); each intention "
                             "needs exactly one column")
        seen[name] = column
    return [(record[0], dict(zip(header[1:], record[1:], strict=True)))
            for _, record in records]


def _read_json(path: Path) -> list[tuple[str, dict]]:
    def unique(pairs):
        # json.loads would keep the last of two equal names silently.
        keys = [k for k, _ in pairs]
        repeated = sorted({k for k in keys if keys.count(k) > 1})
        if repeated:
            raise ValueError(f"{path}: names repeat within one object: {repeated}")
        return dict(pairs)

    data = read_json(path, what="an object of modality -> object of intention -> "
                     "probability", object_pairs_hook=unique)
    if not isinstance(data, dict) or not all(isinstance(v, dict) for v in data.values()):
        raise ValueError(f"{path}: expected an object of modality -> object of intention -> "
                         "probability")
    return [(str(m), row) for m, row in data.items()]
