"""``jaxintent stress``: batch-simulate gated robot handovers (see jaxintent.apps.stress)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from jaxintent.commands import _processes
from jaxintent.config import add_config_arguments


def configure(parser: argparse.ArgumentParser) -> None:
    add_config_arguments(parser, default="stress", example="stress.draws.dropout=0.2")
    parser.add_argument("--episodes", type=int, default=None,
                        help="handover episodes (default: the config's stress.episodes)")
    parser.add_argument("--backend", choices=("mujoco", "mjx"), default=None,
                        help="simulator: MuJoCo C on CPU threads or MJX on JAX devices "
                        "(default: the config's stress.simulation.backend)")
    parser.add_argument("--gate", choices=("fixed", "risk"), default=None,
                        help="the deployed gate: the config's fixed threshold, or the "
                        "risk-controlling (Learn-then-Test) threshold for --alpha chosen on "
                        "calibration episodes (default: the config's gate.deploy)")
    parser.add_argument("--alpha", type=float, default=None,
                        help="target wrong-decision rate of --gate risk (default: the "
                        "config's gate.alpha)")
    parser.add_argument("--replicates", type=int, default=None, metavar="N",
                        help="replicates of fresh calibration and test pools (and voice "
                        "splits), to count how often the test risk exceeds alpha (default: "
                        "the config's stress.replicates)")
    parser.add_argument("--anticipate", action="store_true",
                        help="also let the robot commit before the person has finished, "
                        "even before they move, when the streaming fused posterior passes "
                        "an early gate chosen on calibration episodes (stress.json's "
                        "'anticipation', anticipation.png)")
    parser.add_argument("--classifiers", type=Path, default=None, metavar="RUN",
                        help="use the classifiers a finished run saved (RUN/classifiers), "
                        "e.g. runs/default after `jaxintent reproduce`, instead of "
                        "generating a world and training them; refused, naming the "
                        "differing fields, unless RUN trained them on this run's inputs")
    parser.add_argument("--out", type=Path, default=None,
                        help="output directory (default: runs/stress-<backend>)")
    parser.add_argument("--quiet", action="store_true", help="no progress display")
    _processes.add_arguments(parser, "the MJX handovers sharded over every process's "
                             "devices (with --backend mjx), the rest computed by each; "
                             "process 0 writes the files")


def prepare(args: argparse.Namespace) -> None:
    from jaxintent.robot.backends import use_fast_cpu_xla

    use_fast_cpu_xla()  # before JAX starts, even before a process joins a run


def run(args: argparse.Namespace) -> int:
    launched = _processes.relaunch(args, "stress")
    if launched is not None:
        return launched
    prepare(args)  # for callers of run() alone; a no-op once the flag is set
    from jaxintent import distributed
    from jaxintent.apps import stress
    from jaxintent.config import load_config
    from jaxintent.world.cache import default_cache

    overrides = list(args.overrides)
    if args.episodes is not None:
        overrides.append(f"stress.episodes={args.episodes}")
    if args.backend is not None:
        overrides.append(f"stress.simulation.backend={args.backend}")
    if args.anticipate:
        overrides.append("stress.anticipation.enabled=True")
    for flag, field in ((args.gate, "gate.deploy"), (args.alpha, "gate.alpha"),
                        (args.replicates, "stress.replicates")):
        if flag is not None:
            overrides.append(f"{field}={flag}")
    try:
        config = load_config(args.config, overrides)
        backend = (config.stress.simulation.backend if "stress" in config
                   and "simulation" in config.stress else "mujoco")
        out = args.out or Path("runs") / f"stress-{backend}"
        if backend != "mjx" and distributed.is_main() and distributed.process_count() > 1:
            print("jaxintent stress: only --backend mjx spans processes; with "
                  f"{backend!r} every process simulates every handover", file=sys.stderr)
        results = stress.run(config, out, progress=not args.quiet and distributed.is_main(),
                             classifiers=args.classifiers, cache=default_cache())
    except ValueError as e:
        print(f"jaxintent stress: {e}", file=sys.stderr)
        return 1
    if distributed.is_main():
        print(stress.summary(results, out))
    return 0
