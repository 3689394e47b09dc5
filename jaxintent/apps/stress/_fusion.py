"""Fusion fitted on the stress test's calibration episodes, and compared at matched coverage.

With ``stress.fusion.method`` the gate fuses by a model fitted on the calibration
episodes' observations (every observation of every calibration episode is one labelled
example), never on test episodes. With ``stress.fusion.compare`` each listed method is
fitted the same way and gated at every coverage target of ``stress.sweep.coverages``
(thresholds from the
calibration episodes), so the methods' wrong-handover rates are compared at matched
coverage on the same test episodes, with paired bootstrap intervals against the IOP.
The comparison counts wrong *decisions* (acting on a wrong intention), what the fusion
decides; the robot's physical outcome does not depend on how the distribution was fused.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax.numpy as jnp
import numpy as np
from ml_collections import config_dict

from jaxintent import intervals, metrics, reliability
from jaxintent.apps.stress._draws import Draws, _decide, fuse_observations
from jaxintent.apps.stress._results import to_json
from jaxintent.intervals import Interval
from jaxintent.reliability import Fusion
from jaxintent.robot import gate as gate_lib


def fit_fusion(method: str, calibration: Draws, config: config_dict.ConfigDict
               ) -> Fusion | None:
    """The model ``method`` fitted on the calibration episodes, every observation one
    labelled example (``None``: the IOP)."""
    if method == reliability.registry.IOP_NAME:
        return None
    return reliability.fit(method, calibration.outputs.reshape(-1),
                           config=config.reliability)[0]


class AtCoverage(NamedTuple):
    """One method gated at each of the C coverage targets (thresholds from calibration)."""

    thresholds: tuple[float, ...]
    coverage: tuple[float, ...]             # achieved on the test episodes
    wrong_decision_rate: tuple[float, ...]


class FirstObservation(NamedTuple):
    """The fused distribution of each test episode's first observation."""

    nll: float
    accuracy: float
    ece: float
    nll_relative_vs_iop: Interval | None = None       # paired ratio − 1
    nll_relative_vs_weighted: Interval | None = None

    def to_json(self) -> dict[str, Any]:
        return {k: to_json(v) for k, v in self._asdict().items() if v is not None}


class Pooled(NamedTuple):
    """Per-replicate paired intervals pooled: the Student-t interval of their estimates
    across replicates, and how many replicates' own interval excludes zero."""

    interval: Interval
    replicates_whose_interval_excludes_zero: int

    def to_json(self) -> dict[str, Any]:
        return {**self.interval.to_json(), "replicates_whose_interval_excludes_zero":
                self.replicates_whose_interval_excludes_zero}


class MethodOverReplicates(NamedTuple):
    """One method's figures over replicates, per coverage target."""

    coverage: tuple[Interval, ...]
    wrong_decision_rate: tuple[Interval, ...]
    wrong_decision_rate_vs_iop: tuple[Pooled, ...] | None
    first_observation: dict[str, Interval | Pooled]

    def to_json(self) -> dict[str, Any]:
        return {k: to_json(v) for k, v in self._asdict().items()
                if not (k == "wrong_decision_rate_vs_iop" and v is None)}


class OverReplicates(NamedTuple):
    replicates: int
    coverages: tuple[float, ...]
    methods: dict[str, MethodOverReplicates]


class FusionComparison(NamedTuple):
    """Every method of ``stress.fusion.compare`` at every coverage target, on one
    replicate's test episodes (and, in the main body, pooled over replicates)."""

    measure: str
    coverages: tuple[float, ...]
    methods: dict[str, AtCoverage]
    vs_iop: dict[str, tuple[Interval, ...]]   # per coverage: the paired interval of the
    #                                           per-episode wrong-decision indicator
    first_observation: dict[str, FirstObservation]
    over_replicates: OverReplicates | None = None

    def to_json(self) -> dict[str, Any]:
        return {k: to_json(v) for k, v in self._asdict().items()
                if not (k == "over_replicates" and v is None)}


def compare_fusion(config: config_dict.ConfigDict, calibration: Draws, test: Draws
                   ) -> FusionComparison:
    """Every method of ``stress.fusion.compare`` gated at each coverage target, fitted on
    the calibration episodes; the first observation's fused distribution measured with
    relative NLL changes against the IOP and the weighted pool (paired bootstrap)."""
    measure = config.gate.measure
    coverages = tuple(float(c) for c in config.stress.sweep.coverages)
    labels = test.labels
    wrong, nll, methods, first_observation = {}, {}, {}, {}
    for method in config.stress.fusion.compare:
        fusion = fit_fusion(method, calibration, config)
        fused = fuse_observations(test.outputs, config, fusion)
        cal = fuse_observations(calibration.outputs, config, fusion)
        best = np.asarray(metrics.confidence(cal, measure)).max(axis=1)
        thresholds = gate_lib.calibrate_thresholds(best, coverages)
        decision = _decide(fused, measure, jnp.asarray(thresholds, jnp.float32))
        act = np.asarray(decision.act)                              # [C, N]
        picked = np.asarray(decision.intention)
        wrong[method] = act & (picked != labels[None])
        methods[method] = AtCoverage(tuple(float(t) for t in thresholds),
                                     tuple(act.mean(axis=1).tolist()),
                                     tuple(wrong[method].mean(axis=1).tolist()))
        first = fused[:, 0]  # the first observation alone: the fused distribution's quality
        nll[method] = np.asarray(metrics.nll_per_example(first, jnp.asarray(labels)))
        first_observation[method] = FirstObservation(
            nll=float(nll[method].mean()),
            accuracy=float(np.mean(np.asarray(jnp.argmax(first, -1)) == labels)),
            ece=float(metrics.ece(first, jnp.asarray(labels))))
    vs_iop = {}
    for reference in ("iop", "weighted"):
        for method in wrong:
            if reference not in wrong or method in ("iop", reference):
                continue
            if reference == "iop":
                vs_iop[method] = tuple(
                    intervals.paired_bootstrap(wrong[method][c].astype(float),
                                               wrong["iop"][c].astype(float))
                    for c in range(len(coverages)))
            relative = intervals.paired_ratio(nll[method], nll[reference])
            first_observation[method] = (
                first_observation[method]._replace(nll_relative_vs_iop=relative)
                if reference == "iop"
                else first_observation[method]._replace(nll_relative_vs_weighted=relative))
    return FusionComparison(measure, coverages, methods, vs_iop, first_observation)


def over_replicates(comparisons: list[FusionComparison]) -> OverReplicates:
    """Per method and coverage target: the mean over replicates of the wrong-decision rate
    and of its difference from the IOP, with Student-t intervals across replicates."""
    first = comparisons[0]
    targets = range(len(first.coverages))
    methods = {}
    for method in first.methods:
        per_target = {key: tuple(intervals.across_seeds(
            [getattr(c.methods[method], key)[i] for c in comparisons]) for i in targets)
            for key in ("coverage", "wrong_decision_rate")}
        vs_iop = (tuple(_pooled([c.vs_iop[method][i] for c in comparisons]) for i in targets)
                  if method in first.vs_iop else None)
        single = [c.first_observation[method] for c in comparisons]
        observed: dict[str, Interval | Pooled] = {
            key: intervals.across_seeds([getattr(f, key) for f in single])
            for key in ("nll", "accuracy", "ece")}
        for key in ("nll_relative_vs_iop", "nll_relative_vs_weighted"):
            if getattr(single[0], key) is not None:
                observed[key] = _pooled([getattr(f, key) for f in single])
        methods[method] = MethodOverReplicates(per_target["coverage"],
                                               per_target["wrong_decision_rate"], vs_iop,
                                               observed)
    return OverReplicates(len(comparisons), first.coverages, methods)


def _pooled(paired: list[Interval]) -> Pooled:
    return Pooled(intervals.across_seeds([p.estimate for p in paired]),
                  sum(p.excludes_zero for p in paired))


def summary_lines(comparison: FusionComparison, coverage: float = 0.9) -> list[str]:
    """Terminal lines: each method's wrong decisions at ``coverage`` (or the nearest
    target) and its first observation's NLL, over replicates where there are several."""
    summary = comparison.over_replicates
    coverages = comparison.coverages
    i = int(np.argmin(np.abs(np.asarray(coverages) - coverage)))
    lines = [f"  fusion at coverage target {coverages[i]:g} (fitted on calibration):"]
    for method, row in comparison.methods.items():
        if summary is None:
            rate = f"{row.wrong_decision_rate[i]:.3f}"
            nll = comparison.first_observation[method].nll
        else:
            rate = str(summary.methods[method].wrong_decision_rate[i])
            across = summary.methods[method].first_observation["nll"]
            assert isinstance(across, Interval)  # the NLL's, across replicates
            nll = across.estimate
        lines.append(f"    {method:<9} wrong decisions {rate}, first-observation NLL {nll:.3f}")
    return lines
