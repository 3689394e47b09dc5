"""The handover scene: the arm of ``arm.xml`` placed in the kitchen, built with ``mujoco.MjSpec``.

One model serves both backends (MuJoCo C through ``mujoco.rollout`` and MJX). It adds to
the arm, from the scenario:

* the arm's base at ``scenario.robot_base``, turned by ``scenario.robot_yaw``;
* the table top (a plane at ``scenario.table_height``) and, at each intention's location,
  a site ``location_<name>`` and, for intentions the robot fetches, the object (a sphere);
* the person's hand as a mocap body ``person_hand`` (a sphere): each episode places it where the
  person holds out the hand, and a sensor measures the end effector in its frame;
* two sensors: ``end_effector`` (world position of the tool centre point) and
  ``end_effector_in_hand`` (the same point in the hand's frame).

Every added geom is visual only (``contype = conaffinity = 0``): the model has no contact
pairs at all, so MJX never runs collision detection (MJX performance guide), and the only
constraints are the arm's joint limits. Two further settings, both deliberate:

* **Gravity compensation** on every arm body (``gravcomp = 1``): the Panda's controller
  compensates gravity in firmware, so its position loops only see tracking errors.
* **No auto-reset** (``mjDSBL_AUTORESET``): MuJoCo C otherwise resets a diverging
  simulation silently to its initial state; with the flag off, a divergence shows as
  NaN, exactly as it does in MJX, and the episode monitor counts it.
"""

from __future__ import annotations

from typing import NamedTuple

import mujoco
import numpy as np

from jaxintent.arm import kinematics
from jaxintent.scenario import Scenario

# Visual sizes (m); none of them enters the physics (every added geom is contact-free).
TABLE_HALF_SIZE = (0.45, 0.75)  # a 0.9 m x 1.5 m kitchen table
TABLE_CENTRE_X = -0.15          # between the person (x ≈ -0.55) and the robot (x = 0.25)
OBJECT_RADIUS = 0.025           # a tomato-sized object
HAND_RADIUS = 0.04              # the palm
ARM_BODIES = tuple(f"link{i}" for i in range(kinematics.NUM_JOINTS + 1)) + ("hand",)


class Scene(NamedTuple):
    """A compiled handover scene and where to find things in it (host constants)."""

    model: mujoco.MjModel
    intentions: tuple[str, ...]   # [K] intention names, scenario order
    object_positions: np.ndarray  # [K, 3] where each intention's object is picked up (m)
    carries_object: np.ndarray    # [K] bool: False where the robot offers its arm instead
    end_effector: slice           # sensordata slice: tool centre point, world frame
    end_effector_in_hand: slice   # sensordata slice: tool centre point in the hand frame
    hand_mocap: int               # mocap index of the person's hand

    @property
    def home(self) -> np.ndarray:
        """[7] the arm's ``home`` keyframe, where every episode starts."""
        return kinematics.ARM.home


def build_scene(scenario: Scenario, offers_arm: tuple[str, ...] = ("stand_up",)) -> Scene:
    """Builds the handover scene of a scenario.

    Args:
      scenario: the kitchen scenario (robot base pose, table, intention locations).
      offers_arm: intentions for which the robot fetches no object but offers its arm at
        the handover pose (helping the person to stand up).

    Returns:
      The :class:`Scene`.

    Raises:
      ValueError: if ``offers_arm`` names an intention the scenario does not have.
    """
    unknown = sorted(set(offers_arm) - set(scenario.intention_names))
    if unknown:
        raise ValueError(f"robot.offers_arm names intentions {unknown} that the scenario "
                         f"does not have; it has {list(scenario.intention_names)}")
    spec = mujoco.MjSpec.from_file(str(kinematics.ARM_XML))
    spec.modelname = "jaxintent_handover"
    spec.option.disableflags |= mujoco.mjtDisableBit.mjDSBL_AUTORESET

    base = spec.body("link0")
    base.pos = np.asarray(scenario.robot_base, float)
    half_yaw = 0.5 * float(scenario.robot_yaw)
    base.quat = [np.cos(half_yaw), 0.0, 0.0, np.sin(half_yaw)]
    for name in ARM_BODIES:
        spec.body(name).gravcomp = 1.0

    world = spec.worldbody
    world.add_geom(name="table", type=mujoco.mjtGeom.mjGEOM_PLANE,
                   pos=[TABLE_CENTRE_X, 0.0, scenario.table_height],
                   size=[*TABLE_HALF_SIZE, 0.01], rgba=[0.55, 0.4, 0.3, 1],
                   contype=0, conaffinity=0)
    world.add_light(pos=[0.0, 0.0, 2.5], dir=[0.0, 0.0, -1.0], diffuse=[0.8, 0.8, 0.8])
    carries = np.array([name not in offers_arm for name in scenario.intention_names])
    for intention, has_object in zip(scenario.intentions, carries, strict=True):
        world.add_site(name=f"location_{intention.name}", pos=list(intention.location),
                       size=[0.008, 0, 0], rgba=[0, 0.6, 0, 1])
        if has_object:
            world.add_geom(name=f"object_{intention.name}",
                           type=mujoco.mjtGeom.mjGEOM_SPHERE, pos=list(intention.location),
                           size=[OBJECT_RADIUS, 0, 0], rgba=[0.9, 0.3, 0.1, 1],
                           contype=0, conaffinity=0)
    hand = world.add_body(name="person_hand", mocap=True, pos=list(scenario.wrist_rest))
    hand.add_geom(name="person_hand", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[HAND_RADIUS, 0, 0],
                  rgba=[0.95, 0.75, 0.6, 0.8], contype=0, conaffinity=0)
    for name, ref in (("end_effector", None), ("end_effector_in_hand", "person_hand")):
        sensor = spec.add_sensor(name=name, type=mujoco.mjtSensor.mjSENS_FRAMEPOS,
                                 objtype=mujoco.mjtObj.mjOBJ_SITE, objname="end_effector")
        if ref is not None:
            sensor.reftype, sensor.refname = mujoco.mjtObj.mjOBJ_BODY, ref
    model = spec.compile()

    def sensor_slice(name):
        s = model.sensor(name)
        return slice(int(s.adr[0]), int(s.adr[0] + s.dim[0]))

    return Scene(model=model, intentions=scenario.intention_names,
                 object_positions=scenario.locations, carries_object=carries,
                 end_effector=sensor_slice("end_effector"),
                 end_effector_in_hand=sensor_slice("end_effector_in_hand"),
                 hand_mocap=int(model.body("person_hand").mocapid[0]))
