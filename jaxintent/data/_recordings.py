"""Reading recordings a person made: file-naming rules and the CSV forms of the importer.

A label is a name up to its *last* underscore, followed by the repetition number
(``stand_up_0``). CSV files are comma-separated UTF-8 (a byte-order mark, as spreadsheet
programs write, is accepted) with an optional header line; every error names the file,
the line (1-based, as an editor counts) and the column.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np

from jaxintent.data import _csv
from jaxintent.scenario import Scenario

NUMBERED = re.compile(r"^(?P<label>.+)_(?P<n>\d+)$")


# --- names ----------------------------------------------------------------------------

def order(p: Path):
    m = NUMBERED.match(p.stem)
    return (m["label"], int(m["n"]), p.name) if m else (p.stem, -1, p.name)


def label(p: Path, what: str) -> str:
    m = NUMBERED.match(p.stem)
    if m is None:
        raise ValueError(f"{p}: expected a file name <{what}>_<n>{p.suffix} (the repetition "
                         f"number after the last underscore), e.g. stand_up_0{p.suffix}")
    return m["label"]


def intention(p: Path, scenario: Scenario) -> int:
    name = label(p, "intention")
    try:
        return scenario.intention_index(name)
    except ValueError as e:
        raise ValueError(f"{p}: {e} (file names are <intention>_<n>{p.suffix})") from None


# --- CSV ------------------------------------------------------------------------------

def read_csv(path: Path, columns: tuple[str, ...], *, dropouts: bool) -> np.ndarray:
    """[T, len(columns)] float64 from a comma-separated file with an optional header line.

    Empty cells are NaN, allowed only with ``dropouts``; inf is always an error. Errors name
    the file, the line (1-based, as an editor counts) and the column.
    """
    rows: list[list[float]] = []
    header = False
    for line, cells in _csv_lines(path):
        if len(cells) != len(columns):
            raise ValueError(f"{path}, line {line}: expected {len(columns)} values "
                             f"({', '.join(columns)}), got {len(cells)}")
        if not rows and not header and _is_header(cells):
            header = True
            continue
        bad = [i for i, c in enumerate(cells) if not _is_value(c)]
        if bad:
            raise ValueError(f"{path}, line {line}, column {columns[bad[0]]}: "
                             f"{cells[bad[0]].strip()!r} is not a number")
        values = [float(c) if c.strip() else math.nan for c in cells]
        for i, v in enumerate(values):
            if math.isinf(v) or (math.isnan(v) and not dropouts):
                hint = ("mark dropouts with an empty cell or NaN" if dropouts else
                        "trajectories must be finite (interpolate tracker dropouts first)")
                what = repr(cells[i].strip()) if cells[i].strip() else "an empty cell"
                raise ValueError(f"{path}, line {line}, column {columns[i]}: {what} is "
                                 f"not finite; {hint}")
        rows.append(values)
    if len(rows) < 2:
        raise ValueError(f"{path}: expected at least 2 rows of {', '.join(columns)}, got "
                         f"{len(rows)}")
    return np.asarray(rows, dtype=np.float64)


def _csv_lines(path: Path) -> list[tuple[int, list[str]]]:
    """``(line, cells)`` of every non-blank line (1-based, as an editor counts)."""
    return [(line, cells) for line, cells in _csv.records(path) if not _blank(cells)]


def _blank(cells: list[str]) -> bool:
    """An empty line; a line of empty cells (",,,") is a row of dropouts, not blank."""
    return not cells or (len(cells) == 1 and not cells[0].strip())


def _is_header(cells: list[str]) -> bool:
    """Column names: no cell empty, none a number."""
    return all(c.strip() and not _is_value(c) for c in cells)


def _is_value(cell: str) -> bool:
    """A number, or empty (a dropout)."""
    try:
        float(cell)
    except ValueError:
        return not cell.strip()
    return True




def read_scene(path: Path, scenario: Scenario) -> tuple[np.ndarray, np.ndarray]:
    """One ``object,x,y,z`` file: ``(positions [n_objects, 3], present [n_objects])``.

    A file with only its header line is a scene in which no object was detected; a file
    with no line at all is refused (an export that failed looks the same).
    """
    index = {name: i for i, name in enumerate(scenario.objects)}
    positions = np.zeros((len(index), 3))
    present = np.zeros(len(index), bool)
    header = False
    for line, cells in _csv_lines(path):
        if len(cells) != 4:
            raise ValueError(f"{path}, line {line}: expected 4 values (object, x, y, z), "
                             f"got {len(cells)}")
        name, numbers = cells[0].strip(), all(_is_value(c) for c in cells[1:])
        if name not in index and not header and not present.any() and _is_header(cells):
            header = True
            continue
        if name not in index:
            raise ValueError(f"{path}, line {line}: unknown object {name!r}; this "
                             f"scenario has {list(scenario.objects)}")
        if present[index[name]]:
            raise ValueError(f"{path}, line {line}: object {name!r} is listed twice")
        xyz = [float(c) if numbers and c.strip() else math.nan for c in cells[1:]]
        if not all(math.isfinite(v) for v in xyz):
            raise ValueError(f"{path}, line {line}: expected a finite position x, y, z "
                             f"(m) for {name!r}, got {[c.strip() for c in cells[1:]]} "
                             "(leave an undetected object out instead)")
        positions[index[name]], present[index[name]] = xyz, True
    if not header and not present.any():
        raise ValueError(f"{path}: the file is empty; a scene in which no object was "
                         "detected is a file with only the header line object,x,y,z")
    return positions, present
