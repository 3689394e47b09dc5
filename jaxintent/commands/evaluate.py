"""``jaxintent evaluate OUTPUTS.npz``: every modality subset's metrics on saved outputs."""

from __future__ import annotations

import argparse
import json
import sys

from jaxintent.commands import _processes

METRICS = ("accuracy", "nll", "entropy_mean", "score_difference_mean", "brier", "ece")


def configure(parser: argparse.ArgumentParser) -> None:
    parser.description = (
        "Fuse every non-empty subset of the modalities of a classifier-outputs file by the "
        "Independent Opinion Pool (or with --weights) and print each subset's accuracy, "
        "NLL, mean entropy, mean score difference, Brier score and ECE, accumulated over "
        "chunks of examples (jaxintent.evaluate_subsets): memory stays small at any N.")
    parser.add_argument("outputs", help="classifier outputs (.npz, see "
                        "jaxintent.data.outputs), e.g. runs/default/outputs/clean-episodes.npz "
                        "of `jaxintent reproduce`")
    parser.add_argument("--weights", default=None, metavar="M=W,...",
                        help="reliability weights per modality, e.g. speech=0.5 (unnamed "
                        "modalities keep weight 1)")
    parser.add_argument("--chunk", type=int, default=None,
                        help="examples per accumulation step (default: 1024 on CPU, 65536 "
                        "on an accelerator)")
    parser.add_argument("--json", action="store_true", help="print the result as JSON")
    _processes.add_arguments(parser, "the examples sharded over every process's devices "
                             "(each process reads its own rows); process 0 prints")


def run(args: argparse.Namespace) -> int:
    launched = _processes.relaunch(args, "evaluate")
    if launched is not None:
        return launched
    from jaxintent import distributed

    try:
        result = _evaluate(args)
    except ValueError as e:
        print(f"jaxintent evaluate: {e}", file=sys.stderr)
        return 1
    if not distributed.is_main():
        return 0
    if args.json:
        print(json.dumps(result, indent=2))
        return 0
    print(f"{args.outputs}: {result['examples']} examples, {len(result['modalities'])} "
          f"modalities, {len(result['subsets'])} subsets, fused by "
          f"{result['fusion']} on {result['devices']} device(s) in "
          f"{result['processes']} process(es)")
    width = max(len(s["subset"]) for s in result["subsets"])
    header = "  ".join(f"{h:>8}" for h in ("accuracy", "NLL", "entropy", "score-d", "Brier",
                                           "ECE"))
    print(f"{'subset':<{width}}  {header}")
    for row in result["subsets"]:
        print(f"{row['subset']:<{width}}  "
              + "  ".join(f"{row[m]:8.4f}" for m in METRICS))
    return 0


def _evaluate(args: argparse.Namespace) -> dict:
    """Reads this process's rows of the file, evaluates every subset across the run."""
    import jax
    import numpy as np
    from jax.sharding import Mesh, NamedSharding
    from jax.sharding import PartitionSpec as P

    from jaxintent import distributed, evaluate_subsets_sharded
    from jaxintent.commands.fuse import parse_weights
    from jaxintent.data.outputs import load_outputs
    from jaxintent.fusion import subset_masks

    if args.chunk is not None and args.chunk < 1:
        raise ValueError(f"--chunk must be ≥ 1, got {args.chunk}")
    outputs = load_outputs(args.outputs)
    weights = parse_weights(args.weights, outputs.modalities)
    mesh = Mesh(np.array(jax.devices()), ("examples",))
    n = outputs.num_examples
    sharding = NamedSharding(mesh, P("examples"))

    def rows(array, dtype):  # this process's rows only
        return distributed.shard_rows(lambda part: array[part].astype(dtype), n, sharding)

    summary = evaluate_subsets_sharded(
        rows(outputs.log_probs, np.float32), rows(outputs.labels, np.int32),
        rows(outputs.mask, bool), None if weights is None else np.float32(weights),
        mesh=mesh, count=n, chunk=args.chunk, per_example=False)
    summary = distributed.gather(summary._replace(max_probability=None, correct=None))
    names, _ = subset_masks(outputs.modalities)
    return {
        "file": str(args.outputs), "examples": n, "modalities": list(outputs.modalities),
        "fusion": "independent opinion pool" if weights is None
        else "weighted pool " + ", ".join(f"{m}={w:g}" for m, w in
                                           zip(outputs.modalities, weights, strict=True)),
        "devices": mesh.devices.size, "processes": jax.process_count(),
        "subsets": [{"subset": "+".join(name),
                     **{m: float(getattr(summary, m)[s]) for m in METRICS}}
                    for s, name in enumerate(names)]}
