"""``--processes P``: run a command as P local processes of one multi-process run.

The command is started again, P times, through ``jaxintent.distributed.launch``; each
child joins the run in ``jaxintent.cli.main`` (from the ``JAXINTENT_*`` variables the
launcher sets) and ignores ``--processes``. Under a cluster manager, set those variables
instead and leave ``--processes`` out (see ``jaxintent.distributed``).
"""

from __future__ import annotations

import argparse
import os
import sys

from jaxintent import distributed


def add_arguments(parser: argparse.ArgumentParser, what: str) -> None:
    group = parser.add_argument_group("multi-process runs (see jaxintent.distributed)")
    group.add_argument("--processes", type=int, default=1, metavar="P",
                       help=f"run as P local processes of one JAX multi-process run, {what} "
                       "(default 1: this process alone)")
    group.add_argument("--devices-per-process", type=int, default=None, metavar="D",
                       help="virtual CPU devices per process in a CPU run (default 1)")
    group.add_argument("--process-timeout", type=int, default=distributed.DEFAULT_TIMEOUT_S,
                       metavar="SECONDS",
                       help="how long processes wait for each other to join, and for a "
                       "silent process, before the run fails (default %(default)s)")


def relaunch(args: argparse.Namespace, command: str) -> int | None:
    """Starts the P processes and returns their exit status, or ``None`` where this process
    should run the command itself (P = 1, or it is already one of a run's processes)."""
    for flag, value, minimum in (("--processes", args.processes, 1),
                                 ("--devices-per-process", args.devices_per_process, 1),
                                 ("--process-timeout", args.process_timeout, 1)):
        if value is not None and value < minimum:
            print(f"jaxintent {command}: {flag} must be ≥ {minimum}, got {value}",
                  file=sys.stderr)
            return 2
    inside = distributed.ENV_NUM_PROCESSES in os.environ or distributed.ENV_AUTO in os.environ
    if args.processes == 1 or inside:
        return None
    argv = [sys.executable, "-m", "jaxintent.cli", *args.argv]
    cpu = args.devices_per_process or 1
    return distributed.launch(argv, args.processes, cpu_devices=cpu,
                              timeout_s=args.process_timeout)
