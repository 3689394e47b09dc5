"""The handover scene: the arm where the scenario puts it, contact-free, sensors that measure."""

import mujoco
import numpy as np
import pytest

from jaxintent.arm import kinematics
from jaxintent.robot import scene
from tests.helpers import assert_close


def test_the_arm_stands_at_the_scenario_base_as_the_kinematics_assume(world):
    m = world.scene.model
    d = mujoco.MjData(m)
    s = world.scenario
    for q in np.random.default_rng(0).uniform(kinematics.ARM.joint_lower,
                                              kinematics.ARM.joint_upper, (8, 7)):
        d.qpos[:] = q
        mujoco.mj_forward(m, d)
        fk, _ = kinematics.forward_kinematics(q.astype(np.float32), s.robot_base, s.robot_yaw)
        assert_close(d.sensordata[world.scene.end_effector], fk, atol=1e-5, rtol=0)


def test_the_scene_is_contact_free_and_follows_the_mjx_guidance(world):
    m = world.scene.model
    assert (m.nq, m.nv, m.nu, m.nmocap, m.neq) == (7, 7, 7, 1, 0)
    assert m.npair == 0 and not np.any(m.geom_contype) and not np.any(m.geom_conaffinity)
    assert m.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    assert m.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_EULERDAMP
    assert m.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_AUTORESET
    arm = [m.body(name).id for name in scene.ARM_BODIES]
    np.testing.assert_array_equal(m.body_gravcomp[arm], 1.0)


def test_gravity_compensation_lets_the_arm_hold_its_posture(world):
    m = world.scene.model
    d = mujoco.MjData(m)
    d.qpos[:] = d.ctrl[:] = kinematics.ARM.home
    mujoco.mj_step(m, d, nstep=500)  # one second
    assert np.max(np.abs(d.qpos - kinematics.ARM.home)) < 1e-4


def test_sites_objects_and_the_hand_sensor(world):
    m, sc, s = world.scene.model, world.scene, world.scenario
    d = mujoco.MjData(m)
    for intention, carries in zip(s.intentions, sc.carries_object, strict=True):
        assert_close(m.site(f"location_{intention.name}").pos, intention.location)
        has_geom = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, f"object_{intention.name}")
        assert (has_geom >= 0) == carries == (intention.name != "stand_up")
    hand = np.array([-0.3, 0.1, 0.9])
    d.mocap_pos[sc.hand_mocap] = hand
    mujoco.mj_forward(m, d)
    assert_close(d.sensordata[sc.end_effector_in_hand], d.sensordata[sc.end_effector] - hand,
                 atol=1e-12)


def test_offering_the_arm_for_an_unknown_intention_is_an_error(world):
    with pytest.raises(ValueError, match="offers_arm names intentions \\['fly'\\]"):
        scene.build_scene(world.scenario, offers_arm=("fly",))
