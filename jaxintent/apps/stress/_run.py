"""The stress test's run: train, pools, draws, gate sweep, simulation, and its files."""

from __future__ import annotations

import json
import logging
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
from ml_collections import config_dict

from jaxintent import distributed, intervals, seeds
from jaxintent.apps.stress import _fusion
from jaxintent.apps.stress._anticipate import Anticipation, anticipate
from jaxintent.apps.stress._config import check_config
from jaxintent.apps.stress._draws import draw_episodes, loaded_fusion, sweep
from jaxintent.apps.stress._fusion import FusionComparison
from jaxintent.apps.stress._media import render_video, write_anticipation_figure, write_figure
from jaxintent.apps.stress._pool import ObservationPool, build_pool
from jaxintent.apps.stress._results import (
    BadInput,
    Exceedance,
    GateRow,
    Replicate,
    RiskOverReplicates,
    RobotSummary,
    SimulationSummary,
    Video,
    to_json,
)
from jaxintent.apps.stress._simulate import (
    bad_input,
    gate_row,
    robot_summary,
    simulate_acted,
    simulation_summary,
)
from jaxintent.pipeline import CLASSIFIERS, classifiers_folder, registry, trained
from jaxintent.reliability import registry as fusion_models
from jaxintent.robot.risk import RiskControl
from jaxintent.scenario import Scenario
from jaxintent.timing import Timings
from jaxintent.world.cache import WorldCache

log = logging.getLogger("jaxintent")


class StressResults(NamedTuple):
    """Everything the stress test measured; ``to_json()`` is ``stress.json``."""

    episodes: int
    backend: str
    design: dict[str, Any]             # what was run and how, in words (the file's record)
    settings: tuple[GateRow, ...]      # ungated, deployed, then per measure: coverage, risk
    robot: RobotSummary                # motion quality over every simulated handover
    bad_input: BadInput
    simulation: SimulationSummary
    video: Video
    timing_s: dict[str, float]
    replicates: tuple[Replicate, ...] = ()  # further replicates: their risk and deployed rows
    risk_control: dict[str, RiskOverReplicates] | None = None  # "<measure>@<alpha>": how
    #                                            often the test risk exceeded alpha
    anticipation: Anticipation | None = None   # stress.anticipation.enabled: early commits
    fusion_comparison: FusionComparison | None = None  # stress.fusion.compare (this
    #                                     replicate; the main body's: over replicates too)

    def at_coverage(self, coverage: float = 0.9) -> dict[str, GateRow | None]:
        """Per confidence measure, its calibrated setting for ``coverage``."""
        measures = dict.fromkeys(r.measure for r in self.settings
                                 if r.kind == "coverage" and r.measure is not None)
        return {m: next((r for r in self.settings if r.kind == "coverage"
                         and r.measure == m and r.coverage_target == coverage), None)
                for m in measures}

    @property
    def deployed(self) -> GateRow:
        return next(r for r in self.settings if r.kind == "deployed")

    def to_json(self) -> dict[str, Any]:
        d = {name: to_json(value) for name, value in self._asdict().items()}
        d["at_coverage_0.9"] = to_json(self.at_coverage(0.9))
        order = ("episodes", "backend", "design", "settings", "at_coverage_0.9", "robot",
                 "bad_input", "simulation", "video", "replicates", "risk_control",
                 "anticipation", "fusion_comparison", "timing_s")
        return {key: d[key] for key in order}


def run(config: config_dict.ConfigDict, out: str | Path, *, progress: bool = True,
        classifiers: str | Path | None = None, cache: WorldCache | None = None
        ) -> StressResults:
    """Runs the stress test and writes ``stress.json``, ``gate.json``, ``risk_coverage.png``
    and, where offscreen rendering works, ``handovers.gif`` to ``out`` (in a multi-process
    run, process 0 writes; every process computes the same results).

    The classifiers are trained once; each of ``stress.replicates`` replicates draws fresh
    calibration and test pools and episodes from its own seed streams (and its own split
    of the held-out voices into calibration and test speakers), so the replicates
    show how often a threshold chosen on calibration episodes breaks its risk target on
    test episodes (the Learn-then-Test guarantee is over that draw, given the
    classifiers). The first replicate's full results are the file's main body.

    Args:
      config: a stress config (``configs/stress.py``); ``stress.episodes`` and
        ``stress.simulation.backend`` choose the size and the simulator.
      out: output directory (created).
      progress: progress bars on stderr.
      classifiers: a finished run's folder (e.g. of ``jaxintent reproduce``, whose
        training inputs the stress config shares) whose classifiers to use instead of
        training them: no world is generated then. Refused, naming the differing fields,
        unless they were trained on this run's inputs
        (:func:`jaxintent.pipeline.load_classifiers`).
      cache: where generated world parts are taken from and kept
        (:mod:`jaxintent.world.cache`); ``None``: generate everything.

    The classifiers are saved in ``out/classifiers`` (by process 0), for later runs.
    """
    from jaxintent import world as world_lib

    check_config(config)
    out = Path(out)
    timings = Timings(announce=progress)
    scenario = Scenario.from_dict(config.scenario.to_dict())
    reuse = None if classifiers is None else classifiers_folder(classifiers)
    save = out / CLASSIFIERS if distributed.is_main() else None
    with timings.timed("train" if reuse is None else "load_classifiers"):
        dataset = (None if reuse is not None
                   else world_lib.generate(config, progress=progress, cache=cache))
        models = trained(config, dataset, save, reuse=reuse, progress=progress)
    moip = models.params["gesture"]
    splits = ("calibration", "test")
    with timings.timed("pool"):  # the same recordings for every replicate of a split
        noise = {split: world_lib.evaluation_noise(config, split) for split in splits}
    main: StressResults | None = None
    replicates: list[Replicate] = []
    for replicate in range(int(config.stress.replicates)):
        log.info("stress replicate %d of %d", replicate + 1, int(config.stress.replicates))
        partition = world_lib.voice_partition(config, replicate=replicate)
        with timings.timed("pool"):
            pools = {split: build_pool(config, models, scenario, split=split,
                                       partition=partition, replicate=replicate,
                                       noise=noise[split], progress=progress)
                     for split in splits}
        results = _evaluate(config, pools["calibration"], pools["test"], moip, scenario, out,
                            Timings(), replicate=replicate, progress=progress,
                            files=replicate == 0 and distributed.is_main())
        if replicate == 0:
            main = results
            timings.update({k: v for k, v in results.timing_s.items() if k != "total"})
        else:
            replicates.append(Replicate(
                replicate, tuple(r for r in results.settings
                                 if r.kind in ("deployed", "risk", "ungated")),
                results.fusion_comparison))
    if main is None:  # check_config: stress.replicates >= 1
        raise ValueError(f"stress.replicates must be at least 1, got {config.stress.replicates}")
    main = main._replace(replicates=tuple(replicates),
                         risk_control=_risk_over_replicates(main, replicates))
    if main.fusion_comparison is not None:
        per_replicate = [main.fusion_comparison] + [r.fusion_comparison for r in replicates]
        main = main._replace(fusion_comparison=main.fusion_comparison._replace(
            over_replicates=_fusion.over_replicates(per_replicate)))
    main = main._replace(timing_s=timings.rounded(total=True))
    if distributed.is_main():
        _write(main, config, out)
    return main


def evaluate(config: config_dict.ConfigDict, calibration_pool: ObservationPool,
             test_pool: ObservationPool, moip, scenario: Scenario, out: str | Path, *,
             progress: bool = True) -> StressResults:
    """Steps 3-5 of :mod:`jaxintent.apps.stress` on given pools; writes the outputs to ``out``.

    Args:
      config: the full stress config.
      calibration_pool: classified world episodes the thresholds are chosen on.
      test_pool: other world episodes (other voices, noise and seeds) they are scored on.
      moip: the gesture model (the robot's interaction primitives).
      scenario: the kitchen scenario.
      out: output directory (created).
      progress: progress bars on stderr.
    """
    check_config(config)
    out = Path(out)
    results = _evaluate(config, calibration_pool, test_pool, moip, scenario, out, Timings(),
                        progress=progress, files=distributed.is_main())
    if distributed.is_main():
        _write(results, config, out)
    return results


def _evaluate(config, calibration_pool, test_pool, moip, scenario, out: Path,
              timings: Timings, *, replicate: int = 0, progress: bool,
              files: bool = True) -> StressResults:
    if files:
        out.mkdir(parents=True, exist_ok=True)
    s, g = config.stress, config.gate
    draw = {"calibration": (calibration_pool, int(s.draws.calibration_episodes),
                            "stress_calibration_draws"),
            "test": (test_pool, int(s.episodes), "stress_draws")}
    drawn = {}
    for i, (split, (pool, count, stream)) in enumerate(draw.items()):
        drawn[split] = draw_episodes(pool, s, count, int(g.max_asks) + 1, len(s.pool.levels),
                                     seeds.rng(config.seed, stream, replicate),
                                     seeds.rng(config.seed, "stress_mixed_levels", replicate, i))
    calibration, draws = drawn["calibration"], drawn["test"]
    with timings.timed("fusion_fit"):
        fusion = (_fusion.fit_fusion(s.fusion.method, calibration, config)
                  if s.fusion.method != fusion_models.IOP_NAME else loaded_fusion(config, scenario))
        comparison = (_fusion.compare_fusion(config, calibration, draws)
                      if s.fusion.compare else None)
    with timings.timed("gate_sweep"):
        settings, intentions = sweep(draws, config, calibration, fusion)
    handovers = simulate_acted(config, settings, intentions, draws, moip, scenario, timings,
                               progress=progress)
    anticipation = None
    if s.anticipation.enabled:
        anticipation = anticipate(config, {"calibration": calibration_pool, "test": test_pool},
                                  drawn, settings, intentions, handovers, fusion, timings,
                                  progress=progress)
    rows = tuple(gate_row(st, handovers, g.ask_time, draws.labels, intentions)
                 for st in settings)
    with timings.timed("video"):
        video = (render_video(config, handovers, out / "handovers.gif") if files
                 else Video(False, reason="only the first replicate is rendered, by process 0"))
    results = StressResults(
        episodes=int(s.episodes), backend=s.simulation.backend,
        design=_design(config, test_pool, len(handovers.outcome.code)), settings=rows,
        robot=robot_summary(handovers), bad_input=bad_input(draws, handovers),
        simulation=simulation_summary(config, handovers), video=video, timing_s={},
        anticipation=anticipation, fusion_comparison=comparison)
    if files:
        write_figure(results, out / "risk_coverage.png")
        if anticipation is not None:
            write_anticipation_figure(anticipation, out / "anticipation.png")
    # The rest (draws, gate rows, figures): the stages and "evaluate" add up to the total.
    timings.seconds["evaluate"] = timings.total() - sum(timings.seconds.values())
    return results._replace(timing_s=timings.rounded(total=True))


def _risk_over_replicates(main: StressResults, replicates: list[Replicate]
                          ) -> dict[str, RiskOverReplicates]:
    """Per (measure, alpha): the test risk in every replicate and how often it exceeded
    alpha — the frequency Learn-then-Test bounds by delta."""
    per_replicate = [main.settings] + [r.settings for r in replicates]
    summary = {}
    for row in (r for r in main.settings if r.kind == "risk"):
        control = _control(row)
        alpha, delta = control.alpha, control.delta
        same = [next(r for r in rows if r.kind == "risk" and r.measure == row.measure
                     and _control(r).alpha == alpha)
                for rows in per_replicate]
        decision = tuple(r.wrong_decision_rate for r in same)
        handover = tuple(r.wrong_handover_rate for r in same)
        share = intervals.binomial(sum(v > alpha for v in decision), len(same))
        summary[f"{row.measure}@{alpha:g}"] = RiskOverReplicates(
            measure=str(row.measure), alpha=alpha, delta=delta,
            replicates=len(same), test_wrong_decision_rate=decision,
            test_wrong_handover_rate=handover, coverage=tuple(r.coverage for r in same),
            thresholds=tuple(r.to_json()["threshold"] for r in same),
            replicates_exceeding_alpha=Exceedance(sum(v > alpha for v in decision),
                                                  sum(v > alpha for v in handover)),
            exceedance_share=share,
            consistent_with_delta=bool(share.low <= delta),
            coverage_mean=intervals.across_seeds([r.coverage for r in same]),
            success_rate_mean=intervals.across_seeds([r.success_rate for r in same]),
            asks_per_episode_mean=intervals.across_seeds([r.asks_per_episode for r in same]))
    return summary


def _control(row: GateRow) -> RiskControl:
    """A risk row's Learn-then-Test settings (every row of kind "risk" has them)."""
    if row.risk_control is None:
        raise ValueError(f"gate row {row.kind}/{row.measure} has no risk control")
    return row.risk_control


def _write(results: StressResults, config, out: Path) -> None:
    """``stress.json`` and ``gate.json`` (the deployed gate, ready to load)."""
    out.mkdir(parents=True, exist_ok=True)
    (out / "stress.json").write_text(json.dumps(results.to_json(), indent=1) + "\n")
    row = results.deployed.to_json()
    gate = {"measure": row["measure"], "threshold": row["threshold"],
            "never_acts": row["threshold"] is None, "deploy": config.gate.deploy,
            "max_asks": int(config.gate.max_asks), "pool_asks": bool(config.gate.pool_asks),
            "risk_control": row["risk_control"],
            "test": {k: row[k] for k in ("coverage", "wrong_decision_rate",
                                         "wrong_handover_rate", "success_rate",
                                         "asks_per_episode")}}
    (out / "gate.json").write_text(json.dumps(gate, indent=1) + "\n")


def summary(results: StressResults, out: Path | str = "") -> str:
    """A few lines for the terminal: no gate, the deployed gate, the risk-controlled ones."""
    ungated, deployed = results.settings[0], results.deployed
    sim = results.simulation
    total = results.timing_s["total"]
    lines = [f"{out}: {results.episodes} test episodes, {sim.handovers} simulated "
             f"handovers ({sim.backend}, {sim.env_steps_per_s:,.0f} env-steps/s, "
             f"{sim.wall_time_s:.1f} s), total {total:.0f} s",
             f"  no gate:  wrong-handover rate {ungated.wrong_handover_rate:.3f}, "
             f"success rate {ungated.success_rate:.3f}",
             f"  deployed gate ({deployed.measure} >= {deployed.threshold:.7g}): coverage "
             f"{deployed.coverage:.3f}, wrong-handover rate {deployed.wrong_handover_rate:.3f}"
             f", success {deployed.success_rate:.3f}; written to {Path(out) / 'gate.json'}"]
    for row in results.settings:
        if row.kind == "risk" and row.measure == deployed.measure:
            rc = _control(row)
            lines.append(f"  risk-controlled (alpha {rc.alpha:g}, delta {rc.delta:g}): "
                         f"threshold {row.threshold:.7g}, test coverage {row.coverage:.3f}, "
                         f"wrong decisions {row.wrong_decision_rate:.3f}, wrong handovers "
                         f"{row.wrong_handover_rate:.3f}, asks/episode "
                         f"{row.asks_per_episode:.2f}")
    for key, r in (results.risk_control or {}).items():
        if r.replicates > 1 and r.measure == deployed.measure:
            lines.append(f"  {key}: test risk above alpha in "
                         f"{r.replicates_exceeding_alpha.wrong_decision} of "
                         f"{r.replicates} replicates (delta {r.delta:g})")
    if results.anticipation is not None:
        wait = results.anticipation.wait_for_the_end
        for kind, early in results.anticipation.gates.items():
            saved = early.time_saved_s
            tau0 = "never" if early.tau0 is None else f"{early.tau0:.4g}"
            lines.append(
                f"  anticipatory ({kind}, tau0 {tau0}): early commits "
                f"{early.early_commit_rate:.3f}, time saved {saved.estimate:.2f} s "
                f"[{saved.low:.2f}, {saved.high:.2f}], wrong handovers "
                f"{early.wrong_handover_rate:.3f} (waiting: {wait.wrong_handover_rate:.3f})"
                f", success {early.success_rate:.3f} ({wait.success_rate:.3f})")
    if results.fusion_comparison is not None:
        lines += _fusion.summary_lines(results.fusion_comparison)
    bad = results.bad_input
    lines.append(f"  NaN states {bad.nan_states}, invalid {bad.invalid_handovers}, "
                 f"unreachable {bad.unreachable_handovers}, NaN classifier outputs masked "
                 f"{bad.nan_classifier_outputs_masked}")
    return "\n".join(lines)


def _design(config, pool: ObservationPool, handovers: int) -> dict[str, Any]:
    names = registry.names()
    s, g = config.stress, config.gate
    outputs = pool.outputs
    return {
        "observation_pool": {
            "size": int(pool.outputs.num_examples),
            "per_intention_and_level": int(s.pool.per_intention),
            "noise_levels": {name: dict(level) for name, level in s.pool.levels.items()},
            "resampling": "each observation (the first and each re-ask) draws a pool "
                          "episode of the episode's intention and noise level, uniformly "
                          "with replacement",
            "pool_accuracy_per_modality": {
                m: float(np.mean(np.argmax(outputs.log_probs[:, i], -1)[outputs.mask[:, i]]
                                 == outputs.labels[outputs.mask[:, i]]))
                if outputs.mask[:, i].any() else None for i, m in enumerate(names)},
        },
        "fusion": (s.fusion.file or "independent opinion pool")
        if s.fusion.method == fusion_models.IOP_NAME else
        f"{s.fusion.method}, fitted on the calibration episodes' observations",
        "levels": "drawn per modality (stress.draws.mix_levels)" if s.draws.mix_levels else
        "one per episode, for all modalities",
        "dropout_per_modality": float(s.draws.dropout),
        "corrupt_fraction": float(s.draws.corrupt_fraction),
        "unreachable_fraction": float(s.draws.unreachable_fraction),
        "gate": {"max_asks": int(g.max_asks), "pool_asks": bool(g.pool_asks),
                 "deploy": g.deploy,
                 "thresholds": "chosen on calibration episodes only (drawn from a "
                               "calibration pool of other world episodes, voices, noise "
                               "recordings and seed streams; each replicate redraws the "
                               "split of the held-out voices into calibration and test "
                               "speakers), scored on the test episodes: "
                               "coverage rows at quantiles of the calibration episodes' "
                               "best confidence; risk rows by Learn-then-Test",
                 "calibration_episodes": int(s.draws.calibration_episodes),
                 "risk_control": {"alphas": list(s.sweep.alphas), "delta": float(g.delta),
                                  "method": "Learn-then-Test (Angelopoulos et al. 2021), "
                                            "fixed-sequence testing from the strictest "
                                            "threshold, Hoeffding-Bentkus p-values; risk = "
                                            "P(act on a wrong intention) per episode"},
                 "entropy_threshold_sign": "confidence = -entropy (nats)"},
        "grasp": "kinematic attachment: the object within robot.grasp_radius of the tool "
                 "centre when the gripper closes is held",
        "success": f"presented the wanted object (or arm) within "
                   f"{config.robot.success_radius} m of the palm",
        "simulated_handovers": handovers,
        "training": "classifiers trained once on the config's world (configs/stress.py: "
                    "the main job's training sets)",
        "replicates": int(s.replicates),
        "anticipation": {
            "fractions": list(s.anticipation.fractions),
            "streams": "each pool episode's modality predictions from what had been observed "
                       "at each fraction of the reach (every stream ends with the reach); a "
                       "draw's dropped or corrupted modality is lost at every cut",
            "schedules": "fixed (tau0 at every cut) and deadline (falling linearly from tau0 "
                         "at the reach's onset to the deployed gate's threshold at its end)",
            "choice": "tau0 on the calibration episodes: the candidate (quantiles of their "
                      "early confidences) saving the most time without more wrong decisions "
                      "than the deployed gate there; never commits early if none does",
            "handover": "fetch at the commit; the handover conditioned on the latest "
                        "end-point estimate when its motion begins; success measured at the "
                        "person's true hand",
        } if s.anticipation.enabled else None,
    }

