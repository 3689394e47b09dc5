"""CSV files read at the boundary: decoding, line numbers and table rows, one home for the
folder importer, the distribution tables and the outputs CSV.

Files are UTF-8; a byte-order mark, as spreadsheet programs write, is accepted. Lines are
counted as an editor counts them (1-based; a record is named by the line it ends on, so a
quoted field spanning lines does not shift the count of the lines after it).
"""

from __future__ import annotations

import csv
import io
from collections.abc import Iterator
from pathlib import Path


def text(path: Path) -> str:
    """The file's text.

    Raises:
      ValueError: naming ``path`` for a file that cannot be read or is not UTF-8 text.
    """
    try:
        return path.read_bytes().decode("utf-8-sig")
    except UnicodeDecodeError as e:
        raise ValueError(f"{path}: not UTF-8 text ({e.reason} at byte {e.start})") from None
    except OSError as e:
        raise ValueError(f"{path}: cannot read ({e.strerror})") from None


def records(path: Path) -> Iterator[tuple[int, list[str]]]:
    """``(line, cells)`` of every record of the file, blank lines included.

    Raises:
      ValueError: as :func:`text`, and naming the line of a record the csv module cannot
        read (e.g. a field beyond its size limit).
    """
    reader = csv.reader(io.StringIO(text(path), newline=""))
    try:
        for cells in reader:
            yield reader.line_num, cells
    except csv.Error as e:
        raise ValueError(f"{path}: line {reader.line_num}: not readable as CSV ({e})") from None


def table(path: Path) -> tuple[list[str], Iterator[tuple[int, list[str]]]]:
    """A header line and the rows under it, every cell stripped of surrounding spaces.

    Returns:
      ``(header, rows)``: rows yields ``(line, cells)``, skipping rows whose cells are
      all empty.

    Raises:
      ValueError: naming ``path`` for an empty file, and (as rows are read) the line of a
        row whose number of fields differs from the header's.
    """
    lines = records(path)
    try:
        _, header = next(lines)
    except StopIteration:
        raise ValueError(f"{path}: empty file") from None
    header = [h.strip() for h in header]

    def rows():
        for line, cells in lines:
            cells = [c.strip() for c in cells]
            if not any(cells):
                continue
            if len(cells) != len(header):
                raise ValueError(f"{path}: line {line} has {len(cells)} fields, the header "
                                 f"has {len(header)}")
            yield line, cells
    return header, rows()
