"""``jaxintent world generate``: write the simulated kitchen dataset to a directory;
``jaxintent world scenario``: list a scenario's intentions, keywords, locations and objects;
``jaxintent world cache``: where generated world parts are kept, and how much (``--clear``)."""

from __future__ import annotations

import argparse
import json
import os
import shutil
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
    add_config_arguments(gen, example="world.episodes_per_intention=5", scenario=True)
    gen.add_argument("--seed", type=int, default=None, help="overrides the config's seed")
    gen.add_argument("--out", type=Path, default=Path("data/kitchen"),
                     help="dataset directory (default: data/kitchen); must not exist or be "
                     "empty unless --overwrite")
    gen.add_argument("--overwrite", action="store_true",
                     help="replace an existing dataset directory")
    gen.add_argument("--quiet", action="store_true", help="no progress display")
    show = sub.add_parser(
        "scenario", help="list a scenario's intentions, keywords, locations and objects",
        description="Check a config's scenario and print it: the intentions in the order "
        "of every probability vector, with the keyword each command says, the location "
        "of interest and the command templates; the scene objects (the names that rows "
        "of objects/*.csv must use in `jaxintent data import`) and their placement "
        "habits; the unknown words and the scene's geometry. A scenario of your own: "
        "docs/scenarios.md.")
    add_config_arguments(show, example="scenario.table_height=0.8", scenario=True)
    show.add_argument("--json", action="store_true",
                      help="print the scenario as JSON (the form a dataset's manifest holds)")
    cache = sub.add_parser(
        "cache", help="show (or clear) the cache of generated world parts",
        description="Every command that generates the simulated kitchen (reproduce, "
        "stress, world generate) keeps each part it generates (keyword clips, reaches, "
        "gaze, placements, episodes) in a cache folder, under a digest of everything the "
        "part is computed from (seed, scenario, world config, jaxintent's code and "
        "library versions), and takes it from there the next time. The folder is "
        "$JAXINTENT_CACHE, else $XDG_CACHE_HOME/jaxintent or ~/.cache/jaxintent; "
        "JAXINTENT_CACHE=off turns the cache off. It may be moved or deleted at any time; "
        "a damaged entry is regenerated. Beside it, xla/ keeps the commands' compiled XLA "
        "executables (JAX's persistent compilation cache), one folder per CPU kind.")
    cache.add_argument("--clear", action="store_true",
                       help="delete every cached part and compiled executable")


def run(args: argparse.Namespace) -> int:
    if args.world_command == "scenario":
        return _scenario(args)
    if args.world_command == "cache":
        return _cache(args)
    from jaxintent import data, world
    from jaxintent.config import load_config
    from jaxintent.world.cache import default_cache

    try:
        config = load_config(args.config, args.overrides, scenario=args.scenario)
        check_out(args.out, args.overwrite, "replace it")
    except ValueError as e:
        print(f"jaxintent world generate: {e}", file=sys.stderr)
        return 1
    t0 = time.perf_counter()
    dataset = world.generate(config, seed=args.seed, progress=not args.quiet,
                             cache=default_cache())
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


def _cache(args: argparse.Namespace) -> int:
    from jaxintent.world.cache import ENV, WorldCache, default_dir

    root = default_dir()
    if root is None:
        print(f"the world cache is off ({ENV}={os.environ.get(ENV)!r})")
        return 0
    cache = WorldCache(root)
    stats = cache.stats()
    parts = ", ".join(f"{n} {p}" for p, n in sorted(stats.parts.items())) or "nothing"
    print(f"{stats.path}: {stats.entries} cached world part(s), {stats.bytes / 1e6:.1f} MB "
          f"({parts})")
    xla = root / "xla"
    if xla.is_dir():
        size = sum(f.stat().st_size for f in xla.rglob("*") if f.is_file())
        print(f"{xla}: compiled XLA executables of the commands, {size / 1e6:.1f} MB")
    if args.clear:
        print(f"cleared {cache.clear()} part(s)")
        shutil.rmtree(xla, ignore_errors=True)
    return 0


def _scenario(args: argparse.Namespace) -> int:
    from jaxintent.config import load_config
    from jaxintent.scenario import Scenario

    try:
        config = load_config(args.config, args.overrides, scenario=args.scenario)
        if "scenario" not in config:
            raise ValueError(f"config {args.config!r} has no scenario section")
        scenario = Scenario.from_dict(config.scenario.to_dict())
    except ValueError as e:
        print(f"jaxintent world scenario: {e}", file=sys.stderr)
        return 1
    if args.json:
        print(json.dumps(scenario.to_dict(), indent=1))
    else:
        source = args.scenario or f"config {args.config}"
        print(describe(scenario, str(source)))
    return 0


def describe(scenario, source: str) -> str:
    """The scenario as the terminal shows it: every name a recording must use."""
    k, names = scenario.num_intentions, scenario.intention_names
    width = max(len("intention"), *map(len, names))
    kw_width = max(len("keyword"), *map(len, scenario.keywords))
    lines = [f"scenario of {source}: {k} intentions, {len(scenario.objects)} objects",
             "",
             "intentions, in the order of every probability vector (recordings are named",
             "<intention>_<n>.csv, keyword clips <keyword>_<n>.wav):",
             f"  {'#':>2}  {'intention':<{width}}  {'keyword':<{kw_width}}  "
             f"{'location x, y, z (m)':<22}  templates"]
    for i, intention in enumerate(scenario.intentions):
        location = " ".join(f"{v:6.2f}" for v in intention.location)
        templates = " | ".join(intention.templates) if intention.templates else "(shared)"
        lines.append(f"  {i:>2}  {intention.name:<{width}}  {intention.keyword:<{kw_width}}  "
                     f"{location:<22}  {templates}")
    lines += ["",
              "objects (the names rows of objects/*.csv must use: object,x,y,z):",
              "  " + ", ".join(scenario.objects),
              "",
              "habits (probability that each object stands in the working area, per "
              "intention):"]
    col = [max(5, len(o)) for o in scenario.objects]
    lines.append(f"  {'':<{width}}  " + " ".join(f"{o:>{c}}" for o, c in
                                                zip(scenario.objects, col, strict=True)))
    for name, row in zip(names, scenario.habits, strict=True):
        lines.append(f"  {name:<{width}}  " + " ".join(f"{p:>{c}.2f}" for p, c in
                                                      zip(row, col, strict=True)))

    def point(v):
        return "(" + ", ".join(f"{x:.2f}" for x in v) + ")"

    lines += ["",
              "unknown words (in commands, naming no intention): "
              + (", ".join(scenario.unknown_words) or "(none)"),
              "shared command templates: " + (" | ".join(scenario.sentence_templates)
                                              or "(none)"),
              "scene (m, x across the table, y to the person's left, z up):",
              f"  working area centre {point(scenario.working_area_center)}, radius "
              f"{scenario.working_area_radius:.2f}; table top z = {scenario.table_height:.2f}",
              f"  eye {point(scenario.eye_position)}, shoulder "
              f"{point(scenario.shoulder_position)}, wrist at rest {point(scenario.wrist_rest)}",
              f"  robot base {point(scenario.robot_base)}, yaw {scenario.robot_yaw:.2f} rad"]
    return "\n".join(lines)
