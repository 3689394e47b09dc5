"""``jaxintent reliability fit OUTPUTS.npz``: learn fusion reliability from classifier outputs."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from jaxintent.config import add_config_arguments
from jaxintent.reliability import METHODS


def configure(parser: argparse.ArgumentParser) -> None:
    parser.description = (
        "Learn how far to trust each modality when fusing: a weighted log opinion pool "
        "(one weight per modality, or per modality and intention), a Dirichlet fusion "
        "model, or a context-conditioned pool (weights from each observation's quality "
        "signals), fitted on classifier outputs of a calibration split (e.g. "
        "runs/<run>/outputs/mixed-calibration.npz written by `jaxintent reproduce`).")
    actions = parser.add_subparsers(dest="action", metavar="ACTION", required=True)
    fit = actions.add_parser("fit", help="fit reliability parameters and write them as JSON",
                             description="Fit on a saved set of classifier outputs (.npz: "
                             "log_probs [N, M, K], mask [N, M], labels, modalities, "
                             "intentions; see jaxintent.data.outputs) and write the "
                             "parameters, named by modality and intention, as JSON. Load "
                             "them in Python with jaxintent.reliability.load_params.")
    fit.add_argument("outputs", help="classifier outputs of the calibration split (.npz)")
    fit.add_argument("--method", choices=METHODS, default="weighted",
                     help="weighted log opinion pool (default), Dirichlet fusion model, or "
                     "context-conditioned pool (needs quality signals in OUTPUTS)")
    fit.add_argument("--out", type=Path, default=None,
                     help="parameter file to write (default: beside OUTPUTS, named "
                     "<OUTPUTS stem>-<method>.json)")
    add_config_arguments(fit, example="reliability.weights=modality_intention")


def run(args: argparse.Namespace) -> int:
    import jax.numpy as jnp
    import numpy as np

    from jaxintent import metrics, reliability
    from jaxintent.config import load_config
    from jaxintent.data.outputs import load_outputs
    from jaxintent.fusion import fuse

    try:
        config = load_config(args.config, args.overrides)
        if "reliability" not in config:
            raise ValueError(f"config {args.config!r} has no `reliability` section")
        outputs = load_outputs(args.outputs)
        if args.method == "context" and outputs.quality is None:
            raise ValueError(f"{args.outputs}: holds no quality signals (keys 'quality', "
                             "'quality_names'), which --method context learns from")
        params = reliability.fit_method(args.method, outputs.log_probs, outputs.mask,
                                        outputs.labels, config.reliability,
                                        quality=outputs.quality)
    except ValueError as e:
        print(f"jaxintent reliability fit: {e}", file=sys.stderr)
        return 1
    lp, mask = jnp.asarray(outputs.log_probs, jnp.float32), jnp.asarray(outputs.mask)
    labels = jnp.asarray(outputs.labels)
    quality = None if outputs.quality is None else jnp.asarray(outputs.quality)
    nll = {"iop": float(metrics.nll(fuse(lp, mask), labels)),
           args.method: float(metrics.nll(reliability.fuse_learned(params, lp, mask,
                                                                   quality=quality), labels))}
    source = Path(args.outputs)
    out = args.out or source.with_name(f"{source.stem}-{args.method}.json")
    path = reliability.save_params(
        params, out, modalities=outputs.modalities, intentions=outputs.intentions,
        quality_names=outputs.quality_names if args.method == "context" else None,
        fit={"outputs": str(source), "examples": outputs.num_examples,
             "config": config.reliability.to_dict(), "calibration_nll": nll})
    print(f"fitted the {args.method} model on {outputs.num_examples} examples of "
          f"{source}")
    print(f"calibration NLL (in-sample): IOP {nll['iop']:.4f}, {args.method} "
          f"{nll[args.method]:.4f} nats")
    if isinstance(params, reliability.WeightedPoolParams):
        weights = np.asarray(params.weights)
        if weights.ndim == 1:
            effective = weights / float(params.temperature)
            for name, w in zip(outputs.modalities, effective, strict=True):
                print(f"  {name:<10} weight {w:.4f}")
            flag = ",".join(f"{n}={w:.4g}" for n, w in zip(outputs.modalities, effective,
                                                            strict=True))
            print(f"use with: jaxintent fuse FILE --weights {flag}")
    if isinstance(params, reliability.ContextPoolParams):
        _print_context(params, outputs)
    print(f"wrote {path}")
    quality = " --quality MODALITY.SIGNAL=VALUE,..." if args.method == "context" else ""
    print(f"use with: jaxintent fuse FILE --params {path}{quality}, or jaxintent stress "
          f"--set stress.reliability={path}")
    return 0


def _print_context(params, outputs) -> None:
    """Each modality's weight at its average signals, and the weight's slope per signal."""
    import numpy as np

    from jaxintent.reliability import positive

    bias, kernel = np.asarray(params.raw_bias), np.asarray(params.kernel)
    scale = np.asarray(params.scale)
    for i, name in enumerate(outputs.modalities):
        slopes = ", ".join(f"{s} {kernel[i, c] / scale[i, c]:+.3g}/unit"
                           for c, s in enumerate(outputs.quality_names[i]))
        print(f"  {name:<10} weight {float(positive(bias[i])):.4f} at its mean signals"
              + (f"; logit slope {slopes}" if slopes else ""))
