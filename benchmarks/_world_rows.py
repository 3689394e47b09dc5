"""The table rows of ``world.py``'s records: a whole world generated with parallel speech
synthesis against the serial generation. Standard library only; ``table(record)`` is
what the script writes under the record's ``table`` key.
"""

from __future__ import annotations

import _format as fmt


def table(record: dict) -> dict[str, list]:
    """The headline and scaling rows of a ``world`` record."""
    rows = sorted(record["rows"], key=lambda r: r["workers"])
    serial = next((r for r in rows if r["workers"] == 1), None)
    if serial is None or len(rows) < 2:
        return {"headline": [], "scaling": []}
    best = min(rows, key=lambda r: r["seconds"])
    what = f"`world.generate`, `{record['config']}` config, {best['workers']} workers"
    return {"headline": [fmt.row(what, fmt.seconds(best["seconds"]), "serial (1 worker)",
                                 fmt.seconds(serial["seconds"]),
                                 fmt.ratio(serial["seconds"] / best["seconds"]))],
            "scaling": fmt.scaling("wall time (× serial)",
                                   [(str(r["workers"]), f"{fmt.seconds(r['seconds'])} "
                                     f"({fmt.ratio(serial['seconds'] / r['seconds'])})")
                                    for r in rows], "workers")}
