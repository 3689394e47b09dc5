"""Simulating the handovers the gate settings act on, and their rates and motion quality."""

from __future__ import annotations

import os
from typing import NamedTuple

import jax
import numpy as np
from ml_collections import config_dict

from jaxintent import progress as progress_lib
from jaxintent.apps.stress._draws import Draws, Setting
from jaxintent.apps.stress._results import BadInput, GateRow, RobotSummary, SimulationSummary
from jaxintent.pipeline import registry
from jaxintent.robot import episode as episode_lib
from jaxintent.robot.backends import Simulation, make_backend
from jaxintent.robot.scene import Scene, build_scene
from jaxintent.scenario import Scenario
from jaxintent.timing import Timings

# The modality whose parameters plan the handover (the interaction primitives) and whose
# observation gives the wrist end point the handover is conditioned on.
PLANNER = "gesture"


class Handovers(NamedTuple):
    """Every (episode, observation) pair some gate setting acted on, simulated once."""

    pair_id: np.ndarray            # [N, A + 1] index of the pair's handover, -1 if none
    outcome: episode_lib.Outcome   # [H] per simulated handover (numpy)
    plans: episode_lib.HandoverPlan
    simulation: Simulation
    scene: Scene
    controller: episode_lib.Controller
    devices: list[str] | None      # MJX: the devices sharded over
    threads: int | None            # MuJoCo C: rollout threads


def simulate_acted(config: config_dict.ConfigDict, settings: list[Setting],
                   intentions: np.ndarray, draws: Draws, moip, scenario: Scenario,
                   timings: Timings, *, progress: bool) -> Handovers:
    """Plans and simulates each (episode, observation) pair that some setting acts on.

    Args:
      config: the full stress config; settings: from ``sweep``; intentions: [N, A + 1]
        the decided intention per observation; draws: the episodes (a masked gesture
        leaves the robot without the wrist's end point); moip: the gesture model.
      timings: ``plan``, ``simulate_compile`` and ``simulate`` are recorded here.
    """
    acted = np.zeros(intentions.shape, bool)
    for setting in settings:
        acted[np.flatnonzero(setting.act), setting.asks[setting.act]] = True
    pairs = np.argwhere(acted)                                             # [H, 2]
    n_idx, a_idx = pairs[:, 0], pairs[:, 1]
    planner = registry.names().index(PLANNER)

    scene = build_scene(scenario, tuple(config.robot.offers_arm))
    controller = episode_lib.make_controller(scene, moip, config.robot, scenario.robot_base,
                                             scenario.robot_yaw)
    with timings.timed("plan"):
        plans = episode_lib.plan_handovers(
            controller, intentions[n_idx, a_idx], draws.end_points[n_idx, a_idx],
            draws.hands[n_idx, a_idx], draws.outputs.mask[n_idx, a_idx, planner],
            ik_iterations=int(config.robot.ik_iterations))
        jax.block_until_ready(plans)
    simulation, devices, threads = simulate_plans(
        config, scene, controller, plans, timings, stage="simulate",
        desc="simulating", progress=progress)
    outcome = jax.tree.map(np.asarray, episode_lib.outcomes(
        controller, plans, simulation.monitor, draws.labels[n_idx]))
    pair_id = np.full(intentions.shape, -1)
    pair_id[n_idx, a_idx] = np.arange(len(pairs))
    return Handovers(pair_id, outcome, plans, simulation, scene, controller, devices, threads)


def simulate_plans(config: config_dict.ConfigDict, scene: Scene,
                   controller: episode_lib.Controller, plans: episode_lib.HandoverPlan,
                   timings: Timings, *, stage: str, desc: str, progress: bool
                   ) -> tuple[Simulation, list[str] | None, int | None]:
    """Simulates ``plans`` with ``stress.simulation.backend`` (a progress bar named ``desc``), timed
    as ``<stage>_compile`` (MJX's compilation) and ``stage`` (the rest: simulation, setup
    and transfers).

    Returns:
      ``(simulation, devices, threads)``: MJX's devices, MuJoCo C's rollout threads.
    """
    s = config.stress.simulation
    steps = episode_lib.num_steps(plans, float(scene.model.opt.timestep),
                                  int(config.robot.step_block))
    options = {"chunk_size": int(s.chunk_size)} if s.backend == "mujoco" else {}
    backend = make_backend(s.backend, scene, **options)
    whole = Timings()
    try:
        with whole.timed(stage), progress_lib.bar(
                total=int(np.shape(plans.intention)[0]), desc=f"{desc} ({s.backend})",
                unit="handover", disable=not progress) as bar:
            simulation = backend.simulate(controller, plans, steps, progress=bar)
    finally:
        backend.close()
    timings.update({f"{stage}_compile": simulation.compile_time,
                    stage: whole.seconds[stage] - simulation.compile_time})
    return (simulation, [str(d) for d in getattr(backend, "devices", [])] or None,
            getattr(backend, "nthread", None))


def gate_row(setting: Setting, handovers: Handovers, ask_time: float, labels: np.ndarray,
             intentions: np.ndarray) -> GateRow:
    """Rates of one gate setting over all N episodes (labels [N], intentions [N, A + 1])."""
    pair_id, outcome = handovers.pair_id, handovers.outcome
    n = len(setting.act)
    pair = pair_id[np.arange(n), setting.asks]
    codes = np.full(n, episode_lib.ABSTAINED)
    codes[setting.act] = outcome.code[pair[setting.act]]
    counts = {name: int(np.sum(codes == i)) for i, name in enumerate(episode_lib.OUTCOMES)}
    handed = setting.act & (codes != episode_lib.UNREACHABLE) & (codes != episode_lib.INVALID)
    motion = np.where(setting.act, outcome.motion_time[pair], 0.0)
    wrong = setting.act & (intentions[np.arange(n), setting.asks] != labels)
    return GateRow(
        kind=setting.kind, measure=setting.measure, coverage_target=setting.coverage_target,
        threshold=setting.threshold, coverage=float(setting.act.mean()),
        wrong_decision_rate=float(wrong.mean()),
        wrong_handover_rate=counts["wrong_object"] / n,
        wrong_handover_risk=counts["wrong_object"] / max(int(handed.sum()), 1),
        success_rate=counts["success"] / n, asks_per_episode=float(setting.asks.mean()),
        mean_interaction_time_s=float(np.mean(setting.asks * ask_time + motion)),
        outcomes=counts, risk_control=setting.risk_control)


def robot_summary(handovers: Handovers) -> RobotSummary:
    """Motion quality over every simulated handover."""
    outcome, simulation, scene = handovers.outcome, handovers.simulation, handovers.scene
    intentions = handovers.plans.intention
    moved = outcome.motion_time > 0
    reached = np.isfinite(outcome.arrival_time)

    def spread(x):  # median and maximum
        return {"median": float(np.median(x)), "max": float(np.max(x))} if moved.any() else None

    return RobotSummary(
        handovers=int(len(outcome.code)),
        joint_limit_violation_episodes=int(np.sum(outcome.limit_violations > 0)),
        velocity_limit_violation_episodes=int(np.sum(outcome.speed_violations > 0)),
        peak_speed_ratio_max=float(np.max(outcome.peak_speed_ratio)),
        peak_joint_jerk_rad_s3=spread(outcome.peak_jerk[moved]),
        hand_distance_m={"median": float(np.nanmedian(outcome.distance[moved])),
                         "p95": float(np.nanpercentile(outcome.distance[moved], 95))}
        if moved.any() else None,
        motion_time_s=spread(outcome.motion_time[moved]),
        arrival_time_s_median=float(np.median(outcome.arrival_time[reached]))
        if reached.any() else None,
        grasp_failures=int(np.sum((outcome.held < 0) & moved
                                  & scene.carries_object[np.asarray(intentions)])),
        nan_states=int(np.sum(~outcome.finite)),
        timestep_s=float(scene.model.opt.timestep),
        steps_per_handover=simulation.num_steps)


def bad_input(draws: Draws, handovers: Handovers) -> BadInput:
    """Counts of the failure paths the stress test exercises."""
    code = handovers.outcome.code
    return BadInput(nan_classifier_outputs_masked=int(draws.nan_outputs),
                    episodes_moved_out_of_reach=int(draws.unreachable.sum()),
                    unreachable_handovers=int(np.sum(code == episode_lib.UNREACHABLE)),
                    invalid_handovers=int(np.sum(code == episode_lib.INVALID)),
                    nan_states=int(np.sum(~handovers.outcome.finite)))


def simulation_summary(config: config_dict.ConfigDict, handovers: Handovers
                       ) -> SimulationSummary:
    """How much was simulated, how fast, on what."""
    sim = handovers.simulation
    return SimulationSummary(
        backend=config.stress.simulation.backend, handovers=int(len(handovers.outcome.code)),
        steps_per_handover=sim.num_steps, env_steps=sim.env_steps, wall_time_s=sim.wall_time,
        env_steps_per_s=sim.env_steps / sim.wall_time, compile_time_s=sim.compile_time,
        devices=handovers.devices, threads=handovers.threads, processes=jax.process_count(),
        # What ran it, so that a result file names its machine (a GPU's model).
        machine={"jax_backend": jax.default_backend(),
                 "device_kinds": sorted({d.device_kind for d in jax.devices()}),
                 "cpus": os.cpu_count()})
