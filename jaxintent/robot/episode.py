"""One handover episode: the plan, the reference the joints track, and what the run shows.

Once the gate has decided an intention k, the robot

1. **fetches the object** (intentions it carries an object for): from the ``home`` posture
   to a pre-grasp pose ``approach_height`` above the object, down to the object, a
   ``grasp_time`` pause while the gripper closes, and back up. Each segment is a
   minimum-jerk joint motion (``s(τ) = 10τ³ − 15τ⁴ + 6τ⁵``, Flash & Hogan 1985) between
   inverse-kinematics solutions, timed so that no joint exceeds ``velocity_fraction`` of
   its limit (a minimum-jerk profile peaks at 15/8 of its mean speed);
2. **hands it over** along the interaction primitive conditioned on the person's observed
   wrist end point (:func:`jaxintent.gesture.condition_on_end_point`): its mean joint
   trajectory ``m(z)`` over phase z, started from wherever step 1 ended by fading the
   offset out with the same minimum-jerk profile,
   ``q(z) = m(z) + (1 − s(z)) (q_lift − m(0))``, so the arm ends exactly on the
   conditioned handover pose. Phase runs over the demonstrations' mean duration for k,
   stretched where the conditioned trajectory would exceed the velocity margin. For an
   intention in ``offers_arm`` (help to stand up) step 1 is skipped: the arm is offered at
   the conditioned pose.

The **grasp is a kinematic attachment**: the object is not a simulated body. When the
gripper closes, the object whose centre lies within ``grasp_radius`` of the tool centre
point (the nearest, if several) is held, and from then on moves with the gripper; none
within reach means the grasp failed. Objects weigh a few hundred grams against 12-87 N m
drives, so leaving the payload out of the arm's dynamics changes its tracking little; in
exchange the model keeps 7 degrees of freedom and no equality constraint, which is what
makes MJX fast.

The reference is a closed-form function of time (:func:`reference`), evaluated per
control step by both backends: MuJoCo C gets it as open-loop controls, MJX evaluates it
inside its scan. :class:`Monitor` accumulates what the run shows step by step (the same
code on both backends) and :func:`outcome` turns it into the episode's result.

Everything here is written for one episode; ``jax.vmap`` over episodes.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from ml_collections import config_dict

from jaxintent.gesture import MoIPParams, condition_on_end_point, promp
from jaxintent.gesture.interaction import robot_primitive
from jaxintent.arm import kinematics
from jaxintent.arm.kinematics import MINIMUM_JERK_PEAK_SPEED, minimum_jerk
from jaxintent.robot.scene import Scene

NUM_PICK_SEGMENTS = 4              # reach above, descend, close the gripper, lift
_PHASE_GRID = 65                   # samples of phase used to find the peak joint speed
_WEIGHT_RIDGE = 1e-6               # recovers the conditioned mean's basis weights exactly

# Outcome codes of an episode (Outcome.code); OUTCOMES[code] is the name.
SUCCESS, WRONG_OBJECT, MISSED, ABSTAINED, UNREACHABLE, INVALID = range(6)
OUTCOMES = ("success", "wrong_object", "missed", "abstained", "unreachable", "invalid")


def default_config() -> config_dict.ConfigDict:
    """Handover parameters, each with the reason for its value."""
    c = config_dict.ConfigDict()
    c.offers_arm = ("stand_up",)  # intentions for which the robot offers its arm, no object
    c.approach_height = 0.10    # m above the object: the descent is vertical, clear of the
    #                             neighbours (tomato, potato and roll lie 7-8 cm apart)
    c.grasp_time = 0.3          # s: the Panda hand's fingers move at up to 5 cm/s; from a
    #                             pre-opened grip they close the last 1.5 cm in 0.3 s
    c.grasp_radius = 0.02       # m: the fingers (8 cm stroke) close on an object whose centre
    #                             lies within 2 cm of the tool centre; less than half the
    #                             7 cm between neighbours, so a grasp is never ambiguous
    c.success_radius = 0.05     # m from the palm centre: half a palm's width, where a seated
    #                             person takes an object without reaching for it
    c.velocity_fraction = 0.8   # of the joint velocity limits: a margin for tracking
    #                             (the demonstrations use the same margin)
    c.min_segment_time = 0.5    # s: the shortest fetch segment, so that the 10 cm descent
    #                             onto the object stays slow (0.2 m/s peak)
    c.settle_time = 0.5         # s after the reference ends, when success is measured: five
    #                             time constants kv/kp = 0.1 s of the joints' PD loops
    c.joint_margin = 0.02       # rad: the reference stays this far inside the joint limits,
    #                             as Franka's software limits sit inside the mechanical ones
    c.ik_iterations = 150       # damped least-squares steps (as world.gesture): < 1 µm
    c.ik_tolerance = 1e-3       # m: a pick pose the IK cannot reach this closely is an error
    c.reach_tolerance = 0.01    # m: a hand the IK cannot reach within 1 cm is out of reach
    #                             (recorded as 'unreachable'; the robot does not move)
    c.step_block = 250          # steps (0.5 s): episode lengths are rounded up to a multiple,
    #                             so that MJX compiles once per block count, not per length
    return c


class Limits(NamedTuple):
    """Scalar handover parameters as arrays, so that changing one does not recompile."""

    approach_height: jax.Array    # [] m
    grasp_time: jax.Array         # [] s
    grasp_radius: jax.Array       # [] m
    success_radius: jax.Array     # [] m
    velocity_fraction: jax.Array  # []
    min_segment_time: jax.Array   # [] s
    settle_time: jax.Array        # [] s
    joint_margin: jax.Array       # [] rad
    reach_tolerance: jax.Array    # [] m


class Controller(NamedTuple):
    """Everything a plan needs: the gesture model, the scene's pick poses and the arm.

    Built once per scene and gesture model with :func:`make_controller`.
    """

    moip: MoIPParams            # the fitted interaction primitives (K intentions)
    above: jax.Array            # [K, 7] pre-grasp joint pose above each object
    grasp: jax.Array            # [K, 7] joint pose with the tool centre at each object
    carries_object: jax.Array   # [K] bool: False where the robot offers its arm
    object_positions: jax.Array  # [K, 3] object centres (m, scene frame)
    home: jax.Array             # [7] start posture
    lower: jax.Array            # [7] joint limits (rad)
    upper: jax.Array            # [7]
    velocity_limit: jax.Array   # [7] rad/s
    base_position: jax.Array    # [3] robot base (scenario.robot_base)
    base_yaw: jax.Array         # [] robot base yaw (scenario.robot_yaw)
    limits: Limits
    timestep: jax.Array         # [] s, the simulation step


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


def make_controller(scene: Scene, moip: MoIPParams, config: config_dict.ConfigDict,
                    base_position, base_yaw) -> Controller:
    """Solves the pick poses of the scene's objects and bundles the controller's constants.

    Args:
      scene: the handover scene (:func:`jaxintent.robot.scene.build_scene`).
      moip: interaction primitives fitted on the scene's intentions.
      config: the ``robot`` config (:func:`default_config`).
      base_position, base_yaw: the robot's base pose (``scenario.robot_base``/``_yaw``).

    Raises:
      ValueError: if the gesture model's intentions differ in number from the scene's,
        or an object's grasp or pre-grasp pose is out of the arm's reach.
    """
    k = len(scene.intentions)
    if moip.log_prior.shape[0] != k:
        raise ValueError(f"the gesture model knows {moip.log_prior.shape[0]} intentions, the "
                         f"scene {k}")
    arm = kinematics.ARM
    dtype = moip.mean.dtype
    objects = jnp.asarray(scene.object_positions, dtype)
    above_points = objects + jnp.asarray([0.0, 0.0, config.approach_height], dtype)[None, :]
    base = jnp.asarray(base_position, dtype), jnp.asarray(base_yaw, dtype)
    home = jnp.broadcast_to(jnp.asarray(arm.home, dtype), (k, kinematics.NUM_JOINTS))
    above = _solve_ik(above_points, home, *base, iterations=config.ik_iterations)
    grasp = _solve_ik(objects, above.q, *base, iterations=config.ik_iterations)
    for name, solution in (("pre-grasp", above), ("grasp", grasp)):
        error = np.where(scene.carries_object, np.asarray(solution.error), 0.0)
        if np.any(error > config.ik_tolerance):
            bad = [scene.intentions[i] for i in np.flatnonzero(error > config.ik_tolerance)]
            raise ValueError(f"the {name} poses of {bad} are out of the arm's reach (IK error "
                             f"up to {error.max():.3f} m > robot.ik_tolerance "
                             f"{config.ik_tolerance} m); move scenario.robot_base or the "
                             "locations")
    limits = Limits(*(jnp.asarray(config[f], dtype) for f in Limits._fields))
    return Controller(
        moip=moip, above=above.q, grasp=grasp.q,
        carries_object=jnp.asarray(scene.carries_object), object_positions=objects,
        home=jnp.asarray(arm.home, dtype), lower=jnp.asarray(arm.joint_lower, dtype),
        upper=jnp.asarray(arm.joint_upper, dtype),
        velocity_limit=jnp.asarray(arm.velocity_limit, dtype), base_position=base[0],
        base_yaw=base[1], limits=limits, timestep=jnp.asarray(scene.model.opt.timestep, dtype))


@jax.jit(static_argnames="iterations")
def _solve_ik(targets, q0, base_position, base_yaw, *, iterations):
    """IK for [N, 3] targets from [N, 7] starting poses (also the postures)."""
    return jax.vmap(lambda t, q: kinematics.inverse_kinematics(
        t, q, base_position, base_yaw, iterations=iterations, tolerance=jnp.inf))(targets, q0)


def plan_handover(controller: Controller, intention: jax.Array, end_point: jax.Array,
                  hand: jax.Array, observed: jax.Array = True, *,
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
    """Plans B handovers at once: :func:`plan_handover` vmapped and jitted.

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
    return _plan_handovers(controller, jnp.asarray(intentions, jnp.int32),
                           jnp.asarray(end_points, dtype), jnp.asarray(hands, dtype),
                           jnp.asarray(observed), ik_iterations=ik_iterations)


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
