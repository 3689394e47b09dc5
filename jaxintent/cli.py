"""The ``jaxintent`` command.

Each subcommand lives in ``jaxintent/commands/<name>.py`` and defines
``configure(parser)`` (its arguments) and ``run(args) -> int`` (its exit status), and
may define ``prepare(args)``, called before JAX starts (and before a multi-process run's
process joins it, which fixes XLA's flags).
A subcommand whose module is not part of this installation says so and exits with
status 2 instead of pretending to work.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import sys
from collections.abc import Sequence

# name -> (module, one-line help). The order is the order of `jaxintent --help`.
SUBCOMMANDS: dict[str, tuple[str, str]] = {
    "reproduce": ("jaxintent.commands.reproduce",
                  "train all four classifiers, fuse all 15 subsets, report against the paper"),
    "fuse": ("jaxintent.commands.fuse",
             "fuse per-modality distributions from a JSON or CSV file"),
    "evaluate": ("jaxintent.commands.evaluate",
                 "every modality subset's metrics on saved classifier outputs"),
    "world": ("jaxintent.commands.world",
              "generate the simulated kitchen dataset; list a scenario's names"),
    "data": ("jaxintent.commands.data",
             "import your own recordings (folders of WAV and CSV files) as a dataset"),
    "speech": ("jaxintent.commands.speech", "train the keyword spotter / classify a sentence"),
    "gesture": ("jaxintent.commands.gesture", "plot the learned interaction primitives"),
    "reliability": ("jaxintent.commands.reliability", "learn fusion reliability weights"),
    "stress": ("jaxintent.commands.stress", "batch-simulate gated robot handovers"),
    "online": ("jaxintent.commands.online",
               "replay a test episode's streaming posterior as the reach goes on"),
}
NOT_AVAILABLE = 2


def _load(module: str):
    try:
        return importlib.import_module(module)
    except ModuleNotFoundError as e:
        if e.name != module:
            raise
        return None


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="jaxintent", description="Multimodal intention recognition for human-robot "
        "interaction: speech, gestures, gaze and scene objects fused by the Independent "
        "Opinion Pool.")
    from jaxintent import __version__

    parser.add_argument("--version", action="version", version=f"jaxintent {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (module_name, help_text) in SUBCOMMANDS.items():
        module = _load(module_name)
        p = sub.add_parser(name, help=help_text if module else f"(not available) {help_text}",
                           description=help_text)
        if module is None:
            p.set_defaults(_run=_not_available(name), _accepts_anything=True)
        else:
            module.configure(p)
            p.set_defaults(_run=module.run, _prepare=getattr(module, "prepare", None))
    return parser


def _not_available(name: str):
    def run(args) -> int:
        print(f"jaxintent {name}: not available in this version of jaxintent.",
              file=sys.stderr)
        return NOT_AVAILABLE

    return run


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args, unknown = parser.parse_known_args(argv)
    if unknown and not getattr(args, "_accepts_anything", False):
        parser.error(f"unrecognized arguments: {' '.join(unknown)}")
    if args.command is None:
        parser.print_help()
        return 1
    args.argv = list(sys.argv[1:] if argv is None else argv)  # for --processes
    if getattr(args, "_prepare", None) is not None:
        args._prepare(args)  # what must precede JAX's start (XLA flags)
    from jaxintent import distributed

    try:  # a process of a multi-process run joins it before JAX starts
        runtime = distributed.initialize_from_env()
    except (ValueError, RuntimeError) as e:
        print(f"jaxintent {args.command}: {e}", file=sys.stderr)
        return 1
    _log_to_stderr(quiet=bool(getattr(args, "quiet", False)), runtime=runtime)
    from jaxintent.commands import _compilation

    _compilation.enable()
    with distributed.fail_fast():
        code = int(args._run(args) or 0)
    if code and runtime is not None:
        distributed.end_now(code)
    return code


def _log_to_stderr(*, quiet: bool, runtime=None) -> None:
    """The library's messages (the ``jaxintent`` logger) as ``[jaxintent] ...`` lines on
    stderr (``[jaxintent 1/4] ...`` in process 1 of a 4-process run); ``--quiet`` keeps
    only warnings. Set once per process: the library itself never configures logging (a
    notebook's handlers stay as they are)."""
    logger = logging.getLogger("jaxintent")
    logger.setLevel(logging.WARNING if quiet else logging.INFO)
    prefix = ("jaxintent" if runtime is None
              else f"jaxintent {runtime.process_id}/{runtime.num_processes}")
    handler = next((h for h in logger.handlers if isinstance(h, _Stderr)), None)
    if handler is None:
        handler = _Stderr()
        logger.addHandler(handler)
    handler.setFormatter(logging.Formatter(f"[{prefix}] %(message)s"))


class _Stderr(logging.StreamHandler):
    """Writes to whatever ``sys.stderr`` is at the time (pytest swaps it per test)."""

    @property
    def stream(self):
        return sys.stderr

    @stream.setter
    def stream(self, value):
        del value


if __name__ == "__main__":
    sys.exit(main())
