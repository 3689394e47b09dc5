"""What a simulated episode shows: the step monitor and the episode's outcome."""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from jaxintent.arm import kinematics
from jaxintent.robot._controller import Controller
from jaxintent.robot._plan import HandoverPlan

# Outcome codes of an episode (Outcome.code); OUTCOMES[code] is the name.
SUCCESS, WRONG_OBJECT, MISSED, ABSTAINED, UNREACHABLE, INVALID = range(6)
OUTCOMES = ("success", "wrong_object", "missed", "abstained", "unreachable", "invalid")


class Monitor(NamedTuple):
    """What one episode's run has shown so far; updated once per simulation step."""

    step: jax.Array              # [] int32 steps seen
    qvel_1: jax.Array            # [7] joint velocities one step ago
    qvel_2: jax.Array            # [7] two steps ago
    peak_jerk: jax.Array         # [] rad/s³, max over joints and time of |d³q/dt³|
    peak_speed_ratio: jax.Array  # [] max over joints and time of |q̇| / velocity limit
    speed_violations: jax.Array  # [] int32 steps with a joint over its velocity limit
    limit_violations: jax.Array  # [] int32 steps with a joint outside its range
    peak_limit_excess: jax.Array  # [] rad, farthest any joint went beyond its range
    grasp_point: jax.Array       # [3] tool centre when the gripper closed (NaN: never)
    final_offset: jax.Array      # [3] tool centre in the hand frame at the measure time
    arrival_time: jax.Array      # [] s, first time within success radius of the hand (inf)
    finite: jax.Array            # [] bool: every state and sensor value so far was finite


def monitor_init(dtype=jnp.float32) -> Monitor:
    """The monitor before the first step (the arm starts at rest)."""
    zeros7 = jnp.zeros(kinematics.NUM_JOINTS, dtype)
    nan3 = jnp.full(3, jnp.nan, dtype)
    zero, int0 = jnp.zeros((), dtype), jnp.zeros((), jnp.int32)
    return Monitor(step=int0, qvel_1=zeros7, qvel_2=zeros7, peak_jerk=zero,
                   peak_speed_ratio=zero, speed_violations=int0, limit_violations=int0,
                   peak_limit_excess=zero, grasp_point=nan3, final_offset=nan3,
                   arrival_time=jnp.full((), jnp.inf, dtype), finite=jnp.ones((), bool))


def monitor_update(controller: Controller, plan: HandoverPlan, monitor: Monitor,
                   qpos: jax.Array, qvel: jax.Array, end_effector: jax.Array,
                   end_effector_in_hand: jax.Array) -> Monitor:
    """Accounts for one simulation step.

    Args:
      controller, plan: the episode's.
      monitor: the state so far.
      qpos, qvel: [7] the state after the step.
      end_effector, end_effector_in_hand: [3] the sensors of that step (MuJoCo computes
        them from the state before integrating, on both backends alike).
    """
    c, m = controller, monitor
    dtype = monitor.peak_jerk.dtype
    qpos, qvel = qpos.astype(dtype), qvel.astype(dtype)
    end_effector = end_effector.astype(dtype)
    end_effector_in_hand = end_effector_in_hand.astype(dtype)
    t = (m.step + 1).astype(dtype) * c.timestep
    dt = c.timestep
    jerk = jnp.max(jnp.abs(qvel - 2 * m.qvel_1 + m.qvel_2)) / dt**2
    ratio = jnp.max(jnp.abs(qvel) / c.velocity_limit)
    excess = jnp.max(jnp.maximum(c.lower - qpos, qpos - c.upper))
    # Sensors lag the state by one step: the sensor of this step belongs to time t - dt.
    at_grasp = jnp.abs(t - dt - plan.grasp_time) < 0.5 * dt
    at_measure = jnp.abs(t - dt - plan.measure_time) < 0.5 * dt
    inside = jnp.linalg.norm(end_effector_in_hand) <= c.limits.success_radius
    handing = t - dt >= plan.moip_start
    finite = (jnp.all(jnp.isfinite(qpos)) & jnp.all(jnp.isfinite(qvel))
              & jnp.all(jnp.isfinite(end_effector)) & jnp.all(jnp.isfinite(end_effector_in_hand)))
    return Monitor(
        step=m.step + 1, qvel_1=qvel, qvel_2=m.qvel_1,
        peak_jerk=jnp.where(m.step >= 1, jnp.maximum(m.peak_jerk, jerk), m.peak_jerk),
        peak_speed_ratio=jnp.maximum(m.peak_speed_ratio, ratio),
        speed_violations=m.speed_violations + (ratio > 1).astype(jnp.int32),
        limit_violations=m.limit_violations + (excess > 0).astype(jnp.int32),
        peak_limit_excess=jnp.maximum(m.peak_limit_excess, excess),
        grasp_point=jnp.where(at_grasp, end_effector, m.grasp_point),
        final_offset=jnp.where(at_measure, end_effector_in_hand, m.final_offset),
        arrival_time=jnp.where(inside & handing & jnp.isinf(m.arrival_time), t - dt,
                               m.arrival_time),
        finite=m.finite & finite)


@jax.jit
def monitor_states(controller: Controller, plans: HandoverPlan, qpos, qvel, end_effector,
                   end_effector_in_hand) -> Monitor:
    """Runs the monitor over recorded states of B episodes (``lax.scan`` over steps).

    Args:
      controller: the episodes' controller; plans: B plans.
      qpos, qvel: [B, T, 7] the state after each step.
      end_effector, end_effector_in_hand: [B, T, 3] the sensors of each step.

    Returns:
      The final :class:`Monitor` of each episode (a leading [B] axis).
    """

    def one(plan, q, v, ee, eeh):
        def step(m, x):
            return monitor_update(controller, plan, m, *x), None

        return jax.lax.scan(step, monitor_init(controller.home.dtype), (q, v, ee, eeh))[0]

    return jax.vmap(one)(plans, qpos, qvel, end_effector, end_effector_in_hand)


class Outcome(NamedTuple):
    """The result of one handover episode (batched: a leading axis on every field)."""

    code: jax.Array              # [] int, index into OUTCOMES
    handed: jax.Array            # [] int, the intention whose object (or the arm offer) the
    #                              robot presented; -1 if nothing (grasp failed, no action)
    held: jax.Array              # [] int, the object held after the grasp, -1 if none
    distance: jax.Array          # [] m, tool centre to the hand at the measure time
    peak_jerk: jax.Array         # [] rad/s³
    peak_speed_ratio: jax.Array  # [] of the velocity limits
    speed_violations: jax.Array  # [] int steps
    limit_violations: jax.Array  # [] int steps
    motion_time: jax.Array       # [] s, the planned motion (fetch and handover)
    arrival_time: jax.Array      # [] s, first reaching the hand (inf: never)
    finite: jax.Array            # [] bool, no NaN/inf in the simulated state


def outcome(controller: Controller, plan: HandoverPlan, monitor: Monitor,
            label: jax.Array) -> Outcome:
    """Classifies one simulated episode against the person's true intention ``label``.

    * ``invalid``: the plan was invalid (a non-finite input) or the simulation produced
      NaN/inf; ``unreachable``: the hand was out of the arm's reach (the robot did not move);
    * ``wrong_object``: the robot presented something the person did not want (a wrong
      object, or its arm when an object was wanted, or an object when help was);
    * ``success``: it presented what was wanted within ``success_radius`` of the hand;
    * ``missed``: anything else (the grasp failed, or the hand was not reached).

    Abstentions are decided by the gate and never simulated (see
    :func:`jaxintent.robot.gate`).
    """
    c = controller
    distances = jnp.linalg.norm(c.object_positions - monitor.grasp_point[None, :], axis=1)
    distances = jnp.where(c.carries_object, distances, jnp.inf)
    nearest = jnp.argmin(distances)
    held = jnp.where(distances[nearest] <= c.limits.grasp_radius, nearest, -1)
    handed = jnp.where(c.carries_object[plan.intention], held, plan.intention)
    distance = jnp.linalg.norm(monitor.final_offset)
    delivered = distance <= c.limits.success_radius
    code = jnp.where(handed < 0, MISSED,
                     jnp.where(handed != label, WRONG_OBJECT,
                               jnp.where(delivered, SUCCESS, MISSED)))
    code = jnp.where(plan.reachable, code, UNREACHABLE)
    code = jnp.where(plan.valid & monitor.finite, code, INVALID)
    return Outcome(code=code.astype(jnp.int32), handed=handed.astype(jnp.int32),
                   held=held.astype(jnp.int32), distance=distance,
                   peak_jerk=monitor.peak_jerk, peak_speed_ratio=monitor.peak_speed_ratio,
                   speed_violations=monitor.speed_violations,
                   limit_violations=monitor.limit_violations,
                   motion_time=plan.measure_time - c.limits.settle_time,
                   arrival_time=monitor.arrival_time, finite=monitor.finite)


@jax.jit
def _outcomes(controller, plans, monitor, labels):
    return jax.vmap(outcome, in_axes=(None, 0, 0, 0))(controller, plans, monitor, labels)


def outcomes(controller: Controller, plans: HandoverPlan, monitor: Monitor, labels
             ) -> Outcome:
    """:func:`outcome` of B episodes at once (``labels``: [B] true intentions)."""
    return _outcomes(controller, plans, monitor, jnp.asarray(labels, jnp.int32))
