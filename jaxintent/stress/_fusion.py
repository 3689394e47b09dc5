"""Fusion fitted on the stress test's calibration episodes, and compared at matched coverage.

With ``stress.fusion`` the gate fuses by a model fitted on the calibration episodes'
observations (every observation of every calibration episode is one labelled example),
never on test episodes. With ``stress.compare_fusion`` each listed method is fitted the
same way and gated at every coverage target of ``stress.coverages`` (thresholds from the
calibration episodes), so the methods' wrong-handover rates are compared at matched
coverage on the same test episodes, with paired bootstrap intervals against the IOP.
The comparison counts wrong *decisions* (acting on a wrong intention), what the fusion
decides; the robot's physical outcome does not depend on how the distribution was fused.
"""

from __future__ import annotations

from typing import Any

import jax.numpy as jnp
import numpy as np
from ml_collections import config_dict

from jaxintent import intervals, metrics
from jaxintent.robot import gate as gate_lib
from jaxintent.stress._config import FUSION
from jaxintent.stress._draws import Calibration, _decide, fuse_observations


def fit_fusion(method: str, calibration: Calibration, config: config_dict.ConfigDict):
    """Parameters of ``method`` fitted on the calibration episodes (``None``: the IOP)."""
    from jaxintent import reliability

    if method not in FUSION:
        raise ValueError(f"stress fusion must be one of {FUSION}, got {method!r}")
    if method == "iop":
        return None
    observations = calibration.log_probs.shape[1]
    quality = (None if calibration.quality is None
               else calibration.quality.reshape(-1, *calibration.quality.shape[2:]))
    return reliability.fit_method(
        method, calibration.log_probs.reshape(-1, *calibration.log_probs.shape[2:]),
        calibration.mask.reshape(-1, calibration.mask.shape[-1]),
        np.repeat(calibration.labels, observations), config.reliability, quality=quality)


def compare_fusion(config: config_dict.ConfigDict, calibration: Calibration,
                   log_probs: np.ndarray, mask: np.ndarray, quality: np.ndarray | None,
                   labels: np.ndarray) -> dict[str, Any]:
    """Every method of ``stress.compare_fusion`` gated at each coverage target.

    Returns:
      ``{"measure", "coverages", "methods": {method: {"coverage": [C], "wrong_decision_rate":
      [C]}}, "vs_iop": {method: [C] paired intervals of the per-episode wrong-decision
      indicator (method − IOP)}, "first_observation": {method: {"nll", "accuracy", "ece",
      "nll_relative_vs_iop", "nll_relative_vs_weighted"}}}`` (the last: the fused
      distribution of each test episode's first observation, relative changes with paired
      bootstrap intervals), JSON-ready.
    """
    measure = config.gate.measure
    coverages = [float(c) for c in config.stress.coverages]
    wrong, nll = {}, {}
    out: dict[str, Any] = {"measure": measure, "coverages": coverages, "methods": {},
                           "vs_iop": {}, "first_observation": {}}
    for method in config.stress.compare_fusion:
        params = fit_fusion(method, calibration, config)
        fused = fuse_observations(log_probs, mask, config, params, quality)
        cal = fuse_observations(calibration.log_probs, calibration.mask, config, params,
                                calibration.quality)
        best = np.asarray(metrics.confidence(cal, measure)).max(axis=1)
        thresholds = gate_lib.calibrate_thresholds(best, coverages)
        decision = _decide(fused, measure, jnp.asarray(thresholds, jnp.float32))
        act = np.asarray(decision.act)                              # [C, N]
        picked = np.asarray(decision.intention)
        wrong[method] = act & (picked != labels[None])
        out["methods"][method] = {"thresholds": [float(t) for t in thresholds],
                                  "coverage": act.mean(axis=1).tolist(),
                                  "wrong_decision_rate": wrong[method].mean(axis=1).tolist()}
        first = fused[:, 0]  # the first observation alone: the fused distribution's quality
        nll[method] = np.asarray(metrics.nll_per_example(first, jnp.asarray(labels)))
        out["first_observation"][method] = {
            "nll": float(nll[method].mean()),
            "accuracy": float(np.mean(np.asarray(jnp.argmax(first, -1)) == labels)),
            "ece": float(metrics.ece(first, jnp.asarray(labels)))}
    for reference in ("iop", "weighted"):
        for method in wrong:
            if reference not in wrong or method in ("iop", reference):
                continue
            if reference == "iop":
                out["vs_iop"][method] = [
                    intervals.paired_bootstrap(wrong[method][c].astype(float),
                                               wrong["iop"][c].astype(float)).to_json()
                    for c in range(len(coverages))]
            out["first_observation"][method][f"nll_relative_vs_{reference}"] = \
                intervals.paired_ratio(nll[method], nll[reference]).to_json()
    return out


def over_replicates(comparisons: list[dict[str, Any]]) -> dict[str, Any]:
    """Per method and coverage target: the mean over replicates of the wrong-decision rate
    and of its difference from the IOP, with Student-t intervals across replicates."""
    first = comparisons[0]
    out = {"replicates": len(comparisons), "coverages": first["coverages"], "methods": {}}
    for method in first["methods"]:
        row = {}
        for key in ("coverage", "wrong_decision_rate"):
            row[key] = [intervals.across_seeds([c["methods"][method][key][i]
                                                for c in comparisons]).to_json()
                        for i in range(len(first["coverages"]))]
        if method in first["vs_iop"]:
            row["wrong_decision_rate_vs_iop"] = [
                _pooled([c["vs_iop"][method][i] for c in comparisons])
                for i in range(len(first["coverages"]))]
        out["methods"][method] = row
        single = [c["first_observation"][method] for c in comparisons]
        row["first_observation"] = {key: intervals.across_seeds([f[key] for f in single]
                                                                ).to_json()
                                    for key in ("nll", "accuracy", "ece")}
        for key in (k for k in single[0] if k.startswith("nll_relative_vs_")):
            row["first_observation"][key] = _pooled([f[key] for f in single])
    return out


def _pooled(paired: list[dict[str, Any]]) -> dict[str, Any]:
    """Per-replicate paired intervals (JSON) as the Student-t interval of their estimates
    across replicates, with how many replicates' own interval excludes zero."""
    return {**intervals.across_seeds([p["estimate"] for p in paired]).to_json(),
            "replicates_whose_interval_excludes_zero": sum(p["excludes_zero"]
                                                           for p in paired)}


def summary_lines(comparison: dict[str, Any], coverage: float = 0.9) -> list[str]:
    """Terminal lines: each method's wrong decisions at ``coverage`` (or the nearest
    target) and its first observation's NLL, over replicates where there are several."""
    summary = comparison.get("over_replicates")
    coverages = comparison["coverages"]
    i = int(np.argmin(np.abs(np.asarray(coverages) - coverage)))
    lines = [f"  fusion at coverage target {coverages[i]:g} (fitted on calibration):"]
    for method, row in comparison["methods"].items():
        if summary is None:
            rate = f"{row['wrong_decision_rate'][i]:.3f}"
            nll = comparison["first_observation"][method]["nll"]
        else:
            d = summary["methods"][method]["wrong_decision_rate"][i]
            rate = f"{d['estimate']:.3f} [{d['low']:.3f}, {d['high']:.3f}]"
            nll = summary["methods"][method]["first_observation"]["nll"]["estimate"]
        lines.append(f"    {method:<9} wrong decisions {rate}, first-observation NLL {nll:.3f}")
    return lines
