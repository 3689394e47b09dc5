"""``jaxintent reliability fit OUTPUTS.npz``: learn fusion reliability from classifier outputs."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from jaxintent.config import add_config_arguments


def configure(parser: argparse.ArgumentParser) -> None:
    from jaxintent.reliability import registry

    parser.description = (
        "Learn how far to trust each modality when fusing: a weighted log opinion pool "
        "(one weight per modality, or per modality and intention), a Dirichlet fusion "
        "model, a context-conditioned pool (weights from each observation's quality "
        "signals), or any fusion model registered in jaxintent.reliability.registry, "
        "fitted on classifier outputs of a calibration split (e.g. "
        "runs/<run>/outputs/mixed-calibration.npz written by `jaxintent reproduce`). Each "
        "model's prior scale is chosen by cross-validation on that split, the IOP the "
        "tightest candidate.")
    actions = parser.add_subparsers(dest="action", metavar="ACTION", required=True)
    fit = actions.add_parser("fit", help="fit reliability parameters and write them as JSON",
                             description="Fit on a saved set of classifier outputs (.npz: "
                             "log_probs [N, M, K], mask [N, M], labels, modalities, "
                             "intentions; see jaxintent.data.outputs; or a .csv of your own "
                             "classifiers' probabilities, one row per episode and modality, "
                             "see docs/own-classifiers.md) and write the parameters, named "
                             "by modality and intention, as JSON. Load them in Python with "
                             "jaxintent.reliability.load.")
    fit.add_argument("outputs", help="classifier outputs of the calibration split (.npz or "
                     ".csv)")
    methods = registry.learned()
    fit.add_argument("--method", choices=methods, default="weighted",
                     help="; ".join(f"{registry.get(m).name}: {registry.get(m).description}"
                                    for m in methods) + " (default: weighted)")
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

    try:
        config = load_config(args.config, args.overrides)
        if "reliability" not in config:
            raise ValueError(f"config {args.config!r} has no `reliability` section")
        outputs = load_outputs(args.outputs)
        fusion, record = reliability.fit(args.method, outputs, config=config.reliability)
    except ValueError as e:
        print(f"jaxintent reliability fit: {e}", file=sys.stderr)
        return 1
    lp, mask = jnp.asarray(outputs.log_probs, jnp.float32), jnp.asarray(outputs.mask)
    labels = jnp.asarray(outputs.labels)
    quality = None if outputs.quality is None else jnp.asarray(outputs.quality)
    nll = {"iop": float(metrics.nll(reliability.iop().fuse(lp, mask), labels)),
           args.method: float(metrics.nll(fusion.fuse(lp, mask, quality), labels))}
    source = Path(args.outputs)
    out = args.out or source.with_name(f"{source.stem}-{args.method}.json")
    path = reliability.save(fusion, out, record={
        "outputs": str(source), "examples": outputs.num_examples,
        "config": config.reliability.to_dict(), "calibration_nll": nll, "selection": record})
    print(f"fitted the {args.method} model ({fusion.model.description}) on "
          f"{outputs.num_examples} examples of {source}")
    _print_selection(record)
    print(f"calibration NLL (in-sample): IOP {nll['iop']:.4f}, {args.method} "
          f"{nll[args.method]:.4f} nats")
    weights = None if fusion.model.needs_quality else fusion.weights()
    if weights is not None:
        effective = np.asarray(weights)
        for name, w in zip(outputs.modalities, effective, strict=True):
            print(f"  {name:<10} weight {w:.4f}")
        flag = ",".join(f"{n}={w:.4g}" for n, w in zip(outputs.modalities, effective,
                                                        strict=True))
        print(f"use with: jaxintent fuse FILE --weights {flag}")
    if fusion.model.describe is not None:
        assert fusion.names is not None  # a fit names its parameters by the outputs' axes
        for line in fusion.model.describe(fusion.params, fusion.names):
            print(line)
    print(f"wrote {path}")
    quality_flag = " --quality MODALITY.SIGNAL=VALUE,..." if fusion.model.needs_quality else ""
    print(f"use with: jaxintent fuse FILE --params {path}{quality_flag}, or jaxintent stress "
          f"--set stress.fusion.file={path}")
    return 0


def _print_selection(record: dict) -> None:
    """The cross-validated choice of the prior scale, when the model made one."""
    if not record or "held_out_nll" not in record:
        return
    scores = ", ".join(f"{label} {nll:.4f}" for label, nll in record["held_out_nll"].items())
    chosen = "the IOP" if record["falls_back_to_iop"] else f"{record['parameter']} = " \
        f"{record['chosen']:g}"
    print(f"{record['folds']}-fold cross-validation on the calibration split (held-out NLL: "
          f"{scores}): {chosen}"
          + (" -- held-out examples say no learned departure beats the IOP, so the IOP's "
             "parameters were written" if record["falls_back_to_iop"] else ""))
