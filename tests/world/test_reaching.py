"""Simulated reaches: start at rest, end near the target, 120 Hz, seeded, robot demos."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxintent.arm import kinematics
from jaxintent.config import load_config
from jaxintent.data.types import TRACKER_RATE
from jaxintent.scenario import Scenario
from jaxintent.world import reaching


@pytest.fixture(scope="module")
def setup():
    config = load_config("smoke")
    scenario = Scenario.from_dict(config.scenario.to_dict())
    demos = reaching.generate_demonstrations(scenario, config.world.gesture,
                                             np.random.default_rng(0))
    return scenario, config.world.gesture, demos


def _speed(x, rate):
    return np.linalg.norm(np.diff(x, axis=0), axis=1) * rate


def test_counts_rate_and_durations(setup):
    scenario, config, demos = setup
    k = scenario.num_intentions
    assert demos.sample_rate == TRACKER_RATE == 120.0
    np.testing.assert_array_equal(np.bincount(demos.labels), [config.demos_per_intention] * k)
    assert len(demos.human) == len(demos.robot) == len(demos.labels)
    for h, r in zip(demos.human, demos.robot, strict=True):
        assert h.shape[1] == 3 and r.shape[1] == 7
        assert 0.5 <= (len(h) - 1) / demos.sample_rate <= 2.0  # a reach takes about a second


def test_human_reaches_start_at_rest_at_the_rest_position_and_end_near_the_target(setup):
    scenario, config, demos = setup
    rest = np.asarray(scenario.wrist_rest)
    for h, label in zip(demos.human, demos.labels, strict=True):
        location = scenario.locations[label]
        assert np.linalg.norm(h[0] - rest) < 5 * config.rest_std
        # The wrist stops on the way from rest to a full reach of the object (short of and
        # above it), at least reach_extent_min of the way; end-point scatter on top.
        full = location + [0, 0, config.wrist_height]
        along = (h[-1] - rest) @ (full - rest) / np.sum((full - rest) ** 2)
        across = np.linalg.norm(h[-1] - rest - along * (full - rest))
        slack = config.hand_length + 4 * config.end_point_std + 5 * config.rest_std
        assert across < slack
        assert config.reach_extent_min - 0.25 < along < 1.0 + 0.1
        assert np.linalg.norm(h[-1] - location) < np.linalg.norm(rest - location)
        # At rest at both ends: mean speed over 5 frames (noise averaged out) is a small
        # fraction of the peak speed of the minimum-jerk profile.
        rate = demos.sample_rate
        smooth = np.stack([np.convolve(h[:, d], np.ones(5) / 5, "valid") for d in range(3)], 1)
        speed = _speed(smooth, rate)
        assert speed[0] < 0.15 * speed.max() and speed[-1] < 0.15 * speed.max()
        assert speed.max() > 0.3  # m/s: it does move


def test_same_seed_same_reaches_other_seed_other_reaches(setup):
    scenario, config, _ = setup
    labels = np.array([0, 3, 8])
    a = reaching.generate_reaches(scenario, config, labels, np.random.default_rng(7))
    b = reaching.generate_reaches(scenario, config, labels, np.random.default_rng(7))
    c = reaching.generate_reaches(scenario, config, labels, np.random.default_rng(8))
    assert a.robot is None
    np.testing.assert_array_equal(a.labels, labels)
    for x, y, z in zip(a.human, b.human, c.human, strict=True):
        np.testing.assert_array_equal(x, y)
        assert x.shape != z.shape or not np.allclose(x, z)


def test_generate_demonstrations_is_deterministic(setup):
    scenario, config, demos = setup
    again = reaching.generate_demonstrations(scenario, config, np.random.default_rng(0))
    for x, y in zip(demos.robot + demos.human, again.robot + again.human, strict=True):
        np.testing.assert_array_equal(x, y)


def test_demonstrations_solved_in_blocks_equal_one_call(setup, monkeypatch):
    # On a CPU the handover IK runs in blocks (kinematics.CPU_IK_BLOCK), as planning does.
    scenario, config, demos = setup
    monkeypatch.setattr(kinematics, "CPU_IK_BLOCK", 5)
    again = reaching.generate_demonstrations(scenario, config, np.random.default_rng(0))
    for x, y in zip(demos.robot, again.robot, strict=True):
        np.testing.assert_allclose(x, y, rtol=0, atol=1e-5)  # other batch, other rounding


def test_robot_demos_go_from_home_to_the_handover_pose_within_limits(setup):
    scenario, config, demos = setup
    arm = kinematics.ARM
    ends = jnp.asarray(np.stack([r[-1] for r in demos.robot]), jnp.float32)
    reached = jax.vmap(lambda q: kinematics.forward_kinematics(
        q, scenario.robot_base, scenario.robot_yaw)[0])(ends)
    for i, (h, r) in enumerate(zip(demos.human, demos.robot, strict=True)):
        np.testing.assert_allclose(r[0], arm.home, atol=1e-12)
        assert np.all(r >= arm.joint_lower) and np.all(r <= arm.joint_upper)
        velocity = np.abs(np.diff(r, axis=0)) * demos.sample_rate
        assert np.all(velocity <= arm.velocity_limit)
        # The handover point of the wrist's recorded end (tremor and marker noise move
        # it by a millimetre or two from the one the demonstration was made for).
        target = reaching.handover_point(scenario, config, h[-1])
        assert np.linalg.norm(np.asarray(reached[i]) - target) < 0.01


def test_unreachable_handover_is_an_error(setup):
    scenario, config, _ = setup
    far = Scenario.from_dict({**scenario.to_dict(), "robot_base": [2.0, 0.0, 0.75]})
    with pytest.raises(ValueError, match="out of the arm's reach"):
        reaching.generate_demonstrations(far, config, np.random.default_rng(0))
