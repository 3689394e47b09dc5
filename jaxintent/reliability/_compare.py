"""Evaluation: IOP, learned weights and Dirichlet fusion side by side."""

from __future__ import annotations

import jax.numpy as jnp
from ml_collections import config_dict

from jaxintent import metrics
from jaxintent.data.outputs import ClassifierOutputs
from jaxintent.fusion import fuse
from jaxintent.reliability._config import METRICS
from jaxintent.reliability._files import params_to_dict
from jaxintent.reliability._fit import fit_dirichlet, fit_weights
from jaxintent.reliability._fuse import fuse_dirichlet, fuse_weighted


def compare_methods(calibration: ClassifierOutputs, test: ClassifierOutputs,
                    config: config_dict.ConfigDict) -> dict:
    """Fits both models on ``calibration`` and scores them and the IOP on ``test``.

    Args:
      calibration, test: classifier outputs with the same modalities and intentions.
      config: the ``reliability`` section.

    Returns:
      ``{"iop": scores, "weighted": scores, "dirichlet": scores}`` with ``scores =
      {"accuracy", "nll", "ece", "aurc"}`` as floats (ECE with 15 bins; AURC by maximum
      probability) and ``"per_example": {"nll": [N], "correct": [N]}`` for paired
      comparisons; ``"weighted"`` also holds ``"weights"`` by modality name (per
      intention: a mapping intention → weight) and, when learned, ``"temperature"``.
      JSON-ready.
    """
    for field in ("modalities", "intentions"):
        if getattr(calibration, field) != getattr(test, field):
            raise ValueError(f"compare_methods: calibration and test {field} differ: "
                             f"{list(getattr(calibration, field))} vs "
                             f"{list(getattr(test, field))}")
    fit_args = (calibration.log_probs, calibration.mask, calibration.labels, config)
    weighted = fit_weights(*fit_args)
    dirichlet = fit_dirichlet(*fit_args)
    lp = jnp.asarray(test.log_probs, jnp.float32)
    mask, labels = jnp.asarray(test.mask), jnp.asarray(test.labels)
    fused = {"iop": fuse(lp, mask), "weighted": fuse_weighted(weighted, lp, mask),
             "dirichlet": fuse_dirichlet(dirichlet, lp, mask)}
    results = {method: {name: float(getattr(metrics, name)(f, labels)) for name in METRICS}
               for method, f in fused.items()}
    for method, f in fused.items():
        results[method]["per_example"] = {
            "nll": (-jnp.take_along_axis(f, labels[:, None], axis=-1)[:, 0]).tolist(),
            "correct": metrics.correct(f, labels).astype(int).tolist()}
    named = params_to_dict(weighted, calibration.modalities, calibration.intentions)
    results["weighted"]["weights"] = named["weights"]
    if config.temperature:
        results["weighted"]["temperature"] = named["temperature"]
    return results
