"""The table rows of ``workflow.py``'s records: a first ``jaxintent reproduce`` and the
commands that reuse its world and classifiers, each with its wall time split by stage. The
peer of a reused run is the first run. Standard library only; ``table(record)`` is what
the script writes under the record's ``table`` key.
"""

from __future__ import annotations

import _format as fmt

SHOWN_STAGES = 4  # the longest stages of a run, named in its row


def table(record: dict) -> dict[str, list]:
    """One headline row per finished command."""
    runs = [r for r in record["runs"] if r.get("exit_code") == 0]
    first = next((r for r in runs if r["name"] == "first"), None)
    rows = []
    for run in runs:
        stages = sorted(((k, v) for k, v in run["timing_s"].items() if k != "total"),
                        key=lambda kv: -kv[1])[:SHOWN_STAGES]
        figure = (f"{fmt.seconds(run['wall_s'])} ("
                  + ", ".join(f"{k} {fmt.seconds(v)}" for k, v in stages) + ")")
        if run is first or first is None:
            rows.append(fmt.row(f"`{run['command']}`, first run, cold cache", figure))
        else:
            rows.append(fmt.row(f"`{run['command']}`", figure, "the first run",
                                fmt.seconds(first["wall_s"]),
                                fmt.ratio(first["wall_s"] / run["wall_s"])))
    return {"headline": rows, "scaling": []}
