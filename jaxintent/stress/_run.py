"""The stress test's run: train, pool, draw, gate, simulate, and the files it writes."""

from __future__ import annotations

import dataclasses
import json
import logging
from pathlib import Path
from typing import Any, NamedTuple

import jax
import numpy as np
from ml_collections import config_dict

from jaxintent import seeds
from jaxintent.pipeline import registry, train
from jaxintent.robot import episode as episode_lib
from jaxintent.scenario import Scenario
from jaxintent.stress._config import check_config
from jaxintent.stress._draws import checked_observations, draw_episodes, fusion_params, sweep
from jaxintent.stress._pool import ObservationPool, build_pool
from jaxintent.stress._simulate import (
    GateRow,
    Handovers,
    bad_input,
    gate_row,
    robot_summary,
    simulate_acted,
    simulation_summary,
)
from jaxintent.timing import Timings

log = logging.getLogger("jaxintent")


class StressResults(NamedTuple):
    """Everything the stress test measured; ``to_json()`` is ``stress.json``."""

    episodes: int
    backend: str
    design: dict[str, Any]
    settings: tuple[GateRow, ...]      # ungated, configured, then per measure and coverage
    robot: dict[str, Any]              # motion quality over every simulated handover
    bad_input: dict[str, int]
    simulation: dict[str, Any]
    video: dict[str, Any]
    timing_s: dict[str, float]

    def at_coverage(self, coverage: float = 0.9) -> dict[str, GateRow | None]:
        """Per confidence measure, its calibrated setting for ``coverage``."""
        measures = dict.fromkeys(r.measure for r in self.settings if r.kind == "calibrated")
        return {m: next((r for r in self.settings if r.kind == "calibrated"
                         and r.measure == m and r.coverage_target == coverage), None)
                for m in measures}

    def to_json(self) -> dict[str, Any]:
        rows = [r._asdict() for r in self.settings]
        return {"episodes": self.episodes, "backend": self.backend, "design": self.design,
                "settings": rows,
                "at_coverage_0.9": {m: None if r is None else r._asdict()
                                    for m, r in self.at_coverage(0.9).items()},
                "robot": self.robot, "bad_input": self.bad_input,
                "simulation": self.simulation, "video": self.video, "timing_s": self.timing_s}


def run(config: config_dict.ConfigDict, out: str | Path, *, progress: bool = True
        ) -> StressResults:
    """Runs the stress test and writes ``stress.json``, ``risk_coverage.png`` and, where
    offscreen rendering works, ``handovers.gif`` to ``out``.

    Args:
      config: a stress config (``configs/stress.py``); ``stress.episodes`` and
        ``stress.backend`` choose the size and the simulator.
      out: output directory (created).
      progress: progress bars on stderr.

    Returns:
      The :class:`StressResults` (also written as ``stress.json``).
    """
    from jaxintent import world as world_lib

    check_config(config)
    timings = Timings()
    scenario = Scenario.from_dict(config.scenario.to_dict())
    with timings.timed("train"):
        dataset = world_lib.generate(config, progress=progress)
        classifiers = train(dataset, config, key=jax.random.PRNGKey(config.seed),
                            progress=progress)
    with timings.timed("pool"):
        pool = build_pool(config, classifiers, scenario, dataset.keywords.noise,
                          progress=progress)
    return _evaluate(config, pool, classifiers.params["gesture"], scenario, Path(out),
                     timings, progress=progress)


def evaluate(config: config_dict.ConfigDict, pool: ObservationPool, moip, scenario: Scenario,
             out: str | Path, *, progress: bool = True) -> StressResults:
    """Steps 3-5 of :mod:`jaxintent.stress` on a given pool; writes the outputs to ``out``.

    Args:
      config: the full stress config.
      pool: classified world episodes (:func:`build_pool`).
      moip: the gesture model (the robot's interaction primitives).
      scenario: the kitchen scenario.
      out: output directory (created).
      progress: progress bars on stderr.
    """
    check_config(config)
    return _evaluate(config, pool, moip, scenario, Path(out), Timings(), progress=progress)


def _evaluate(config, pool, moip, scenario, out: Path, timings: Timings, *, progress: bool
              ) -> StressResults:
    out.mkdir(parents=True, exist_ok=True)
    s, g = config.stress, config.gate
    evaluation = Timings()
    draws = draw_episodes(pool, s, int(s.episodes), int(g.max_asks) + 1,
                          len(s.noise_levels), seeds.rng(config.seed, "stress_draws"))
    log_probs, mask, nan_outputs = checked_observations(draws)
    with evaluation.timed("gate_sweep"):
        settings, intentions = sweep(log_probs, mask, config, fusion_params(config, scenario))
    handovers = simulate_acted(config, settings, intentions, draws, mask, moip, scenario,
                               evaluation, progress=progress)
    rows = tuple(gate_row(st, handovers, s.ask_time) for st in settings)
    with evaluation.timed("video"):
        video = _video(config, handovers, out / "handovers.gif")
    results = StressResults(
        episodes=int(s.episodes), backend=s.backend,
        design=_design(config, pool, len(handovers.outcome.code)), settings=rows,
        robot=robot_summary(handovers), bad_input=bad_input(draws, handovers, nan_outputs),
        simulation=simulation_summary(config, handovers), video=video, timing_s={})
    _write_figure(results, out / "risk_coverage.png")
    timings.update(evaluation.seconds)
    timings.seconds["evaluate"] = evaluation.total()
    results = results._replace(timing_s=timings.rounded(total=True))
    (out / "stress.json").write_text(json.dumps(results.to_json(), indent=1, default=_json)
                                     + "\n")
    return results


def _write_figure(results: StressResults, path: Path) -> Path:
    """Wrong handovers per handover against coverage, one curve per confidence measure."""
    from jaxintent import plots

    rows = results.settings
    curves = {}
    for measure in dict.fromkeys(r.measure for r in rows if r.kind == "calibrated"):
        points = sorted((r.coverage, r.wrong_handover_risk) for r in rows
                        if r.kind == "calibrated" and r.measure == measure)
        curves[measure] = tuple(np.asarray(v) for v in zip(*points, strict=True))
    points = []
    for kind, marker in (("ungated", "x"), ("configured", "*")):
        row = next(r for r in rows if r.kind == kind)
        name = "no gate" if kind == "ungated" else f"{row.measure} >= {row.threshold:g}"
        points.append((name, row.coverage, row.wrong_handover_risk, marker))
    return plots.save(plots.gate_risk_coverage(curves, points), path)


def summary(results: StressResults, out: Path | str = "") -> str:
    """A few lines for the terminal: rates without a gate and at 90 % coverage, speed."""
    ungated, configured = results.settings[:2]
    sim = results.simulation
    total = results.timing_s.get("total", results.timing_s.get("evaluate", 0.0))
    lines = [f"{out}: {results.episodes} episodes, {sim['handovers']} simulated handovers "
             f"({sim['backend']}, {sim['env_steps_per_s']:,.0f} env-steps/s, "
             f"{sim['wall_time_s']:.1f} s), total {total:.0f} s",
             f"  no gate:  wrong-handover rate {ungated.wrong_handover_rate:.3f}, "
             f"success rate {ungated.success_rate:.3f}",
             f"  configured gate ({configured.measure} >= {configured.threshold}): "
             f"coverage {configured.coverage:.3f}, wrong-handover rate "
             f"{configured.wrong_handover_rate:.3f}, success {configured.success_rate:.3f}"]
    for measure, row in results.at_coverage(0.9).items():
        if row is not None:
            lines.append(f"  {measure} >= {row.threshold:.3f} (coverage {row.coverage:.3f}): "
                         f"wrong-handover rate {row.wrong_handover_rate:.3f} (per handover "
                         f"{row.wrong_handover_risk:.3f}), success {row.success_rate:.3f}, "
                         f"asks/episode {row.asks_per_episode:.2f}")
    bad = results.bad_input
    lines.append(f"  NaN states {bad['nan_states']}, invalid {bad['invalid_handovers']}, "
                 f"unreachable {bad['unreachable_handovers']}, NaN classifier outputs masked "
                 f"{bad['nan_classifier_outputs_masked']}")
    return "\n".join(lines)


def _design(config, pool: ObservationPool, handovers: int) -> dict[str, Any]:
    names = registry.names()
    s, g = config.stress, config.gate
    return {
        "observation_pool": {
            "size": int(len(pool.labels)), "per_intention_and_level": int(s.pool_per_intention),
            "noise_levels": {name: dict(level) for name, level in s.noise_levels.items()},
            "resampling": "each observation (the first and each re-ask) draws a pool "
                          "episode of the episode's intention and noise level, uniformly "
                          "with replacement",
            "pool_accuracy_per_modality": {
                m: float(np.mean(np.argmax(pool.log_probs[:, i], -1)[pool.mask[:, i]]
                                 == pool.labels[pool.mask[:, i]]))
                if pool.mask[:, i].any() else None for i, m in enumerate(names)},
        },
        "fusion": s.reliability or "independent opinion pool",
        "dropout_per_modality": float(s.dropout),
        "corrupt_fraction": float(s.corrupt_fraction),
        "unreachable_fraction": float(s.unreachable_fraction),
        "gate": {"max_asks": int(g.max_asks), "pool_asks": bool(g.pool_asks),
                 "thresholds": "quantiles of the episodes' best confidence, one per "
                               "coverage target (in-sample calibration)",
                 "entropy_threshold_sign": "confidence = -entropy (nats)"},
        "grasp": "kinematic attachment: the object within robot.grasp_radius of the tool "
                 "centre when the gripper closes is held",
        "success": f"presented the wanted object (or arm) within "
                   f"{config.robot.success_radius} m of the palm",
        "simulated_handovers": handovers,
        "training": "classifiers trained once on the config's world (configs/stress.py: "
                    "the main job's training sets)",
    }


def _video(config, handovers: Handovers, path: Path) -> dict[str, Any]:
    """Renders a few handovers (one per outcome kind first) to a GIF, if rendering works."""
    scene, controller, plans = handovers.scene, handovers.controller, handovers.plans
    outcome = handovers.outcome
    count = int(config.stress.video_episodes)
    if count <= 0:
        return {"written": False, "reason": "stress.video_episodes is 0"}
    moved = np.flatnonzero(outcome.motion_time > 0)
    firsts = [moved[outcome.code[moved] == c][:1] for c in range(len(episode_lib.OUTCOMES))]
    chosen = list(dict.fromkeys(np.concatenate(firsts + [moved]).tolist()))[:count]
    if not chosen:
        return {"written": False, "reason": "no handover moved the arm"}
    try:
        from jaxintent.robot.render import render_handovers

        selected = jax.tree.map(lambda x: np.asarray(x)[chosen], plans)
        labels = [f"{scene.intentions[int(selected.intention[i])]}: "
                  f"{episode_lib.OUTCOMES[int(outcome.code[c])]}" for i, c in enumerate(chosen)]
        render_handovers(scene, controller, selected, path, fps=int(config.stress.video_fps),
                         step_block=int(config.robot.step_block), titles=labels)
    except Exception as e:  # noqa: BLE001 -- no display or GL: record why, do not fail the run
        return {"written": False, "reason": f"{type(e).__name__}: {e}"}
    return {"written": True, "path": path.name, "handovers": labels}


def _json(x):
    if isinstance(x, np.generic | np.ndarray | jax.Array):
        return np.asarray(x).tolist()
    if dataclasses.is_dataclass(x):
        return dataclasses.asdict(x)
    raise TypeError(f"not JSON-serialisable: {type(x).__name__}")
