"""``jaxintent evaluate OUTPUTS``: every modality subset's metrics on saved outputs, with
95 % bootstrap intervals over the examples."""

from __future__ import annotations

import argparse
import functools
import json
import sys

from jaxintent.commands import _processes

METRICS = ("accuracy", "nll", "entropy_mean", "score_difference_mean", "brier", "ece", "aurc")
# The measures given an interval: the means over examples the main job's report bootstraps
# (pipeline.subset_metrics).
INTERVALS = ("accuracy", "nll", "entropy_mean", "score_difference_mean")
# intervals.RESAMPLES and the seed intervals.bootstrap defaults to, as the main job uses
# them (written out: importing jaxintent.intervals here would start JAX for every command's
# --help; a test holds them equal).
RESAMPLES, SEED = 2000, 0


def configure(parser: argparse.ArgumentParser) -> None:
    parser.description = (
        "Fuse every non-empty subset of the modalities of a classifier-outputs file by the "
        "Independent Opinion Pool (or with --weights) and print each subset's accuracy, "
        "NLL, mean entropy, mean score difference, Brier score, ECE and AURC (area under "
        "the risk-coverage curve by max probability), accumulated over chunks of examples "
        "(jaxintent.evaluate_subsets, which never builds the fused [S, N, K] tensor), with "
        "95 % percentile-bootstrap intervals over the examples of the accuracy, NLL, mean "
        "entropy and mean score difference, as the report of `jaxintent reproduce` gives "
        "them. AURC and the intervals keep S x N per-example values; a bootstrap costs "
        "about --resamples x N operations per measure (--resamples 0: no intervals).")
    parser.add_argument("outputs", help="classifier outputs: a .npz (see "
                        "jaxintent.data.outputs), e.g. runs/default/outputs/clean-episodes.npz "
                        "of `jaxintent reproduce`, or a .csv of your own classifiers' "
                        "probabilities, one row per episode and modality "
                        "(docs/own-classifiers.md)")
    parser.add_argument("--weights", default=None, metavar="M=W,...",
                        help="reliability weights per modality, e.g. speech=0.5 (unnamed "
                        "modalities keep weight 1)")
    parser.add_argument("--resamples", type=int, default=RESAMPLES, metavar="R",
                        help="bootstrap resamples of the examples for the 95 %% intervals "
                        "(default %(default)s, as the main job; 0: no intervals)")
    parser.add_argument("--seed", type=int, default=SEED,
                        help="seed of the bootstrap's resampling (default %(default)s, as "
                        "the main job)")
    parser.add_argument("--chunk", type=int, default=None,
                        help="examples per accumulation step (default: 4096 on CPU, 65536 "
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
    print("\n".join(table(result)))
    return 0


def table(result: dict) -> list[str]:
    """The terminal's lines: a header line, one row per subset, the intervals' legend."""
    bootstrap = result["bootstrap"]
    lines = [f"{result['file']}: {result['examples']} examples, "
             f"{len(result['modalities'])} modalities, {len(result['subsets'])} subsets, "
             f"fused by {result['fusion']} on {result['devices']} device(s) in "
             f"{result['processes']} process(es)"]
    width = max(len(s["subset"]) for s in result["subsets"] + [{"subset": "subset"}])
    shown = ("accuracy", "nll") if bootstrap else ()
    names = {"accuracy": "accuracy", "nll": "NLL", "entropy_mean": "entropy",
             "score_difference_mean": "score-d", "brier": "Brier", "ece": "ECE",
             "aurc": "AURC"}
    cells = []
    for m in METRICS:
        cells.append(f"{names[m]:>8}")
        if m in shown:
            cells.append(f"{'95 % interval':>16}")
    lines.append(f"{'subset':<{width}}  " + "  ".join(cells))
    for row in result["subsets"]:
        cells = []
        for m in METRICS:
            cells.append(f"{row[m]:8.4f}")
            if m in shown:
                ci = row["intervals"][m]
                bounds = f"[{ci['low']:.3f}, {ci['high']:.3f}]"
                cells.append(f"{bounds:>16}")
        lines.append(f"{row['subset']:<{width}}  " + "  ".join(cells))
    if bootstrap:
        lines.append(f"[brackets]: 95 % percentile-bootstrap interval over the "
                     f"{result['examples']} examples ({bootstrap['resamples']} resamples, "
                     f"seed {bootstrap['seed']}; --json has the intervals of the mean "
                     "entropy and score difference too)")
    lines.append("AURC: area under the risk-coverage curve, most probable first by max "
                 "probability")
    return lines


def _evaluate(args: argparse.Namespace) -> dict:
    """Reads this process's rows of the file, evaluates every subset across the run."""
    import jax
    import jax.numpy as jnp
    import numpy as np
    from jax.sharding import Mesh, NamedSharding
    from jax.sharding import PartitionSpec as P

    from jaxintent import distributed, evaluate_subsets_sharded, intervals
    from jaxintent.commands.fuse import parse_weights
    from jaxintent.data.outputs import load_outputs
    from jaxintent.fusion import subset_masks

    if args.chunk is not None and args.chunk < 1:
        raise ValueError(f"--chunk must be ≥ 1, got {args.chunk}")
    if args.resamples < 0:
        raise ValueError(f"--resamples must be ≥ 0, got {args.resamples}")
    outputs = load_outputs(args.outputs)
    weights = parse_weights(args.weights, outputs.modalities)
    mesh = Mesh(np.array(jax.devices()), ("examples",))
    n = outputs.num_examples
    sharding = NamedSharding(mesh, P("examples"))

    def rows(array, dtype):  # this process's rows only
        return distributed.shard_rows(lambda part: array[part].astype(dtype), n, sharding)

    summary = evaluate_subsets_sharded(
        rows(outputs.log_probs, np.float32), rows(outputs.labels, np.int32),
        rows(outputs.mask, bool), None if weights is None else jnp.asarray(weights, jnp.float32),
        mesh=mesh, count=n, chunk=args.chunk,
        per_example=True)
    summary = distributed.gather(summary)
    summary = summary._replace(max_probability=summary.max_probability[:, :n],
                               correct=summary.correct[:, :n])  # no padding rows
    measures = {m: np.asarray(getattr(summary, m)) for m in METRICS if m != "aurc"}
    measures["aurc"] = np.asarray(summary.aurc())
    names, _ = subset_masks(outputs.modalities)
    found = None
    if args.resamples and distributed.is_main():
        values = _per_example(outputs, weights, summary.correct)  # [Q, S, N]
        flat = intervals.bootstrap_rows(values.reshape(-1, n), seed=args.seed,
                                        resamples=args.resamples)
        found = [flat[q * len(names):(q + 1) * len(names)] for q in range(len(INTERVALS))]
    return {
        "file": str(args.outputs), "examples": n, "modalities": list(outputs.modalities),
        "fusion": "independent opinion pool" if weights is None
        else "weighted pool " + ", ".join(f"{m}={w:g}" for m, w in
                                           zip(outputs.modalities, weights, strict=True)),
        "devices": mesh.devices.size, "processes": jax.process_count(),
        "bootstrap": None if found is None else {
            "level": found[0][0].level, "resamples": args.resamples, "seed": args.seed,
            "method": found[0][0].method + ", over the examples"},
        "subsets": [{"subset": "+".join(name),
                     **{m: float(measures[m][s]) for m in METRICS},
                     **({} if found is None else {"intervals": {
                         m: found[q][s].to_json() for q, m in enumerate(INTERVALS)}})}
                    for s, name in enumerate(names)]}


def _per_example(outputs, weights, correct, chunk: int = 4096):
    """[Q, S, N] each example's value of the ``INTERVALS`` measures in every subset:
    correctness (``correct`` [S, N], of ``evaluate_subsets``), NLL, entropy and score
    difference, fused ``chunk`` examples at a time (the [S, N, K] fusion never whole)."""
    import numpy as np

    n = outputs.num_examples
    c = min(chunk, n)
    parts = []
    for start in range(0, n, c):
        # The last chunk ends at N and overlaps the one before: one compiled shape.
        begin = min(start, n - c)
        part = np.asarray(_measure()(np.float32(outputs.log_probs[begin:begin + c]),
                                     outputs.mask[begin:begin + c],
                                     outputs.labels[begin:begin + c], weights))
        parts.append(part[..., start - begin:])
    return np.concatenate([np.asarray(correct, np.float64)[None],
                           np.concatenate(parts, axis=-1)], axis=0)


@functools.cache
def _measure():
    """The jitted [3, S, C] NLL, entropy and score difference of a chunk of examples."""
    import jax
    import jax.numpy as jnp

    from jaxintent import metrics
    from jaxintent.fusion import fuse_subsets

    @jax.jit
    def measure(lp, mask, labels, weights):
        fused = fuse_subsets(lp, mask, weights)                       # [S, C, K]
        y = jnp.broadcast_to(labels, fused.shape[:-1])
        return jnp.stack([metrics.nll_per_example(fused, y), metrics.entropy(fused),
                          metrics.score_difference(fused)])

    return measure
