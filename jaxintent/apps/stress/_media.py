"""The stress test's pictures: the risk-coverage and anticipation figures, the video."""

from __future__ import annotations

from pathlib import Path

import jax
import numpy as np

from jaxintent.apps.stress._results import Video, to_json
from jaxintent.apps.stress._simulate import Handovers
from jaxintent.robot import episode as episode_lib


def write_figure(results, path: Path) -> Path:
    """Wrong handovers per handover against coverage, one curve per confidence measure."""
    from jaxintent import plots

    rows = results.settings
    curves: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    for measure in dict.fromkeys(r.measure for r in rows if r.kind == "coverage"):
        curve = sorted((r.coverage, r.wrong_handover_risk) for r in rows
                       if r.kind == "coverage" and r.measure == measure)
        curves[measure] = (np.asarray([c for c, _ in curve]), np.asarray([r for _, r in curve]))
    points: list[tuple[str, float, float, str]] = []
    for row in rows:
        if row.kind == "ungated":
            points.append(("no gate", row.coverage, row.wrong_handover_risk, "x"))
        elif row.kind == "deployed" and row.threshold is not None:
            # Seven digits, as the console summary: a max-probability gate of 0.999999
            # printed to three would read ">= 1", a gate that never acts.
            points.append((f"deployed: {row.measure} >= {row.threshold:.7g}", row.coverage,
                           row.wrong_handover_risk, "*"))
    return plots.save(plots.gate_risk_coverage(curves, points), path)


def write_anticipation_figure(anticipation, path: Path) -> Path:
    """Time saved against wrong decisions over the early gate's thresholds (from the
    ``anticipation`` block as ``stress.json`` holds it)."""
    from jaxintent import plots

    return plots.save(plots.anticipation_tradeoff(to_json(anticipation)), path)


def render_video(config, handovers: Handovers, path: Path) -> Video:
    """Renders a few handovers (one per outcome kind first) to a GIF, if rendering works."""
    scene, controller, plans = handovers.scene, handovers.controller, handovers.plans
    outcome = handovers.outcome
    count = int(config.stress.simulation.video_episodes)
    if count <= 0:
        return Video(False, reason="stress.simulation.video_episodes is 0")
    moved = np.flatnonzero(outcome.motion_time > 0)
    firsts = [moved[outcome.code[moved] == c][:1] for c in range(len(episode_lib.OUTCOMES))]
    chosen = list(dict.fromkeys(np.concatenate(firsts + [moved]).tolist()))[:count]
    if not chosen:
        return Video(False, reason="no handover moved the arm")
    try:
        from jaxintent.robot.render import render_handovers

        selected = jax.tree.map(lambda x: np.asarray(x)[chosen], plans)
        labels = [f"{scene.intentions[int(selected.intention[i])]}: "
                  f"{episode_lib.OUTCOMES[int(outcome.code[c])]}" for i, c in enumerate(chosen)]
        render_handovers(scene, controller, selected, path,
                         fps=int(config.stress.simulation.video_fps),
                         step_block=int(config.robot.step_block), titles=labels)
    except Exception as e:  # noqa: BLE001 -- no display or GL: record why, do not fail the run
        return Video(False, reason=f"{type(e).__name__}: {e}")
    return Video(True, path=path.name, handovers=tuple(labels))
