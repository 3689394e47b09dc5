"""The handover robot: a 7-DoF Panda-like arm that acts on the fused intention distribution.

A gate (:mod:`~jaxintent.robot.gate`) decides on the fused distribution whether to act,
ask again or abstain; the robot then fetches the object and hands it over along the
gesture model's interaction primitive conditioned on the person's wrist
(:mod:`~jaxintent.robot.episode`), simulated in one scene (:mod:`~jaxintent.robot.scene`)
by MuJoCo C or MJX (:mod:`~jaxintent.robot.backends`). The stress test
(:mod:`jaxintent.apps.stress`, an application) runs many such episodes drawn from the kitchen
world; the arm's kinematics live in :mod:`jaxintent.arm`. One batch of handovers::

    scene = robot.build_scene(scenario)
    controller = robot.make_controller(scene, moip, robot.default_config(),
                                       scenario.robot_base, scenario.robot_yaw)
    plans = robot.plan_handovers(controller, intentions, wrist_end_points, hands)
    sim = robot.MujocoBackend(scene).simulate(controller, plans, num_steps)
    result = robot.outcomes(controller, plans, sim.monitor, true_intentions)
"""

from jaxintent.robot import backends, episode, gate, risk, scene
from jaxintent.robot.backends import BACKENDS, MjxBackend, MujocoBackend, Simulation, make_backend
from jaxintent.robot.episode import (
    OUTCOMES,
    Controller,
    HandoverPlan,
    Monitor,
    Outcome,
    default_config,
    make_controller,
    num_steps,
    outcomes,
    plan_handover,
    plan_handovers,
    reference,
)
from jaxintent.robot.gate import Decision, calibrate_thresholds
from jaxintent.robot.risk import RiskControl, risk_at, risk_controlling_threshold
from jaxintent.robot.scene import Scene, build_scene

__all__ = [
    "BACKENDS", "OUTCOMES", "Controller", "Decision", "HandoverPlan", "MjxBackend", "Monitor",
    "MujocoBackend", "Outcome", "RiskControl", "Scene", "Simulation", "backends",
    "build_scene", "calibrate_thresholds", "default_config", "episode", "gate",
    "make_backend", "make_controller", "num_steps", "outcomes", "plan_handover",
    "plan_handovers", "reference", "risk", "risk_at", "risk_controlling_threshold", "scene",
]
