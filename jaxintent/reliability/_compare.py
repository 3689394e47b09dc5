"""Evaluation: the IOP, learned weights, Dirichlet fusion and the context pool side by side."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
from ml_collections import config_dict

from jaxintent import metrics
from jaxintent.data.outputs import ClassifierOutputs
from jaxintent.fusion import fuse
from jaxintent.reliability._config import METHODS, METRICS
from jaxintent.reliability._context import (
    context_weights,
    fit_context,
    fuse_context,
    select_slope_prior,
)
from jaxintent.reliability._files import params_to_dict
from jaxintent.reliability._fit import fit_dirichlet, fit_weights
from jaxintent.reliability._fuse import fuse_dirichlet, fuse_weighted


def compare_methods(calibration: ClassifierOutputs, test: ClassifierOutputs,
                    config: config_dict.ConfigDict) -> dict:
    """Fits the learned models on ``calibration`` and scores them and the IOP on ``test``.

    The context-conditioned pool (``"context"``) is fitted and scored when both splits
    carry quality signals (``ClassifierOutputs.quality``) of the same names.

    Args:
      calibration, test: classifier outputs with the same modalities and intentions.
      config: the ``reliability`` section.

    Returns:
      ``{"iop": scores, "weighted": scores, "dirichlet": scores[, "context": scores]}``
      with ``scores =
      {"accuracy", "nll", "ece", "aurc"}`` as floats (ECE with 15 bins; AURC by maximum
      probability) and ``"per_example": {"nll": [N], "correct": [N]}`` for paired
      comparisons; ``"weighted"`` also holds ``"weights"`` by modality name (per
      intention: a mapping intention → weight) and, when learned, ``"temperature"``;
      ``"context"`` holds ``"params"`` (its parameter file's body), the slopes' prior
      scale chosen by cross-validation on ``calibration`` with each candidate's held-out
      NLL (``"slope_prior_scale"``), ``"weights"``, the
      test episodes' weights ``{modality: [N]}``, and ``"quality"``, their signals
      ``{modality: {signal: [N]}}`` (``None`` where unavailable).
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
    results = {method: _scores(f, labels) for method, f in fused.items()}
    named = params_to_dict(weighted, calibration.modalities, calibration.intentions)
    results["weighted"]["weights"] = named["weights"]
    if config.temperature:
        results["weighted"]["temperature"] = named["temperature"]
    if _has_quality(calibration, test):
        results["context"] = _context(calibration, test, config)
    return results


def _has_quality(calibration: ClassifierOutputs, test: ClassifierOutputs) -> bool:
    if calibration.quality is None or test.quality is None:
        return False
    if (calibration.quality_names != test.quality_names
            or calibration.quality.shape[2] != test.quality.shape[2]):
        raise ValueError("compare_methods: calibration and test quality signals differ: "
                         f"{calibration.quality_names} vs {test.quality_names}")
    return any(calibration.quality_names)


def _context(calibration: ClassifierOutputs, test: ClassifierOutputs,
             config: config_dict.ConfigDict) -> dict:
    """The context-conditioned pool's scores, parameters and test weights."""
    arrays = (calibration.log_probs, calibration.mask, calibration.labels, calibration.quality)
    slope_prior, cv = select_slope_prior(*arrays, config)
    params = fit_context(*arrays, config, slope_prior_scale=slope_prior)
    lp = jnp.asarray(test.log_probs, jnp.float32)
    quality = jnp.asarray(test.quality)
    mask, labels = jnp.asarray(test.mask), jnp.asarray(test.labels)
    scores = _scores(fuse_context(params, lp, quality, mask), labels)
    weights = np.asarray(context_weights(params, quality))
    scores["weights"] = {m: [float(w) if ok else None for w, ok in zip(weights[:, i],
                                                                      test.mask[:, i],
                                                                      strict=True)]
                         for i, m in enumerate(test.modalities)}
    scores["quality"] = {
        m: {name: [float(v) if ok else None for v, ok in zip(test.quality[:, i, c],
                                                            test.mask[:, i], strict=True)]
            for c, name in enumerate(test.quality_names[i])}
        for i, m in enumerate(test.modalities)}
    scores["slope_prior_scale"] = {"chosen": slope_prior,
                                   "cross_validated_nll": {str(k): v for k, v in cv.items()}}
    scores["params"] = params_to_dict(params, calibration.modalities, calibration.intentions,
                                      quality_names=calibration.quality_names)
    return scores


def _scores(fused, labels) -> dict:
    """One method's test scores: :data:`METRICS` and the per-example NLL and correctness
    that paired comparisons read."""
    scores = {name: float(getattr(metrics, name)(fused, labels)) for name in METRICS}
    scores["per_example"] = {"nll": metrics.nll_per_example(fused, labels).tolist(),
                             "correct": metrics.correct(fused, labels).astype(int).tolist()}
    return scores


def fit_method(method: str, log_probs, mask, labels, config: config_dict.ConfigDict, *,
               quality=None):
    """Fits the model ``method`` of :data:`METHODS` on a calibration split: ``fit_weights``,
    ``fit_dirichlet`` or (with ``quality`` [N, M, Q]) ``fit_context``.

    Raises:
      ValueError: for an unknown method, or ``"context"`` without quality signals.
    """
    if method == "weighted":
        return fit_weights(log_probs, mask, labels, config)
    if method == "dirichlet":
        return fit_dirichlet(log_probs, mask, labels, config)
    if method == "context":
        if quality is None:
            raise ValueError("the context-conditioned pool learns from quality signals; "
                             "none were given")
        return fit_context(log_probs, mask, labels, quality, config)
    raise ValueError(f"unknown reliability method {method!r}; use one of {METHODS}")
