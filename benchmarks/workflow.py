"""A researcher's workflow, command by command: a first run, then runs that reuse it.

    python benchmarks/workflow.py             # --quick: the default config on a CPU
    python benchmarks/workflow.py --full      # the same commands, on a GPU machine

Runs, each as its own ``jaxintent`` process (so starting Python and JAX counts), with a
fresh world cache (``JAXINTENT_CACHE`` in a temporary folder, so the first run generates
everything):

1. ``jaxintent reproduce`` — the first run: generates the world, trains the four
   classifiers (and saves them), evaluates;
2. ``jaxintent reproduce --classifiers FIRST`` — the same job again: the world from the
   cache, the classifiers reused;
3. ``jaxintent stress --episodes 1000 --backend mujoco --classifiers FIRST`` (``--full``:
   100,000 episodes on MJX) — the stress test on the first run's classifiers.

``workflow-<device>-<stamp>.json`` holds each command's wall time and the stage split
its own results file records (``timing_s``), whether the second run's results equal the
first's (timings and the reuse note aside), and the number of synthesis workers. The
peer of the reused runs is the first run, which computes everything. The record is
rewritten after each command (``"complete": false`` until the last), so a run stopped
at its limit keeps what it measured.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import _common
import _workflow_rows

PRESETS = {"quick": (1000, "mujoco"), "full": (100_000, "mjx")}
# results.json fields that differ between a run and its reuse by design.
REUSE_FIELDS = ("timing_s", "classifiers_from")


def commands(root: Path, episodes: int, backend: str) -> list[tuple[str, list[str], Path]]:
    """``(name, jaxintent arguments, results file)`` of the three runs."""
    first = root / "first"
    return [
        ("first", ["reproduce", "--out", str(first)], first / "results.json"),
        ("reused", ["reproduce", "--classifiers", str(first), "--out", str(root / "reused")],
         root / "reused" / "results.json"),
        ("stress", ["stress", "--episodes", str(episodes), "--backend", backend,
                    "--classifiers", str(first), "--out", str(root / "stress")],
         root / "stress" / "stress.json"),
    ]


def same_results(a: dict, b: dict) -> bool:
    """Whether two ``results.json`` agree in every field but those of ``REUSE_FIELDS``."""
    return all(a[k] == b.get(k) for k in a if k not in REUSE_FIELDS)


def main(argv: list[str] | None = None) -> int:
    p = _common.parser(__doc__)
    p.add_argument("--keep", type=Path, default=None,
                   help="folder for the runs' own files (default: a temporary one)")
    args = p.parse_args(argv)
    episodes, backend = PRESETS[args.preset]
    result = _common.Result(args.out, rows=_workflow_rows.table)
    with tempfile.TemporaryDirectory() as tmp:
        root = args.keep or Path(tmp)
        env = {**os.environ, "JAXINTENT_CACHE": str(root / "cache")}
        runs: list[dict] = []
        head = {"preset": args.preset,
                "workers": os.environ.get("JAXINTENT_WORKERS") or os.cpu_count()}
        for name, arguments, results_file in commands(root, episodes, backend):
            shown = "jaxintent " + " ".join(arguments).replace(str(root) + "/", "")
            print(f"running: {shown}", flush=True)
            start = time.perf_counter()
            code = subprocess.call([sys.executable, "-m", "jaxintent.cli", *arguments,
                                    "--quiet"], env=env)
            wall = time.perf_counter() - start
            run = {"name": name, "command": shown, "wall_s": wall, "exit_code": code}
            if code == 0:
                run["timing_s"] = json.loads(results_file.read_text())["timing_s"]
            runs.append(run)
            print(f"{shown}: {wall:.0f} s (exit status {code})", flush=True)
            result.save("workflow", {**head, "complete": False, "runs": runs})
            if code != 0:
                print(f"workflow.py: `{shown}` failed; partial record {result.path}",
                      file=sys.stderr)
                return 1
        first, reused = (json.loads(f.read_text()) for _, _, f in
                         commands(root, episodes, backend)[:2])
        identical = same_results(first, reused)
    result.save("workflow", {**head, "complete": True, "runs": runs,
                             "reused_results_identical": identical})
    print("reused results identical to the first run's:", identical)
    return 0


if __name__ == "__main__":
    sys.exit(main())
