"""``jaxintent world generate``: write the simulated kitchen dataset to a directory."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from jaxintent.config import add_config_arguments


def configure(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="world_command", metavar="ACTION", required=True)
    gen = sub.add_parser(
        "generate", help="generate the dataset of a config and save it",
        description="Simulate the kitchen of a config (speakers saying keywords and "
        "commands, reaches with robot demonstrations, gaze, object placements, and the "
        "multimodal test and calibration episodes) and save it as a dataset directory "
        "(manifest.json, WAV files, .npz arrays; see README: dataset format). Use it with "
        "--data in jaxintent reproduce, gesture or speech.")
    add_config_arguments(gen, example="world.episodes_per_intention=5")
    gen.add_argument("--seed", type=int, default=None, help="overrides the config's seed")
    gen.add_argument("--out", type=Path, default=Path("data/kitchen"),
                     help="dataset directory (default: data/kitchen); must not exist or be "
                     "empty unless --overwrite")
    gen.add_argument("--overwrite", action="store_true",
                     help="replace an existing dataset directory")
    gen.add_argument("--quiet", action="store_true", help="no progress display")


def run(args: argparse.Namespace) -> int:
    from jaxintent import data, world
    from jaxintent.config import load_config

    try:
        config = load_config(args.config, args.overrides)
        check_out(args.out, args.overwrite, "replace it")
    except ValueError as e:
        print(f"jaxintent world generate: {e}", file=sys.stderr)
        return 1
    t0 = time.perf_counter()
    dataset = world.generate(config, seed=args.seed, progress=not args.quiet)
    t_generate = time.perf_counter() - t0
    # An existing folder is empty here unless --overwrite was given.
    data.save(dataset, args.out, overwrite=args.out.exists())
    t_total = time.perf_counter() - t0
    print(f"wrote {args.out} in {t_total:.1f} s (generation {t_generate:.1f} s, "
          f"saving {t_total - t_generate:.1f} s)")
    print(data.summary(dataset))
    return 0


def check_out(out: Path, overwrite: bool, what: str) -> None:
    """Refuses an output directory that exists and is not empty, unless ``overwrite``; the
    rule of both ``world generate`` and ``reproduce``. ``what`` says what --overwrite does."""
    if out.exists() and not out.is_dir():
        raise ValueError(f"{out}: is a file; expected a directory")
    if out.is_dir() and any(out.iterdir()) and not overwrite:
        raise ValueError(f"{out}: already exists and is not empty (use --overwrite to {what})")
