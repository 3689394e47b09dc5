"""Renders the performance table of ``benchmarks/README.md`` from the rows that the
records in ``benchmarks/results/`` carry.

    python benchmarks/table.py                 # print the tables
    python benchmarks/table.py --write-readme  # put them between benchmarks/README.md's markers
    python benchmarks/table.py --check         # exit 1 if they are stale (2 if a record's
                                               # rows or the markers are wrong)

Each benchmark script writes the rows it wants into its record (``table``: ``headline``
and ``scaling`` rows of the string fields ``_format.HEADLINE`` and ``_format.SCALING``,
built by its ``_<script>_rows.py``; ``rows.py`` rebuilds them). This script knows no
benchmark: of each benchmark and device (the GPU's name, else the CPU's cores and model)
it takes the newest record (its ``created`` stamp) and lays its rows out, CPUs first and
benchmarks in ``ORDER``. A record without rows, or a row lacking a field or holding one
that is not a string, is an error naming the file and the field (exit status 2), so that
a row cannot silently go missing. Standard library only: nothing here imports JAX.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import NamedTuple

from _format import HEADLINE, REQUIRED, SCALING, markdown

HERE = Path(__file__).resolve().parent
RESULTS = HERE / "results"
README = HERE / "README.md"
START = "<!-- performance table: start -->"
END = "<!-- performance table: end -->"
COMMAND = "python benchmarks/table.py --write-readme"
# Table order; a benchmark not named here comes after these, by name.
ORDER = ("fusion", "fusion-profile", "online", "svm", "gesture", "speech", "robot",
         "robot-handovers", "stress", "workflow", "distributed", "world")


def device_name(machine: dict) -> str:
    """The GPU's name where JAX ran on one, else ``CPU <cores> cores (<model>)``."""
    backend = machine.get("jax_backend")
    gpus = [str(g).split(",")[0].split(" (")[0].strip() for g in machine.get("gpus") or []]
    if gpus and backend in (None, "gpu", "cuda", "rocm"):
        names = sorted(set(gpus))
        if len(names) == 1:
            return names[0] if len(gpus) == 1 else f"{len(gpus)}× {names[0]}"
        return " + ".join(names)
    if backend not in (None, "cpu") and machine.get("jax_devices"):
        return str(machine["jax_devices"][0])
    model = str(machine.get("cpu_model", ""))
    model = re.sub(r"\((R|TM|tm)\)|\bCPU\b|\bProcessor\b|@.*$|\b\d+-Core\b", " ", model)
    model = " ".join(model.split())
    cores = machine.get("cpu_count")
    label = f"CPU {cores} cores" if cores else "CPU"
    return f"{label} ({model})" if model else label


# --- reading the results ---------------------------------------------------------------


def load_results(results: Path) -> list[dict]:
    """Every benchmark record (a JSON object with ``benchmark``) under ``results``, with
    its file's name (``_file``) and path (``_path``)."""
    records = []
    for path in sorted(Path(results).glob("*.json")):
        try:
            record = json.loads(path.read_text())
        except (OSError, ValueError) as e:
            print(f"table.py: skipping {path.name}: {e}", file=sys.stderr)
            continue
        if isinstance(record, dict) and isinstance(record.get("benchmark"), str):
            record["_file"], record["_path"] = path.name, str(path)
            records.append(record)
    return records


def _stamp(record: dict) -> tuple[str, str]:
    """What orders records in time: ``created``, then the file name."""
    return str(record.get("created", "")), record.get("_file", "")


def newest(records: Iterable[dict]) -> dict[tuple[str, str], dict]:
    """The newest record (by ``created``, then file name) of each (benchmark, device)."""
    best: dict[tuple[str, str], dict] = {}
    for record in records:
        machine = record.get("machine") if isinstance(record.get("machine"), dict) else {}
        key = (record["benchmark"], device_name(machine))
        if key not in best or _stamp(record) > _stamp(best[key]):
            best[key] = record
    return best


def newest_of(records: Iterable[dict], benchmark: str, gpu: bool) -> dict | None:
    """The newest record of ``benchmark`` measured with JAX on a GPU (``gpu``) or not."""
    chosen = [r for r in records if r["benchmark"] == benchmark
              and (r.get("machine", {}).get("jax_backend") == "gpu") == gpu]
    return max(chosen, key=_stamp, default=None)


class BadResult(Exception):
    """A benchmark record lacks a field the table needs, or holds one in the wrong shape."""


def table_rows(record: dict, part: str) -> list[list[str]]:
    """The cells of the record's ``table[part]`` rows (``headline``: the fields of
    ``HEADLINE``; ``scaling``: those of ``SCALING``), one list per row.

    Raises:
      BadResult: naming the JSON file and the field that is missing or malformed.
    """
    where = f"{record['_file']} ({record['benchmark']} result)"
    table = record.get("table")
    if not isinstance(table, dict) or "error" in table:
        why = ("no field 'table'" if table is None
               else "field 'table' is not an object" if not isinstance(table, dict)
               else f"field 'table' holds its row builder's error ({table['error']})")
        raise BadResult(f"{where}: {why}; the benchmark writes its rows with the record: "
                        f"(re)build them with `python benchmarks/rows.py "
                        f"{record.get('_path', record['_file'])}`")
    rows, fields = table.get(part), {"headline": HEADLINE, "scaling": SCALING}[part]
    if not isinstance(rows, list):
        raise BadResult(f"{where}: field 'table.{part}' is missing or not a list")
    for i, row in enumerate(rows):
        if not isinstance(row, dict):
            raise BadResult(f"{where}: field 'table.{part}[{i}]' is not an object")
        # A misspelt field is an error too: it would otherwise drop its cell.
        for field in (*fields, *sorted(set(row) - set(fields))):
            value = row.get(field)
            problem = ("is missing" if field not in row
                       else f"is none of {', '.join(fields)}" if field not in fields
                       else f"holds {value!r}, not a string" if not isinstance(value, str)
                       else "is empty" if field in REQUIRED and not value.strip() else None)
            if problem:
                raise BadResult(f"{where}: field 'table.{part}[{i}].{field}' {problem}")
    return [[row[field] for field in fields] for row in rows]


# --- the tables ------------------------------------------------------------------------


def _order(key: tuple[str, str]) -> tuple:
    benchmark, device = key
    place = ORDER.index(benchmark) if benchmark in ORDER else len(ORDER)
    return not device.startswith("CPU"), device, place, benchmark


def _newest_in_order(results: Path) -> list[tuple[str, dict]]:
    chosen = newest(load_results(results))
    return [(key[1], chosen[key]) for key in sorted(chosen, key=_order)]


def headline_rows(results: Path) -> list[list[str]]:
    """The headline table's cells, one list per row, from the newest records: device,
    benchmark, figure, jaxintent, peer (with its figure), ratio, floor.

    Raises:
      BadResult: naming the JSON file and the field it lacks (or holds in the wrong shape).
    """
    rows = []
    for device, record in _newest_in_order(results):
        for figure, ours, peer, peer_figure, ratio, floor in table_rows(record, "headline"):
            peer = f"{peer}: {peer_figure}" if peer and peer_figure else peer
            rows.append([device, record["benchmark"], figure, ours, peer, ratio, floor])
    return rows


def scaling_rows(results: Path) -> list[list[str]]:
    """The scaling table's cells: device, benchmark and what, the series.

    Raises:
      BadResult: naming the JSON file and the field it lacks (or holds in the wrong shape).
    """
    return [[device, f"{record['benchmark']}: {what}", series]
            for device, record in _newest_in_order(results)
            for what, series in table_rows(record, "scaling")]


def render(results: Path = RESULTS) -> str:
    """Both tables as Markdown, with the line naming the command that made them."""
    lines = [f"Generated by `{COMMAND}` from the newest JSON of each benchmark and device in "
             "`benchmarks/results/`. Ratio: jaxintent's speed over the peer's (above 1× "
             "jaxintent is faster), both measured in the same process on the same machine; "
             "floor: the share of the device's measured copy bandwidth or dense-matmul rate "
             "jaxintent reached.", ""]
    lines += markdown(["Device", "Benchmark", "Figure", "jaxintent", "Peer", "Ratio", "Floor"],
                      headline_rows(results))
    scaling = scaling_rows(results)
    if scaling:
        lines += ["", "How the figures change with the problem size:", ""]
        lines += markdown(["Device", "Benchmark", "Scaling"], scaling)
    return "\n".join(lines) + "\n"


# --- the README ------------------------------------------------------------------------


class MarkersMissing(Exception):
    """The README lacks a block's markers."""


class Block(NamedTuple):
    """A block of ``benchmarks/README.md`` a script renders (this one's tables,
    ``scaling.py``, ``goals.py``): the text ``render(results)`` returns goes between the
    ``start`` and ``end`` marker lines, each on a line of its own."""

    start: str
    end: str
    render: Callable[[Path], str]
    doc: str      # the script's docstring: its first paragraph describes the command
    what: str     # what the block holds, in messages ("the performance table")
    command: str  # the command that writes the block

    def _split(self, text: str, readme: Path) -> tuple[str, str, str]:
        start, end = text.find(self.start), text.find(self.end)
        if start < 0 or end < start:
            raise MarkersMissing(
                f"{readme} lacks the markers of {self.what}: add a line `{self.start}` and, "
                f"below it, a line `{self.end}` where it belongs, then run `{self.command}`")
        cut = start + len(self.start)
        return text[:cut], text[cut:end], text[end:]

    def _body(self, results: Path) -> str:
        return "\n" + self.render(results).rstrip("\n") + "\n"

    def write_readme(self, readme: Path = README, results: Path = RESULTS) -> bool:
        """Puts the block between the README's markers; returns whether the file changed.

        Raises:
          MarkersMissing: naming the README and the marker lines to add.
          BadResult: naming the JSON file and the field it lacks.
        """
        text = Path(readme).read_text()
        head, _, tail = self._split(text, readme)
        new = head + self._body(results) + tail
        if new != text:
            Path(readme).write_text(new)
        return new != text

    def readme_is_current(self, readme: Path = README, results: Path = RESULTS) -> bool:
        """Whether :meth:`write_readme` would leave the README as it is."""
        _, body, _ = self._split(Path(readme).read_text(), readme)
        return body == self._body(results)

    def main(self, argv: list[str] | None = None) -> int:
        """Print the block, or ``--write-readme``, or ``--check`` (exit 1 if stale); exit 2
        when the README lacks the markers or a result file is malformed."""
        p = argparse.ArgumentParser(description=self.doc.split("\n\n")[0])
        action = p.add_mutually_exclusive_group()
        action.add_argument("--write-readme", action="store_true",
                            help=f"replace {self.what} between the README's markers")
        action.add_argument("--check", action="store_true",
                            help=f"exit 1 if the README's copy of {self.what} is stale")
        p.add_argument("--results", type=Path, default=RESULTS, help="folder of the JSON results")
        p.add_argument("--readme", type=Path, default=README,
                       help="the README to write or check (default: benchmarks/README.md)")
        args = p.parse_args(argv)
        try:
            if args.write_readme:
                changed = self.write_readme(args.readme, args.results)
                print(f"{'updated' if changed else 'unchanged'}: {args.readme}")
            elif args.check:
                if not self.readme_is_current(args.readme, args.results):
                    print(f"{args.readme}: {self.what} differs from the JSON in "
                          f"{args.results}; run `{self.command}`", file=sys.stderr)
                    return 1
                print(f"{args.readme}: {self.what} matches {args.results}")
            else:
                print(self.render(args.results).rstrip("\n"))
        except (MarkersMissing, BadResult) as e:
            print(f"{Path(self.command.split()[1]).name}: {e}", file=sys.stderr)
            return 2
        return 0


BLOCK = Block(START, END, render, __doc__, "the performance table", COMMAND)
write_readme, readme_is_current, main = BLOCK.write_readme, BLOCK.readme_is_current, BLOCK.main


if __name__ == "__main__":
    sys.exit(main())
