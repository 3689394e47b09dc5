"""``jaxintent reproduce``: the paper's whole evaluation on the simulated kitchen."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from jaxintent.commands.world import check_out
from jaxintent.config import add_config_arguments


def configure(parser: argparse.ArgumentParser) -> None:
    add_config_arguments(parser, example="speech.epochs=5", scenario=True)
    parser.add_argument("--out", type=Path, default=None,
                        help="output directory (default: runs/<config name>[-<scenario "
                        "name>]); must not exist "
                        "or be empty unless --overwrite")
    parser.add_argument("--overwrite", action="store_true",
                        help="write into an existing, non-empty output directory, replacing "
                        "the files of an earlier run")
    parser.add_argument("--data", type=Path, default=None,
                        help="a dataset directory to use instead of generating the "
                        "simulated kitchen (see README: dataset format)")
    parser.add_argument("--classifiers", type=Path, default=None, metavar="RUN",
                        help="use the classifiers a finished run saved (RUN/classifiers) "
                        "instead of training them, e.g. runs/default; refused, naming the "
                        "differing fields, unless RUN trained them on this run's inputs "
                        "(data, seed, classifier config, code)")
    parser.add_argument("--seeds", type=int, default=1, metavar="N",
                        help="run the main job for N seeds (world, training and test all "
                        "reseeded) and write a summary with 95%% intervals across seeds "
                        "(default: 1)")
    parser.add_argument("--first-seed", type=int, default=None, metavar="S",
                        help="the first of the N seeds (default: the config's seed)")
    parser.add_argument("--quiet", action="store_true", help="no progress display")


def run(args: argparse.Namespace) -> int:
    from jaxintent.apps import reproduce
    from jaxintent.config import load_config
    from jaxintent.world.cache import default_cache

    try:
        if args.scenario is not None and args.data is not None:
            raise ValueError("--scenario: a dataset (--data) carries its own scenario in its "
                             "manifest; import the recordings under the scenario instead "
                             "(jaxintent data import DIR --scenario FILE)")
        config = load_config(args.config, args.overrides, scenario=args.scenario)
    except ValueError as e:
        print(f"jaxintent reproduce: {e}", file=sys.stderr)
        return 1
    if args.seeds < 1:
        print(f"jaxintent reproduce: --seeds must be at least 1, got {args.seeds}",
              file=sys.stderr)
        return 1
    if args.classifiers is not None and args.seeds > 1:
        print("jaxintent reproduce: --classifiers holds the classifiers of one seed; "
              f"--seeds {args.seeds} trains every seed's own (the world cache still "
              "reuses the generated worlds)", file=sys.stderr)
        return 1
    name = Path(str(args.config)).stem
    if args.scenario is not None:
        name = f"{name}-{Path(str(args.scenario)).stem}"
    default = name if args.seeds == 1 else f"{name}-seeds{args.seeds}"
    out = args.out or Path("runs") / default
    cache = default_cache()
    try:
        check_out(out, args.overwrite, "replace its results")
        if args.seeds == 1:
            print(summary(reproduce.run(config, out, data=args.data, progress=not args.quiet,
                                        classifiers=args.classifiers, cache=cache), out))
        else:
            from jaxintent.apps import replicate

            first = config.seed if args.first_seed is None else args.first_seed
            result = replicate.run_seeds(config, out, range(first, first + args.seeds),
                                         data=args.data, progress=not args.quiet,
                                         cache=cache)
            print(f"{out}: {len(result['seeds'])} seeds, {result['timing_s']['total']:.0f} s; "
                  f"summary in {out / 'summary.md'}")
    except ValueError as e:
        print(f"jaxintent reproduce: {e}", file=sys.stderr)
        return 1
    return 0


def summary(results, out) -> str:
    """A few lines for the terminal: the all-modality fusion and the paper's claims, each
    named in words (the report's "Claims" section gives them in full)."""
    full, claims = results.all_fused, results.claims
    violations = (f" ({', '.join(claims.less_uncertain_violations)})"
                  if claims.less_uncertain_violations else "")
    return "\n".join([
        f"{out}: {len(results.labels)} test episodes, {results.timing_s['total']:.0f} s",
        f"  all {full.size} modalities fused: accuracy {full.accuracy:.3f}, mean entropy "
        f"{full.entropy_mean:.3f} nats",
        "  the paper's claims:",
        "    (a) all fused at least as accurate as every single classifier: "
        f"{_holds(claims.all_fused_at_least_as_accurate_as_every_single)}",
        "    (b) all fused the least uncertain subset: "
        f"{_holds(claims.all_fused_least_uncertain)}",
        f"    (c) {claims.combinations_more_accurate_than_every_single} of "
        f"{claims.combinations} combinations more accurate than every single classifier",
        "    (d) every combination less uncertain than each of its members: "
        f"{_holds(claims.every_combination_less_uncertain_than_its_members)}{violations}",
        f"  report: {Path(out) / 'report.md'}"])


def _holds(value: bool) -> str:
    return "holds" if value else "does not hold"
