"""Handover episodes drawn from the pool, and the gate settings that decide on them."""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from ml_collections import config_dict

from jaxintent import metrics
from jaxintent.pipeline import registry
from jaxintent.robot import gate as gate_lib
from jaxintent.robot.risk import RiskControl, risk_controlling_threshold
from jaxintent.scenario import Scenario
from jaxintent.stress._pool import ObservationPool


def fusion_params(config: config_dict.ConfigDict, scenario: Scenario):
    """The learned fusion parameters of ``stress.reliability``, or ``None`` (the IOP)."""
    if not config.stress.reliability:
        return None
    from jaxintent.reliability import load_params

    return load_params(config.stress.reliability, modalities=registry.names(),
                       intentions=scenario.intention_names)


class Draws(NamedTuple):
    """N handover episodes of A + 1 observations each, drawn from a pool."""

    labels: np.ndarray        # [N] true intention
    level: np.ndarray         # [N] noise-level index
    pool_index: np.ndarray    # [N, A + 1] the pool episode behind each observation
    log_probs: np.ndarray     # [N, A + 1, M, K] (NaN where corrupted)
    mask: np.ndarray          # [N, A + 1, M] available after dropout
    end_points: np.ndarray    # [N, A + 1, 3] observed wrist end points
    hands: np.ndarray         # [N, A + 1, 3] handover targets
    unreachable: np.ndarray   # [N] bool, the person was moved out of reach
    # [N, A + 1, M, Q] each observation's quality signals (None: the pool has none)
    quality: np.ndarray | None = None


def draw_episodes(pool: ObservationPool, stress: config_dict.ConfigDict, num_episodes: int,
                  num_observations: int, num_levels: int, rng: np.random.Generator,
                  level_rng: np.random.Generator | None = None) -> Draws:
    """Draws handover episodes from the pool (step 3 of :mod:`jaxintent.stress`).

    Each episode draws one noise level for all its modalities, or with
    ``stress.mix_levels`` one per modality (from ``level_rng``; the gesture's level also
    sets the end points). A level holds for the episode's re-asks too: the kitchen does
    not change between asking and asking again.
    """
    k = int(pool.labels.max()) + 1
    m = pool.log_probs.shape[1]
    labels = rng.integers(k, size=num_episodes).astype(np.int32)
    level = rng.integers(num_levels, size=num_episodes).astype(np.int32)
    levels = np.repeat(level[:, None], m, axis=1)
    if stress.get("mix_levels", False):
        if level_rng is None:
            raise ValueError("draw_episodes: stress.mix_levels needs level_rng")
        levels = level_rng.integers(num_levels, size=(num_episodes, m)).astype(np.int32)
    # Pool indices grouped by (label, level); every group has pool_per_intention entries.
    groups = np.full((k, num_levels, stress.pool_per_intention), -1)
    for lab in range(k):
        for lev in range(num_levels):
            groups[lab, lev] = np.flatnonzero((pool.labels == lab) & (pool.level == lev))
    pick = rng.integers(stress.pool_per_intention, size=(num_episodes, num_observations))
    # [N, A + 1, M]: the pool episode behind each modality's observation; without
    # mix_levels every modality's is the same.
    per_modality = groups[labels[:, None, None], levels[:, None, :], pick[..., None]]
    gesture = _gesture_column()
    index = per_modality[..., gesture]
    columns = np.arange(m)
    log_probs = pool.log_probs[per_modality, columns].copy()
    shape = (num_episodes, num_observations)
    corrupt = rng.random(shape) < stress.corrupt_fraction
    which = rng.integers(log_probs.shape[2], size=shape)
    log_probs[corrupt, which[corrupt]] = np.nan
    dropped = rng.random(log_probs.shape[:3]) < stress.dropout
    mask = pool.mask[per_modality, columns] & ~dropped
    unreachable = rng.random(num_episodes) < stress.unreachable_fraction
    shift = np.where(unreachable[:, None, None], [-stress.unreachable_offset, 0.0, 0.0], 0.0)
    quality = None if pool.quality is None else pool.quality[per_modality, columns]
    return Draws(labels=labels, level=level, pool_index=index, log_probs=log_probs,
                 mask=mask, end_points=pool.end_points[index] + shift,
                 hands=pool.hands[index] + shift, unreachable=unreachable, quality=quality)


def _gesture_column() -> int:
    """The modality whose pool episode gives the end points: the gesture, in registry
    order (the first modality if the registry has none)."""
    names = registry.names()
    return names.index("gesture") if "gesture" in names else 0


def checked_observations(draws: Draws) -> tuple[np.ndarray, np.ndarray, int]:
    """Masks non-finite classifier outputs (boundary check, outside ``jit``).

    Returns:
      ``(log_probs, mask, count)``: non-finite rows replaced by zeros and masked (a
      masked gesture also leaves the robot without a wrist end point); ``count`` is the
      number of available (not dropped) outputs that were not finite.
    """
    finite = np.all(np.isfinite(draws.log_probs), axis=-1)
    bad = ~finite & draws.mask
    log_probs = np.where(finite[..., None], draws.log_probs, 0.0).astype(np.float32)
    return log_probs, draws.mask & finite, int(bad.sum())


class Setting(NamedTuple):
    """One gate setting's decisions for the N test episodes, and how it was chosen."""

    kind: str                      # "ungated", "deployed" (the gate the robot runs),
    #                                "coverage" (a coverage target) or "risk" (Learn-then-
    #                                Test at a target risk); thresholds of the last two
    #                                come from the calibration episodes only
    measure: str | None
    coverage_target: float | None
    threshold: float | None
    act: np.ndarray                # [N] bool
    asks: np.ndarray               # [N] int, observation acted on (or max_asks)
    risk_control: RiskControl | None = None  # "risk" (and a risk-deployed gate)


class Calibration(NamedTuple):
    """Calibration episodes for choosing thresholds: drawn like the test episodes, from a
    calibration pool of other world episodes, voices, noise recordings and seeds."""

    log_probs: np.ndarray   # [Nc, A + 1, M, K] (checked: finite, masked where not)
    mask: np.ndarray        # [Nc, A + 1, M]
    labels: np.ndarray      # [Nc] true intention
    quality: np.ndarray | None = None  # [Nc, A + 1, M, Q] quality signals, or None


@jax.jit(static_argnames="measure")
def _decide(fused, measure, thresholds):
    """[C, N] gate decisions for C thresholds on [N, A + 1, K] fused distributions."""
    per_episode = jax.vmap(gate_lib.decide, in_axes=(0, None, None))
    return jax.vmap(per_episode, in_axes=(None, None, 0))(fused, measure, thresholds)


def fuse_observations(log_probs, mask, config: config_dict.ConfigDict, params=None,
                      quality=None) -> jax.Array:
    """[N, A + 1, K] the fused distribution after each observation of each episode
    (``quality`` [N, A + 1, M, Q]: what context-conditioned ``params`` read; the others
    ignore it)."""
    quality = None if quality is None else jnp.asarray(quality)
    return jax.vmap(gate_lib.fused_per_ask, in_axes=(0, 0, None, None, 0))(
        jnp.asarray(log_probs), jnp.asarray(mask), bool(config.gate.pool_asks), params,
        quality)


def sweep(log_probs: np.ndarray, mask: np.ndarray, config: config_dict.ConfigDict,
          calibration: Calibration, params=None, quality: np.ndarray | None = None
          ) -> tuple[list[Setting], np.ndarray]:
    """All gate settings of the sweep (step 4) and the decided intention per observation.

    Every threshold is chosen on ``calibration`` and only applied to the test episodes
    (``log_probs``, ``mask``): changing the test episodes' labels changes no threshold.

    Args:
      log_probs, mask: [N, A + 1, M, K] and [N, A + 1, M] test observations.
      config: the stress config (``gate`` and ``stress`` sections).
      calibration: the calibration episodes.
      params: learned fusion parameters (``jaxintent.reliability``), or ``None`` for the
        Independent Opinion Pool.
      quality: [N, A + 1, M, Q] the test observations' quality signals, or ``None``
        (context-conditioned ``params`` need them; the calibration episodes carry their
        own).

    Returns:
      ``(settings, intentions [N, A + 1])``: the ungated robot, the deployed gate
      (``gate.measure`` at ``gate.threshold``, or with ``stress.deploy = "risk"`` the
      Learn-then-Test threshold for ``stress.alpha``), then per measure one setting per
      coverage target and one per risk target ``stress.alphas``.
    """
    g, s = config.gate, config.stress
    n = log_probs.shape[0]
    # Fused once: every gate setting decides on the same per-observation distributions.
    fused = fuse_observations(log_probs, mask, config, params, quality)
    cal_fused = fuse_observations(calibration.log_probs, calibration.mask, config, params,
                                  calibration.quality)
    cal_wrong = np.asarray(jnp.argmax(cal_fused, -1)) != calibration.labels[:, None]
    intentions = np.asarray(jnp.argmax(fused, axis=-1), np.int32)
    settings = [Setting("ungated", None, None, None, np.ones(n, bool), np.zeros(n, np.int32))]

    def decided(kind, measure, thresholds, targets, controls=None):
        decision = _decide(fused, measure, jnp.asarray(thresholds, jnp.float32))
        for c, (target, threshold) in enumerate(zip(targets, thresholds, strict=True)):
            settings.append(Setting(kind, measure, target, float(threshold),
                                    np.asarray(decision.act[c]), np.asarray(decision.asks[c]),
                                    None if controls is None else controls[c]))

    if s.deploy == "risk":
        control = risk_controlling_threshold(
            np.asarray(metrics.confidence(cal_fused, g.measure)), cal_wrong, s.alpha, s.delta)
        decided("deployed", g.measure, [control.threshold], [None], [control])
    else:
        decided("deployed", g.measure, [float(g.threshold)], [None])
    for measure in s.measures:
        confidence = np.asarray(metrics.confidence(cal_fused, measure))
        decided("coverage", measure,
                gate_lib.calibrate_thresholds(confidence.max(axis=1), s.coverages), s.coverages)
        controls = [risk_controlling_threshold(confidence, cal_wrong, alpha, s.delta)
                    for alpha in s.alphas]
        decided("risk", measure, [c.threshold for c in controls], [None] * len(controls),
                controls)
    return settings, intentions
