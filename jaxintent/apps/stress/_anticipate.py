"""Anticipatory execution: the robot commits before the person has finished, even before
they move.

Each test episode's first observation is also seen as it arrives: its pool episode's
streaming predictions (:class:`~jaxintent.apps.stress._pool.StreamPool`, cut on the
episode's clock at ``stress.anticipation.lead_times`` before the reach's onset, at
``stress.anticipation.fractions`` of the reach, and at the episode's end), with this
draw's dropout and corrupted outputs applied at every cut, are fused as they come
(:func:`jaxintent.online.replay_batch`). The *end* of an episode is when every cue is
over: the reach and the spoken command (on the synchronous timeline, the reach's end);
there the wait-for-the-end gate (the deployed one) decides on the batch prediction. An
**early gate** commits at the first cut before that end whose fused confidence passes
its threshold schedule τ(t):

* ``fixed``: τ(t) = τ₀ at every cut;
* ``deadline``: τ falls linearly in time from τ₀ at the first cut to the
  wait-for-the-end gate's threshold at the episode's end, a deadline-aware rule in the
  spirit of Frazier & Yu (NIPS 2007): the later it gets, the less evidence the robot
  waits for.

Without an early commit the robot does exactly what the wait-for-the-end gate does, asks
included. τ₀ is chosen on the **calibration** episodes alone: the candidate that saves
the most decision time there while its wrong-decision rate stays at or below the
wait-for-the-end gate's on the same calibration episodes (if none does, the early gate
never commits). The test episodes only score the choice.

A committed robot fetches at once. Its handover (``stress.anticipation.handover``, each
mode reported): ``predicted`` begins when the fetch ends, the primitive conditioned on
the latest wrist end-point estimate at that moment (the gesture model's prediction from
the partial reach, or the observed end point if the reach is over by then), open loop
from that instant; ``observed`` waits, lifted object in hand, for the reach to end and is
conditioned on the observed end point (a commit before the reach began has no estimate:
the primitive's prior end point for the intention). The person's true hand is where
success is measured, so a wrong end-point estimate costs a miss. The episode ends (its
completion time, counted from the reach's onset) when the motion ends, but not before the
reach does: ``max(t_commit + motion, reach duration)``; waiting for the end, ``end + asks
* ask_time + motion``, and an abstention costs ``end + max_asks * ask_time``. Time saved is
reported against that, and against a robot that decided at the reach's end with the same
decisions (``time_saved_vs_reach_end_s``: an optimistic baseline, since before the
sentence has ended it could not be as accurate).
"""

from __future__ import annotations

from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from ml_collections import config_dict

from jaxintent import intervals, metrics, online
from jaxintent.apps.stress._draws import Draws, Setting, fuse_observations
from jaxintent.apps.stress._early_gate import (
    SCHEDULES,
    EarlyGateChoice,
    StreamDraws,
    _Baseline,
    _baseline,
    calibrate,
    first_commit,
    schedule,
    stream_draws,
)
from jaxintent.apps.stress._pool import ObservationPool
from jaxintent.apps.stress._simulate import Handovers, simulate_plans
from jaxintent.intervals import Interval
from jaxintent.robot import episode as episode_lib
from jaxintent.timing import Timings


def _plan(controller, stream: StreamDraws, episodes, cuts, intentions, *, handover: str,
          ik_iterations: int):
    """Plans of early commits and the wait before each handover motion.

    ``handover = "predicted"``: the handover motion begins when the fetch ends, conditioned
    on the latest end-point estimate at that moment (the observed end point if the reach is
    over by then). ``"observed"``: it begins no earlier than the reach's end, conditioned on
    the observed end point; the robot holds the lifted object (or its home posture) still
    meanwhile, which the returned wait adds to the episode's time (the simulated plan is the
    same motion without the pause).

    Returns:
      ``(plans, latest [H] the cut whose estimate was used, wait [H] s)``.
    """
    times = stream.times[episodes]
    first = episode_lib.plan_handovers(      # the fetch's duration depends on the intention
        controller, intentions, np.zeros((len(episodes), 3)), stream.hands[episodes],
        np.zeros(len(episodes), bool), ik_iterations=ik_iterations)
    begins = times[np.arange(len(episodes)), cuts] + np.asarray(first.moip_start)
    if handover == "observed":
        latest = np.full(len(episodes), times.shape[1] - 1)
        wait = np.maximum(stream.duration[episodes] - begins, 0.0)
    else:
        latest = np.sum(times <= begins[:, None] + 1e-9, axis=1) - 1      # [H] cut index
        wait = np.zeros(len(episodes))
    ends = stream.end_points[episodes, latest]
    observed = np.all(np.isfinite(ends), axis=-1)
    plans = episode_lib.plan_handovers(
        controller, intentions, np.where(observed[:, None], ends, 0.0),
        stream.hands[episodes], observed, ik_iterations=ik_iterations)
    return plans, latest, wait


class WaitForTheEnd(NamedTuple):
    """The deployed gate, which waits for the reach to end, on the test episodes."""

    schedule: str
    measure: str
    threshold: float
    wrong_decision_rate: float
    wrong_handover_rate: float
    success_rate: float
    asks_per_episode: float
    mean_completion_time_s: float
    mean_reach_duration_s: float
    mean_decision_time_s: float            # from the reach's onset to the episode's end


class EarlyGate(NamedTuple):
    """One calibrated early gate (a schedule and a handover mode) on the test episodes.
    Distributions of per-episode values are ``{"mean", "p05", "p25", "median", "p75",
    "p95"}`` (``None`` where there are none)."""

    schedule: str                          # "fixed" or "deadline"
    measure: str
    tau0: float | None                     # None: never commits early
    tau_end: float                         # the wait-for-the-end gate's threshold
    calibration: EarlyGateChoice           # how τ₀ was chosen on calibration episodes
    early_commit_rate: float
    commit_from_onset_s: dict[str, float] | None   # negative: before the reach began
    commit_before_reach_end_s: dict[str, float] | None
    commits_before_the_reach_began: int
    wrong_early_commit_rate: float
    wrong_decision_rate: float
    wrong_handover_rate: float
    success_rate: float
    missed_rate: float
    asks_per_episode: float
    mean_completion_time_s: float
    time_saved_s: Interval                 # bootstrap over test episodes, against waiting
    #                                        for the episode's end (every cue over)
    # Against a robot that decided at the reach's end, making the same decisions as the
    # one that waits for every cue (an optimistic baseline: before the sentence has ended
    # it could not be as accurate); the same as time_saved_s where the episode ends with
    # the reach (the synchronous timeline).
    time_saved_vs_reach_end_s: Interval
    # Paired over the test episodes: this gate's wrong decisions (handovers of a wrong
    # object) minus those of waiting for the end; an interval above zero means more.
    wrong_decision_rate_vs_waiting: Interval
    wrong_handover_rate_vs_waiting: Interval
    time_saved_s_quantiles: dict[str, float] | None
    handovers_begun_before_the_reach_ended: int
    outcomes: dict[str, int]
    early_handover_motion: dict[str, Any] | None
    handover: str                          # "predicted" or "observed"


class CurvePoint(NamedTuple):
    """One early-gate threshold candidate applied to the test episodes (descriptive)."""

    tau0: float
    early_commit_rate: float
    wrong_decision_rate: float
    wrong_early_commit_rate: float
    mean_time_saved_s: float


class Anticipation(NamedTuple):
    """``stress.json``'s ``anticipation``: early commits against waiting for the end."""

    lead_times: tuple[float, ...]          # s before the reach's onset of the first cuts
    fractions: tuple[float, ...]           # of the reach, the next cuts; then the end
    wait_for_the_end: WaitForTheEnd
    gates: dict[str, EarlyGate]            # "<schedule>/<handover>" -> its figures
    curve: dict[str, tuple[CurvePoint, ...]]  # schedule -> every candidate threshold
    curve_note: str
    planned_handovers: int
    simulated_handovers: int
    stream_accuracy_per_cut: tuple[float, ...]


class _Test(NamedTuple):
    """The test episodes as the early gates see them."""

    labels: np.ndarray       # [N]
    stream: StreamDraws
    early: np.ndarray        # [N, F] the streaming posterior's top intention
    confidence: np.ndarray   # [N, F]
    base: _Baseline          # the wait-for-the-end gate
    base_code: np.ndarray    # [N] its outcome code (ABSTAINED where it abstained)
    base_time: np.ndarray    # [N] s, its completion time from the reach's onset


def anticipate(config: config_dict.ConfigDict, pools: dict[str, ObservationPool],
               drawn: dict[str, Draws], settings: list[Setting],
               intentions: np.ndarray, handovers: Handovers, fusion, timings: Timings, *,
               progress: bool) -> Anticipation:
    """The anticipatory mode's figures (``stress.json``'s ``anticipation``).

    Args:
      config: the full stress config; pools, drawn: the calibration and test pools and
        draws; settings, intentions, handovers: the wait-for-the-end gate sweep and its
        simulated handovers.
      fusion: the fitted fusion (``reliability.Fusion``) or ``None`` (the IOP).
      timings: ``anticipation_plan``, ``anticipation_simulate_compile`` and
        ``anticipation_simulate`` are recorded here.
    """
    s = config.stress
    deployed = next(st for st in settings if st.kind == "deployed")
    _, tau_end = _gate(deployed)
    candidates, chosen = _choose(config, pools["calibration"], drawn["calibration"],
                                 deployed, fusion)
    test = _test(config, pools["test"], drawn["test"], deployed, intentions, handovers,
                 fusion)
    early = test.stream.early
    commits = {kind: first_commit(test.confidence, schedule(kind, chosen[kind].tau0,
                                                            tau_end, test.stream), early)
               for kind in SCHEDULES}
    curve_commits = {kind: [first_commit(test.confidence,
                                         schedule(kind, t, tau_end, test.stream), early)
                            for t in _usable(kind, candidates, tau_end)]
                     for kind in SCHEDULES}
    # Every (episode, cut) that a gate of the curve or a calibrated one commits at is
    # planned once; only the calibrated gates' handovers are simulated.
    n = len(test.labels)
    every = np.concatenate([np.stack([np.arange(n), c], 1) for c in
                            [*commits.values(), *sum(curve_commits.values(), [])]])
    pairs = np.unique(every[every[:, 1] >= 0], axis=0)                      # [H, 2]
    pair_index = np.full(test.confidence.shape, -1)
    pair_index[pairs[:, 0], pairs[:, 1]] = np.arange(len(pairs))
    chosen_pairs = np.unique(np.concatenate([pair_index[np.arange(n), c][c >= 0]
                                             for c in commits.values()]))
    rows, motions = {}, {}
    for mode in s.anticipation.handover:
        with timings.timed("anticipation_plan"):
            plans, latest, wait = _plan(handovers.controller, test.stream, pairs[:, 0],
                                        pairs[:, 1], test.early[pairs[:, 0], pairs[:, 1]],
                                        handover=mode,
                                        ik_iterations=int(config.robot.ik_iterations))
            jax.block_until_ready(plans)
        motions[mode] = (np.asarray(plans.measure_time)
                         - float(handovers.controller.limits.settle_time) + wait)
        outcome = _simulate(config, handovers, plans, chosen_pairs,
                            test.labels[pairs[chosen_pairs, 0]], timings, progress=progress)
        simulated = np.full(len(pairs), -1)
        simulated[chosen_pairs] = np.arange(len(chosen_pairs))
        for kind, commit in commits.items():
            rows[f"{kind}/{mode}"] = _gate_row(kind, commit, chosen[kind], tau_end, test,
                                               pair_index, motions[mode], outcome, simulated,
                                               latest, config, mode)
    first_mode = s.anticipation.handover[0]
    curve = {kind: tuple(_curve_point(t, c, test, pair_index, motions[first_mode])
                         for t, c in zip(_usable(kind, candidates, tau_end),
                                         curve_commits[kind], strict=True))
             for kind in SCHEDULES}
    return Anticipation(
        lead_times=tuple(float(t) for t in s.anticipation.lead_times),
        fractions=tuple(float(f) for f in s.anticipation.fractions),
        wait_for_the_end=_wait_row(test, deployed),
        gates=rows, curve=curve,
        curve_note="every early-gate threshold candidate applied to the test episodes "
                   "(descriptive: nothing is chosen from it); time from the planned motions "
                   f"(handover: {first_mode}), wrong decisions before simulation",
        planned_handovers=int(len(pairs)) * len(s.anticipation.handover),
        simulated_handovers=int(len(chosen_pairs)) * len(s.anticipation.handover),
        stream_accuracy_per_cut=tuple(float(np.mean(test.early[:, f] == test.labels))
                                      for f in range(test.early.shape[1])))


def _usable(kind: str, candidates, tau_end: float) -> list[float]:
    """The candidates a schedule can use (a deadline gate only falls, never rises)."""
    return [float(t) for t in candidates if kind == "fixed" or t >= tau_end]


def _gate(deployed: Setting) -> tuple[str, float]:
    """The deployed gate's confidence measure and threshold (only the ungated setting has
    neither)."""
    if deployed.measure is None or deployed.threshold is None:
        raise ValueError(f"the {deployed.kind!r} gate setting has no measure and threshold")
    return deployed.measure, float(deployed.threshold)


def _choose(config, pool, draws: Draws, deployed: Setting, fusion):
    """The threshold candidates and each schedule's τ₀, from the calibration episodes."""
    s, g = config.stress, config.gate
    stream = stream_draws(pool, draws)
    fused = online.replay_grid(stream.times, stream.log_probs, stream.mask, fusion=fusion)
    measure, threshold = _gate(deployed)
    confidence = np.asarray(metrics.confidence(jnp.asarray(fused), measure))
    base = _baseline(fuse_observations(draws.outputs, config, fusion), threshold, measure)
    levels = np.linspace(0.5, 1.0, int(s.anticipation.thresholds))
    candidates = np.unique(np.quantile(confidence[stream.early], levels))
    chosen = {kind: calibrate(kind, confidence, fused, base, draws.labels, stream,
                              threshold, candidates,
                              float(g.ask_time), int(g.max_asks))
              for kind in SCHEDULES}
    return candidates, chosen


def _test(config, pool, draws, deployed: Setting, intentions, handovers: Handovers,
          fusion) -> _Test:
    """The test episodes' streams and what the wait-for-the-end gate did with them."""
    stream = stream_draws(pool, draws)
    fused = online.replay_grid(stream.times, stream.log_probs, stream.mask, fusion=fusion)
    n = len(draws.labels)
    base = _Baseline(deployed.act, deployed.asks,
                     np.where(deployed.act, intentions[np.arange(n), deployed.asks], -1))
    pair = handovers.pair_id[np.arange(n), deployed.asks]
    code = np.full(n, episode_lib.ABSTAINED)
    code[deployed.act] = handovers.outcome.code[pair[deployed.act]]
    motion = np.where(deployed.act, handovers.outcome.motion_time[pair], 0.0)
    asks = np.where(deployed.act, deployed.asks, int(config.gate.max_asks))
    return _Test(draws.labels, stream, np.argmax(fused, axis=-1),
                 np.asarray(metrics.confidence(jnp.asarray(fused), _gate(deployed)[0])), base,
                 code, stream.end + asks * float(config.gate.ask_time) + motion)


def _simulate(config, handovers: Handovers, plans, chosen, labels, timings: Timings, *,
              progress: bool):
    """Simulates the chosen plans with the stress test's backend; their outcomes."""
    if not len(chosen):
        return None
    selected = jax.tree.map(lambda x: np.asarray(x)[chosen], plans)
    controller = handovers.controller
    sim, _, _ = simulate_plans(config, handovers.scene, controller, selected, timings,
                               stage="anticipation_simulate", desc="early commits",
                               progress=progress)
    return jax.tree.map(np.asarray, episode_lib.outcomes(controller, selected, sim.monitor,
                                                         labels))


def _completion(commit, test: _Test, pair_index, motion):
    """``(completion time [N], committed [N], pair [N])`` of an early gate's commits."""
    n = len(commit)
    committed = commit >= 0
    at = pair_index[np.arange(n), np.maximum(commit, 0)]
    t_commit = test.stream.times[np.arange(n), np.maximum(commit, 0)]
    early_time = np.maximum(t_commit + motion[np.maximum(at, 0)], test.stream.duration)
    return np.where(committed, early_time, test.base_time), committed, at


def _wrong(commit, test: _Test) -> tuple[np.ndarray, np.ndarray]:
    """``(wrong decision [N], wrong early commit [N])``."""
    committed = commit >= 0
    intention = test.early[np.arange(len(commit)), np.maximum(commit, 0)]
    early_wrong = committed & (intention != test.labels)
    late_wrong = ~committed & test.base.act & (test.base.intention != test.labels)
    return early_wrong | late_wrong, early_wrong


def _gate_row(kind, commit, chosen, tau_end, test: _Test, pair_index, motion, outcome,
              simulated, latest, config, handover: str) -> EarlyGate:
    """One calibrated early gate's figures on the test episodes."""
    times, committed, at = _completion(commit, test, pair_index, motion)
    codes = test.base_code.copy()
    if committed.any():
        codes[committed] = outcome.code[simulated[at[committed]]]
    wrong, early_wrong = _wrong(commit, test)
    stream = test.stream
    t_commit = stream.times[committed, commit[committed]]
    rows = np.flatnonzero(committed)
    # A handover motion begun on an end-point estimate, not on the observed end point.
    early_start = int(np.sum(stream.times[rows, latest[at[committed]]]
                             < stream.duration[rows] - 1e-9))
    return EarlyGate(
        schedule=kind, measure=config.gate.measure, tau0=_finite(chosen.tau0),
        tau_end=tau_end, calibration=chosen, early_commit_rate=float(committed.mean()),
        commit_from_onset_s=_quantiles(t_commit),
        commit_before_reach_end_s=_quantiles(stream.duration[committed] - t_commit),
        commits_before_the_reach_began=int(np.sum(t_commit < 0)),
        wrong_early_commit_rate=float(early_wrong.mean()),
        wrong_decision_rate=float(wrong.mean()),
        wrong_handover_rate=float(np.mean(codes == episode_lib.WRONG_OBJECT)),
        success_rate=float(np.mean(codes == episode_lib.SUCCESS)),
        missed_rate=float(np.mean(codes == episode_lib.MISSED)),
        asks_per_episode=float(np.mean(np.where(committed, 0, test.base.asks))),
        mean_completion_time_s=float(times.mean()),
        time_saved_s=intervals.bootstrap(test.base_time - times, seed=0),
        time_saved_vs_reach_end_s=intervals.bootstrap(
            test.base_time - (stream.end - stream.duration) - times, seed=0),
        wrong_decision_rate_vs_waiting=intervals.paired_bootstrap(
            wrong.astype(float), (test.base.act & (test.base.intention != test.labels))
            .astype(float), seed=1),
        wrong_handover_rate_vs_waiting=intervals.paired_bootstrap(
            (codes == episode_lib.WRONG_OBJECT).astype(float),
            (test.base_code == episode_lib.WRONG_OBJECT).astype(float), seed=2),
        time_saved_s_quantiles=_quantiles(test.base_time - times),
        handovers_begun_before_the_reach_ended=early_start,
        outcomes={name: int(np.sum(codes == i)) for i, name in enumerate(episode_lib.OUTCOMES)},
        early_handover_motion=(_motion_quality(outcome, simulated[at[committed]])
                               if committed.any() else None),
        handover=handover)


def _curve_point(tau0, commit, test: _Test, pair_index, motion) -> CurvePoint:
    times, committed, _ = _completion(commit, test, pair_index, motion)
    wrong, early_wrong = _wrong(commit, test)
    return CurvePoint(tau0=float(tau0), early_commit_rate=float(committed.mean()),
                      wrong_decision_rate=float(wrong.mean()),
                      wrong_early_commit_rate=float(early_wrong.mean()),
                      mean_time_saved_s=float(np.mean(test.base_time - times)))


def _wait_row(test: _Test, deployed: Setting) -> WaitForTheEnd:
    base = test.base
    measure, threshold = _gate(deployed)
    return WaitForTheEnd(
        schedule="wait_for_the_end", measure=measure, threshold=threshold,
        wrong_decision_rate=float(np.mean(base.act & (base.intention != test.labels))),
        wrong_handover_rate=float(np.mean(test.base_code == episode_lib.WRONG_OBJECT)),
        success_rate=float(np.mean(test.base_code == episode_lib.SUCCESS)),
        asks_per_episode=float(np.mean(base.asks)),
        mean_completion_time_s=float(test.base_time.mean()),
        mean_reach_duration_s=float(test.stream.duration.mean()),
        mean_decision_time_s=float(test.stream.end.mean()))


def _finite(x: float) -> float | None:
    return float(x) if np.isfinite(x) else None  # None: the early gate never commits


def _quantiles(x) -> dict[str, float] | None:
    x = np.asarray(x, np.float64)
    if x.size == 0:
        return None
    q = np.quantile(x, [0.05, 0.25, 0.5, 0.75, 0.95])
    return {"mean": float(x.mean()), "p05": float(q[0]), "p25": float(q[1]),
            "median": float(q[2]), "p75": float(q[3]), "p95": float(q[4])}


def _motion_quality(outcome, rows: np.ndarray) -> dict[str, Any]:
    moved = outcome.motion_time[rows] > 0
    jerk = outcome.peak_jerk[rows][moved]
    return {"handovers": int(len(rows)),
            "joint_limit_violation_episodes": int(np.sum(outcome.limit_violations[rows] > 0)),
            "velocity_limit_violation_episodes": int(np.sum(outcome.speed_violations[rows] > 0)),
            "peak_joint_jerk_rad_s3": {"median": float(np.median(jerk)),
                                       "max": float(np.max(jerk))} if jerk.size else None,
            "hand_distance_m_median": float(np.nanmedian(outcome.distance[rows])),
            "nan_states": int(np.sum(~outcome.finite[rows]))}
