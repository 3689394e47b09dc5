"""Renders the performance goals of ``benchmarks/README.md``, each as measured, from
``benchmarks/results/``.

    python benchmarks/goals.py                 # print the goals and their verdicts
    python benchmarks/goals.py --write-readme  # put them between benchmarks/README.md's markers
    python benchmarks/goals.py --check         # exit 1 if its block is stale

Each goal names the benchmark whose newest record (on a CPU or on a GPU, as the goal
says) measures it, the figure read from that record, the target, and the verdict: met,
or missed by the factor between target and measurement. A goal with no record on such a
device yet says so; none is asserted in a test (timings are not tests). A record lacking a
field a goal reads, or holding one in the wrong shape, is an error naming the file and the
field (exit status 2). Standard library only.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from pathlib import Path
from typing import NamedTuple

import _format as fmt
import table

START = "<!-- performance goals: start -->"
END = "<!-- performance goals: end -->"
COMMAND = "python benchmarks/goals.py --write-readme"


class Goal(NamedTuple):
    """One target: ``measure(record)`` reads (figure, value) pairs from the benchmark's
    newest record on a GPU (``gpu``) or a CPU; each pair is judged against ``target``."""

    what: str
    benchmark: str
    gpu: bool
    target: float
    show: Callable[[float], str]        # a value (and the target) as text
    measure: Callable[[dict], list[tuple[str, float]]]
    at_most: bool = False               # True: the value must not exceed the target


def _evaluate_cpu(record):
    return [(f"N={fmt.count(r['n'])}", r["ratio_vs_numpy"])
            for r in record.get("evaluate_rows") or [] if r["n"] == 10**6]


def _evaluate_gpu(record):
    """The default chunk's share and, where the chunk sweep found a better chunk, its best."""
    def at(r, label):
        return (f"N={fmt.count(r['n'])}, chunk {r['chunk']:,} ({label})",
                r["fraction_of_copy_bandwidth"])

    default = record.get("evaluate_large") or {}
    rows = [at(default, "the default")] if "fraction_of_copy_bandwidth" in default else []
    sweep = [r for r in record.get("evaluate_chunk_sweep") or []
             if "fraction_of_copy_bandwidth" in r]
    best = max(sweep, key=lambda r: r["fraction_of_copy_bandwidth"], default=None)
    if best is not None and best["chunk"] != default.get("chunk") and (
            best["fraction_of_copy_bandwidth"] > default.get("fraction_of_copy_bandwidth", 0)):
        rows.append(at(best, "the sweep's best"))
    return rows


def _handovers(record):
    return [(f"{record['episodes']:,} episodes", record["simulate_s"])]


def _gesture(record):
    best = max(record["conditioning"], key=lambda r: r["jax_trajectories_per_s"])
    return [(f"N={fmt.count(best['n'])}", best["jax_trajectories_per_s"])]


def _speech(record):
    return [(f"`{r['model']}`, batch {r['batch']}", r["ratio_vs_best_torch"])
            for r in sorted(record["inference"], key=lambda r: (r["model"], r["batch"]))
            if r["batch"] in (1, 256) and r.get("ratio_vs_best_torch") is not None]


def _training(record):
    return [(f"`{r['model']}`, batch {r['batch']}", r["ratio_vs_best_torch"])
            for r in sorted(record["training"], key=lambda r: (r["model"], r["batch"]))
            if r.get("ratio_vs_best_torch") is not None]


def _workflow(name):
    def measure(record):
        return [(f"`{r['command']}`", r["wall_s"]) for r in record["runs"]
                if r["name"] == name and r.get("exit_code") == 0]
    return measure


def _percent(x):
    return fmt.percent(x, "copy bandwidth")


GOALS = (
    Goal("`evaluate_subsets` over its numpy peer, on a CPU", "fusion", False, 10.0,
         fmt.ratio, _evaluate_cpu),
    Goal("`evaluate_subsets`, share of the GPU's copy bandwidth", "fusion", True, 0.5,
         _percent, _evaluate_gpu),
    Goal("MJX env-steps/s on one GPU", "robot", True, 1e7,
         lambda x: fmt.rate(x, "env-steps"),
         lambda r: [("best batch", r["best_env_steps_per_s"]["mjx"])]),
    Goal("MJX over `mujoco.rollout` on all of that machine's CPU cores", "robot", True, 10.0,
         fmt.ratio, lambda r: [("best over best", r["mjx_over_rollout"])]),
    Goal("10^5 handovers simulated (compilation apart)", "robot-handovers", True, 60.0,
         fmt.seconds, _handovers, at_most=True),
    Goal("gesture conditioning", "gesture", True, 1e6, lambda x: fmt.rate(x, "traj"),
         _gesture),
    Goal("keyword-spotting inference over PyTorch's best (eager or `torch.compile`)",
         "speech", True, 1.0, fmt.ratio, _speech),
    Goal("keyword-spotter training step over PyTorch's best, on a CPU", "speech", False,
         1.0, fmt.ratio, _training),
    Goal("`jaxintent reproduce`, first run, on a CPU", "workflow", False, 180.0,
         fmt.seconds, _workflow("first"), at_most=True),
    Goal("`jaxintent reproduce` reusing the world and classifiers, on a CPU", "workflow",
         False, 60.0, fmt.seconds, _workflow("reused"), at_most=True),
    Goal("`jaxintent stress` (1,000 episodes, MuJoCo C) after a `reproduce`, on a CPU",
         "workflow", False, 90.0, fmt.seconds, _workflow("stress"), at_most=True),
)


# What a field held in the wrong shape raises while a goal reads it.
MALFORMED = (TypeError, ValueError, IndexError, ZeroDivisionError, AttributeError)


def measured(goal: Goal, record: dict) -> list[tuple[str, float]]:
    """``goal.measure(record)``, with a missing or malformed field reported by file and key.

    Raises:
      table.BadResult: naming the JSON file and the field.
    """
    where = f"{record['_file']} ({record['benchmark']} result)"
    try:
        return goal.measure(record)
    except KeyError as e:
        raise table.BadResult(f"{where}: no field {e.args[0]!r}; a field renamed in the "
                              "benchmark must be renamed in benchmarks/goals.py too") from None
    except MALFORMED as e:
        raise table.BadResult(f"{where}: a field has the wrong shape: {type(e).__name__}: "
                              f"{e}") from None


def verdict(goal: Goal, value: float) -> str:
    """"met", or "missed: N× short" (N: how far the value is from the target)."""
    met = value <= goal.target if goal.at_most else value >= goal.target
    if met:
        return "met"
    factor = value / goal.target if goal.at_most else goal.target / value
    return f"missed ({factor:.3g}× short)" if value > 0 else "missed"


def rows(results: Path = table.RESULTS) -> list[list[str]]:
    """One row per judged figure: goal, device, figure, measured, target, verdict."""
    records = table.load_results(results)
    out = []
    for goal in GOALS:
        record = table.newest_of(records, goal.benchmark, goal.gpu)
        target = ("≤ " if goal.at_most else "≥ ") + goal.show(goal.target)
        found = measured(goal, record) if record is not None else []
        if not found:
            out.append([goal.what, "GPU" if goal.gpu else "CPU", "", "not measured yet",
                        target, f"no `{goal.benchmark}` result measures it"])
        for figure, value in found:
            out.append([goal.what, table.device_name(record["machine"]), figure,
                        goal.show(value), target, verdict(goal, value)])
    return out


def render(results: Path = table.RESULTS) -> str:
    lines = [f"<!-- rendered by `{COMMAND}` from benchmarks/results/ -->",
             "Each goal against the newest result that measures it (both sides of a "
             "ratio measured in the same process); \"short\": how far the figure is from "
             "the target.", ""]
    lines += fmt.markdown(["Goal", "Device", "At", "Measured", "Target", "Verdict"],
                             rows(results))
    return "\n".join(lines)


BLOCK = table.Block(START, END, render, __doc__, "the goals table", COMMAND)
main = BLOCK.main


if __name__ == "__main__":
    sys.exit(main())
