"""The handover controller: its parameters, the scene's pick poses and the arm's limits."""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from ml_collections import config_dict

from jaxintent.arm import kinematics
from jaxintent.gesture import MoIPParams
from jaxintent.robot.scene import Scene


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
