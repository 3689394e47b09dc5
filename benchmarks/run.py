"""Runs every benchmark script with one size preset and records the run.

    python benchmarks/run.py --quick            # this 2-core machine
    python benchmarks/run.py --full             # a GPU machine
    python benchmarks/run.py --quick --only fusion online svm

Each script measures jaxintent side by side with its peer and writes its own JSON (with
the machine's description) under ``benchmarks/results/``; this runner adds one
``run-<device>-<stamp>.json`` naming the files of the run, each script's exit status and
wall time, and the machine. ``python benchmarks/table.py --write-readme`` then renders the
performance table of ``benchmarks/README.md`` from the newest results.
"""

from __future__ import annotations

import datetime
import json
import math
import subprocess
import sys
import time
from pathlib import Path

import _common

HERE = Path(__file__).resolve().parent
SCRIPTS = ("fusion", "online", "svm", "gesture", "speech", "robot", "distributed", "stress",
           "world", "workflow")
# Scripts that plan their work by ``--budget SECONDS`` (robot: the whole run; speech: no
# torch.compile predicted to end past it; svm: no scikit-learn fit predicted to take more
# than half of what is left): given a --timeout, they get it less a margin for starting
# Python and JAX and writing the JSON, so that they end on their own, with what fits,
# rather than being stopped midway.
BUDGETED = ("robot", "speech", "svm")


def budget_for(limit: float) -> float:
    """The ``--budget`` a budgeted script gets under a ``limit`` second timeout: 10 % or
    10 s less, whichever is more, but at least half."""
    return limit - min(max(10.0, 0.1 * limit), 0.5 * limit)


def command(name: str, preset: str, out: Path, limit: float | None) -> list[str]:
    """The command line that runs benchmark ``name`` under an optional timeout."""
    cmd = [sys.executable, str(HERE / f"{name}.py"), f"--{preset}", "--out", str(out)]
    if limit is not None and name in BUDGETED:
        cmd += ["--budget", f"{budget_for(limit):.0f}"]
    return cmd


def parse_timeouts(p, items: list[str]) -> dict[str, float]:
    """``--timeout`` items ``NAME=SECONDS`` as a dict; a bad item is a usage error."""
    limits = {}
    for item in items:
        name, _, value = item.partition("=")
        try:
            seconds = float(value)
        except ValueError:
            seconds = None
        if name not in SCRIPTS or seconds is None or not 0 < seconds < math.inf:
            p.error(f"--timeout {item!r}: expected NAME=SECONDS with NAME one of "
                    f"{', '.join(SCRIPTS)} and SECONDS a positive, finite number")
        limits[name] = seconds
    return limits


def main():
    p = _common.parser(__doc__)
    p.add_argument("--only", nargs="+", choices=SCRIPTS, default=list(SCRIPTS),
                   help="run only these benchmarks, in this order")
    p.add_argument("--timeout", nargs="+", default=[], metavar="NAME=SECONDS",
                   help="stop a benchmark after this many seconds, e.g. robot=300 (robot, "
                        "speech and svm also plan their work by it: see BUDGETED)")
    args = p.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    limits = parse_timeouts(p, args.timeout)
    runs = []
    for name in args.only:
        before = set(args.out.glob(f"{name}-*.json"))
        cmd = command(name, args.preset, args.out, limits.get(name))
        print(f"=== {name}: {' '.join(cmd)}", flush=True)
        t0 = time.perf_counter()
        try:
            code = subprocess.call(cmd, timeout=limits.get(name))
        except subprocess.TimeoutExpired:
            code = "timeout"
        wall = time.perf_counter() - t0
        written = sorted(str(f.relative_to(args.out)) for f in
                         set(args.out.glob(f"{name}-*.json")) - before)
        runs.append({"benchmark": name, "exit_code": code, "wall_s": round(wall, 1),
                     "results": written})
        print(f"=== {name}: exit {code} in {wall:.0f} s -> {written}", flush=True)
    stamp = datetime.datetime.now(datetime.UTC).strftime("%Y%m%dT%H%M%SZ")
    path = args.out / f"run-{_common.device_tag()}-{stamp}.json"
    path.write_text(json.dumps({"preset": args.preset, "created": stamp,
                                "machine": _common.machine(), "runs": runs}, indent=2) + "\n")
    print(f"wrote {path}")
    failed = [r["benchmark"] for r in runs if r["exit_code"] != 0]
    if failed:
        print(f"failed: {failed}", file=sys.stderr)
        sys.exit(1)


if __name__ == "__main__":
    main()
