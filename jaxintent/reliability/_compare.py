"""Evaluation: the IOP and every learned fusion model side by side on the same test split."""

from __future__ import annotations

from typing import Any

import jax.numpy as jnp
import numpy as np
from ml_collections import config_dict

from jaxintent import metrics
from jaxintent.data.outputs import ClassifierOutputs
from jaxintent.reliability import registry
from jaxintent.reliability._config import METRICS


def compare_methods(calibration: ClassifierOutputs, test: ClassifierOutputs,
                    config: config_dict.ConfigDict) -> dict[str, dict[str, Any]]:
    """Fits each learned model of ``config.methods`` on ``calibration`` and scores it and
    the IOP on ``test``.

    A model that reads quality signals (the context-conditioned pool) is fitted and scored
    only when both splits carry them (``ClassifierOutputs.quality``) with the same names.

    Args:
      calibration, test: classifier outputs with the same modalities and intentions.
      config: the ``reliability`` section.

    Returns:
      ``{"iop": scores, method: scores, ...}`` with ``scores = {"accuracy", "nll", "ece",
      "aurc"}`` as floats (ECE with 15 bins; AURC by maximum probability) and
      ``"per_example": {"nll": [N], "correct": [N]}`` for paired comparisons. A learned
      method also holds ``"selection"`` (its regularisation chosen by cross-validation on
      ``calibration``: each candidate's held-out NLL, the IOP's among them, whether the
      IOP won, and the deployed parameters' in-sample NLL), ``"params"`` (its parameter
      file's body) and, where the model has per-modality weights, ``"weights"`` by
      modality name: one number, or for a model that reads quality signals the test
      episodes' weights ``{modality: [N]}`` beside their signals ``"quality":
      {modality: {signal: [N]}}`` (``None`` where unavailable). JSON-ready.
    """
    for field in ("modalities", "intentions"):
        if getattr(calibration, field) != getattr(test, field):
            raise ValueError(f"compare_methods: calibration and test {field} differ: "
                             f"{list(getattr(calibration, field))} vs "
                             f"{list(getattr(test, field))}")
    methods = registry.learned_methods(config.methods, "reliability.methods")
    lp = jnp.asarray(test.log_probs, jnp.float32)
    mask, labels = jnp.asarray(test.mask), jnp.asarray(test.labels)
    results = {"iop": _scores(registry.iop().fuse(lp, mask), labels)}
    quality_known = _has_quality(calibration, test)
    for method in methods:
        model = registry.get(method)
        if model.needs_quality and not quality_known:
            continue
        fusion, record = registry.fit(method, calibration, config=config)
        quality = jnp.asarray(test.quality) if model.needs_quality else None
        scores = _scores(fusion.fuse(lp, mask, quality), labels)
        weights = fusion.weights(quality)
        if weights is not None:
            scores.update(_named_weights(np.asarray(weights), test, model.needs_quality))
        scores["selection"] = record
        scores["params"] = fusion.to_dict()
        results[method] = scores
    return results


def _has_quality(calibration: ClassifierOutputs, test: ClassifierOutputs) -> bool:
    if calibration.quality is None or test.quality is None:
        return False
    if (calibration.quality_names != test.quality_names
            or calibration.quality.shape[2] != test.quality.shape[2]):
        raise ValueError("compare_methods: calibration and test quality signals differ: "
                         f"{calibration.quality_names} vs {test.quality_names}")
    return any(calibration.quality_names)


def _named_weights(weights: np.ndarray, test: ClassifierOutputs, per_episode: bool
                   ) -> dict[str, Any]:
    """``{"weights": {modality: w}}``, or per test episode with their quality signals."""
    if not per_episode:
        return {"weights": {m: float(w) for m, w in zip(test.modalities, weights,
                                                         strict=True)}}
    quality = test.quality
    if quality is None:  # per-episode weights come from quality signals
        raise ValueError("per-episode weights need the test outputs' quality signals")
    return {
        "weights": {m: [float(w) if ok else None
                        for w, ok in zip(weights[:, i], test.mask[:, i], strict=True)]
                    for i, m in enumerate(test.modalities)},
        "quality": {m: {name: [float(v) if ok else None
                               for v, ok in zip(quality[:, i, c], test.mask[:, i],
                                                strict=True)]
                        for c, name in enumerate(test.quality_names[i])}
                    for i, m in enumerate(test.modalities)}}


def _scores(fused, labels) -> dict[str, Any]:
    """One method's test scores: :data:`METRICS` and the per-example NLL and correctness
    that paired comparisons read."""
    scores: dict[str, Any] = {name: float(getattr(metrics, name)(fused, labels))
                              for name in METRICS}
    scores["per_example"] = {"nll": metrics.nll_per_example(fused, labels).tolist(),
                             "correct": metrics.correct(fused, labels).astype(int).tolist()}
    return scores
