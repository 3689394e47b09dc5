"""A handover's plan: fetch segments and the conditioned primitive, and its reference."""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jaxintent.arm import kinematics
from jaxintent.arm.kinematics import MINIMUM_JERK_PEAK_SPEED, minimum_jerk
from jaxintent.gesture import MoIPParams, condition_on_end_point, promp, robot_primitive
from jaxintent.robot._controller import Controller

NUM_PICK_SEGMENTS = 4              # reach above, descend, close the gripper, lift
_PHASE_GRID = 65                   # samples of phase used to find the peak joint speed
_WEIGHT_RIDGE = 1e-6               # recovers the conditioned mean's basis weights exactly


class HandoverPlan(NamedTuple):
    """One episode's reference trajectory and the times its monitor needs."""

    start: jax.Array           # [7] joint pose at t = 0
    knots: jax.Array           # [S] start time of each fetch segment (s)
    durations: jax.Array       # [S] duration of each fetch segment (s; 0 = skipped)
    deltas: jax.Array          # [S, 7] joint displacement of each fetch segment
    moip_start: jax.Array      # [] s, when the handover motion starts
    moip_duration: jax.Array   # [] s
    moip_weights: jax.Array    # [7, B] basis weights of the conditioned mean m(z)
    moip_origin: jax.Array     # [7] m(0)
    moip_offset: jax.Array     # [7] q_lift − m(0), faded out over the handover
    centers: jax.Array         # [B] basis centres (from the gesture model)
    width: jax.Array           # [] basis width
    lower: jax.Array           # [7] soft joint limits the reference is clipped to
    upper: jax.Array           # [7]
    grasp_time: jax.Array      # [] s when the gripper closes; -1 if no object is fetched
    measure_time: jax.Array    # [] s when success is measured (end + settle time)
    hand: jax.Array            # [3] where the person holds out the hand (m)
    intention: jax.Array       # [] int, the intention acted upon
    reachable: jax.Array       # [] bool: the IK reaches the hand within reach_tolerance
    valid: jax.Array           # [] bool: every input and planned number is finite
    #                            (unless valid and reachable, the plan holds the home
    #                            posture: never a NaN into the simulator)
    plan_error: jax.Array      # [] m, forward kinematics of the final pose to the hand



def plan_handover(controller: Controller, intention: jax.Array, end_point: jax.Array,
                  hand: jax.Array, observed: jax.Array | bool = True, *,
                  ik_iterations: int = 150) -> HandoverPlan:
    """The reference of one handover episode.

    Args:
      controller: from :func:`make_controller`.
      intention: [] int, the intention the gate decided.
      end_point: [3] the person's observed wrist end point (what the primitive is
        conditioned on).
      hand: [3] where the person's hand is (the handover target, m).
      observed: [] bool; False when the wrist was not tracked (the gesture modality
        dropped out): the robot then follows the unconditioned primitive of the
        intention (the mean of its demonstrations) and ``end_point`` is ignored.
      ik_iterations: IK steps of the reachability check (static).

    Returns:
      The :class:`HandoverPlan`. If any input is not finite (``valid`` False) or the hand
      is out of reach (``reachable`` False), the plan holds the home posture.
    """
    c, lim = controller, controller.limits
    dtype = c.home.dtype
    carries = c.carries_object[intention]
    home, above, grasp = c.home, c.above[intention], c.grasp[intention]
    waypoints = jnp.stack([home, above, grasp, grasp, above])
    deltas = jnp.where(carries, waypoints[1:] - waypoints[:-1], 0.0)       # [S, 7]
    moving = jnp.max(MINIMUM_JERK_PEAK_SPEED * jnp.abs(deltas)
                     / (lim.velocity_fraction * c.velocity_limit)[None, :], axis=1)
    durations = jnp.maximum(moving, lim.min_segment_time).at[2].set(lim.grasp_time)
    durations = jnp.where(carries, durations, 0.0)
    knots = jnp.cumsum(durations) - durations
    moip_start = jnp.sum(durations)
    q_lift = home + jnp.sum(deltas, axis=0)

    observed = jnp.asarray(observed, bool)
    mean, _ = condition_on_end_point(c.moip, intention,
                                     jnp.where(observed, end_point, 0.0))   # [T_r, 7]
    conditioned = promp.fit_weights(mean, c.moip.centers, c.moip.width, _WEIGHT_RIDGE)
    prior = robot_primitive(c.moip, intention).mean.reshape(conditioned.shape)
    weights = jnp.where(observed, conditioned, prior)
    origin = _basis(c.moip, jnp.zeros((), dtype)) @ weights.T
    offset = q_lift - origin
    z = jnp.linspace(0.0, 1.0, _PHASE_GRID, dtype=dtype)
    speed = jax.vmap(jax.jacfwd(lambda s: _handover_term(c.moip, weights, origin, offset, s)))(z)
    duration = jnp.maximum(c.moip.robot_duration[intention], jnp.max(
        jnp.abs(speed) / (lim.velocity_fraction * c.velocity_limit)[None, :]))
    final = _basis(c.moip, jnp.ones((), dtype)) @ weights.T

    ik = kinematics.inverse_kinematics(hand, home, c.base_position, c.base_yaw,
                                       iterations=ik_iterations, tolerance=jnp.inf)
    reachable = ik.error <= lim.reach_tolerance
    plan_error = jnp.linalg.norm(
        kinematics.forward_kinematics(final, c.base_position, c.base_yaw)[0] - hand)
    plan = HandoverPlan(
        start=home, knots=knots, durations=durations, deltas=deltas, moip_start=moip_start,
        moip_duration=duration, moip_weights=weights, moip_origin=origin, moip_offset=offset,
        centers=c.moip.centers, width=c.moip.width, lower=c.lower + lim.joint_margin,
        upper=c.upper - lim.joint_margin,
        grasp_time=jnp.where(carries, knots[2] + durations[2], -1.0),
        measure_time=moip_start + duration + lim.settle_time, hand=hand,
        intention=jnp.asarray(intention, jnp.int32), reachable=reachable,
        valid=jnp.ones((), bool), plan_error=plan_error)
    valid = jnp.all(jnp.stack([jnp.all(jnp.isfinite(x)) for x in jax.tree.leaves(plan)
                               if jnp.issubdtype(x.dtype, jnp.floating)]))
    valid = valid & (~observed | jnp.all(jnp.isfinite(end_point)))
    moves = valid & reachable
    plan = jax.tree.map(lambda p, h: jnp.where(moves, p, h), plan,
                        hold_plan(controller, hand, intention))
    return plan._replace(valid=valid, reachable=reachable & valid,
                         plan_error=jnp.where(moves, plan_error, jnp.nan))


def plan_handovers(controller: Controller, intentions, end_points, hands, observed=None, *,
                   ik_iterations: int = 150) -> HandoverPlan:
    """Plans B handovers at once: :func:`plan_handover` vmapped and jitted (on a CPU, in
    blocks of :data:`jaxintent.arm.kinematics.CPU_IK_BLOCK`).

    Non-finite end points or hands are not errors: those plans come back invalid and
    hold the home posture, and the episode is counted as ``invalid``.

    Args:
      controller: from :func:`make_controller`.
      intentions: [B] int; end_points, hands: [B, 3]; observed: [B] bool (default all).
      ik_iterations: as in :func:`plan_handover`.

    Raises:
      ValueError: for an intention outside the scene's or arrays of the wrong shape.
    """
    k = controller.carries_object.shape[0]
    intentions = np.asarray(intentions)
    if intentions.ndim != 1 or not np.issubdtype(intentions.dtype, np.integer):
        raise ValueError(f"intentions must be [B] integer intention indices, got "
                         f"{intentions.dtype} of shape {intentions.shape}")
    if intentions.size and (intentions.min() < 0 or intentions.max() >= k):
        raise ValueError(f"intentions must lie in [0, {k}) (the scene's intentions), got "
                         f"values in [{intentions.min()}, {intentions.max()}]")
    b = len(intentions)
    for name, x in (("end_points", end_points), ("hands", hands)):
        if np.shape(x) != (b, 3):
            raise ValueError(f"{name} must be [{b}, 3] (one point per intention), got "
                             f"shape {np.shape(x)}")
    observed = np.ones(b, bool) if observed is None else np.asarray(observed, bool)
    if observed.shape != (b,):
        raise ValueError(f"observed must be [{b}] bool, got shape {observed.shape}")
    dtype = controller.home.dtype
    args = (np.asarray(intentions, np.int32), np.asarray(end_points, dtype),
            np.asarray(hands, dtype), observed)
    plan = functools.partial(_plan_handovers, controller, ik_iterations=ik_iterations)
    return kinematics.in_cpu_blocks(plan, *args)


@jax.jit(static_argnames="ik_iterations")
def _plan_handovers(controller, intentions, end_points, hands, observed, *, ik_iterations):
    plan = functools.partial(plan_handover, ik_iterations=ik_iterations)
    return jax.vmap(plan, in_axes=(None, 0, 0, 0, 0))(
        controller, intentions, end_points, hands, observed)


def hold_plan(controller: Controller, hand: jax.Array, intention: jax.Array) -> HandoverPlan:
    """A plan that keeps the home posture (abstained or invalid episodes), same pytree."""
    c = controller
    dtype = c.home.dtype
    b = c.moip.centers.shape[0]
    zeros_s = jnp.zeros(NUM_PICK_SEGMENTS, dtype)
    return HandoverPlan(
        start=c.home, knots=zeros_s, durations=zeros_s,
        deltas=jnp.zeros((NUM_PICK_SEGMENTS, c.home.shape[0]), dtype),
        moip_start=jnp.zeros((), dtype), moip_duration=jnp.ones((), dtype),
        moip_weights=jnp.broadcast_to(c.home[:, None], (c.home.shape[0], b)),
        moip_origin=c.home, moip_offset=jnp.zeros_like(c.home), centers=c.moip.centers,
        width=c.moip.width, lower=c.lower, upper=c.upper, grasp_time=-jnp.ones((), dtype),
        measure_time=c.limits.settle_time, hand=jnp.where(jnp.isfinite(hand), hand, 0.0),
        intention=jnp.asarray(intention, jnp.int32), reachable=jnp.zeros((), bool),
        valid=jnp.zeros((), bool), plan_error=jnp.full((), jnp.nan, dtype))


def _basis(moip: MoIPParams, z: jax.Array) -> jax.Array:
    """[B] basis activations at phase z []."""
    return promp.basis_functions(jnp.reshape(z, (1,)), moip.centers, moip.width)[0]


def _handover_term(moip, weights, origin, offset, z):
    """[7] m(z) − m(0) − s(z) (q_lift − m(0)): the handover's part of the reference."""
    return _basis(moip, z) @ weights.T - origin - minimum_jerk(z) * offset


def reference(plan: HandoverPlan, t: jax.Array) -> jax.Array:
    """[7] the joint reference at time ``t`` [] (s): fetch segments, then the handover.

    ``q(t) = q_0 + Σ_i Δ_i s((t − t_i) / d_i) + m(z) − m(0) − s(z) (q_lift − m(0))`` with
    each segment's and the handover's progress clipped to [0, 1], then clipped to the soft
    joint limits. Continuous with continuous velocity (every piece starts and ends at rest,
    the primitive's mean nearly so).
    """
    tau = jnp.clip((t - plan.knots) / jnp.maximum(plan.durations, 1e-6), 0.0, 1.0)  # [S]
    q = plan.start + minimum_jerk(tau) @ plan.deltas
    z = jnp.clip((t - plan.moip_start) / plan.moip_duration, 0.0, 1.0)
    basis = promp.basis_functions(jnp.reshape(z, (1,)), plan.centers, plan.width)[0]
    q = q + basis @ plan.moip_weights.T - plan.moip_origin - minimum_jerk(z) * plan.moip_offset
    return jnp.clip(q, plan.lower, plan.upper)


def num_steps(plans: HandoverPlan, timestep: float, step_block: int) -> int:
    """Steps to simulate a batch of plans: past the latest measure time, rounded up to
    a multiple of ``step_block`` (host side; the result is a static size)."""
    latest = float(np.max(np.asarray(plans.measure_time)))
    steps = int(np.floor(latest / timestep)) + 2
    return max(step_block, -(-steps // step_block) * step_block)
