"""MuJoCo C through mujoco.rollout against mj_step, whole handovers, and MJX against C.

Agreement tolerance of MJX (float32) and MuJoCo C (float64): 1e-4 rad on every joint and
1e-4 m on the tool centre over whole episodes (~2750 steps). Measured differences are
about 6e-6 rad and 4e-6 m: float32 rounding (relative 6e-8) accumulated over the steps of
a stiff, well-damped PD loop. The bound leaves a margin of more than 10x and lies two
orders of magnitude below the 2 cm grasp and 5 cm success radii, so a pass means both
backends produce the same outcome, which is checked too.
"""

import os
import pickle
import subprocess
import sys
from pathlib import Path

import jax
import mujoco
import numpy as np
import pytest

from jaxintent.robot import backends, episode
from jaxintent.robot.backends import MujocoBackend
from tests.helpers import assert_close

AGREEMENT_RAD = 1e-4
AGREEMENT_M = 1e-4
MJX_EPISODES = (1, 3, 7, 8)  # tomato, roll, towel, stand up: one per simulated device


@pytest.fixture(scope="module")
def c_backend(world):
    backend = MujocoBackend(world.scene)
    yield backend
    backend.close()


@pytest.fixture(scope="module")
def handovers(world, c_backend):
    """The nine test episodes simulated in full by MuJoCo C, joints every 10 steps."""
    return c_backend.simulate(world.controller, world.plans, world.num_steps, record_every=10)


def test_rollout_equals_a_plain_mj_step_loop(world, c_backend):
    steps = 200
    plans = jax.tree.map(lambda x: x[:2], world.plans)
    sim = c_backend.simulate(world.controller, plans, steps, record_every=1)
    controls = np.asarray(backends._controls(plans, world.controller.timestep, steps),
                          np.float64)
    m = world.scene.model
    for e in range(2):
        d = mujoco.MjData(m)
        d.qpos[:] = world.controller.home
        d.mocap_pos[world.scene.hand_mocap] = plans.hand[e]
        for i in range(steps):
            d.ctrl[:] = controls[e, i]
            mujoco.mj_step(m, d)
            np.testing.assert_array_equal(sim.qpos[e, i], d.qpos)
        np.testing.assert_array_equal(sim.end_effector[e, -1],
                                      d.sensordata[world.scene.end_effector])


def test_every_intention_is_handed_over(world, handovers):
    result = jax.tree.map(np.asarray, episode.outcomes(world.controller, world.plans,
                                                       handovers.monitor, world.labels))
    np.testing.assert_array_equal(result.code, episode.SUCCESS)
    np.testing.assert_array_equal(result.handed, world.labels)
    carries = world.scene.carries_object
    np.testing.assert_array_equal(result.held[carries], world.labels[carries])
    assert np.all(result.distance < world.robot.success_radius)
    assert np.all(result.limit_violations == 0) and np.all(result.speed_violations == 0)
    assert np.all(result.peak_speed_ratio <= 1.0) and np.all(result.finite)
    assert np.all(np.isfinite(result.arrival_time))
    assert handovers.env_steps == len(world.labels) * world.num_steps


def test_simulation_arguments_are_checked(world, c_backend):
    with pytest.raises(ValueError, match="record_every \\(7\\) must divide num_steps"):
        c_backend.simulate(world.controller, world.plans, 250, record_every=7)
    with pytest.raises(ValueError, match="unknown backend 'bullet'"):
        backends.make_backend("bullet", world.scene)


def test_mjx_agrees_with_mujoco_c_and_sharding_changes_nothing(world, handovers, tmp_path):
    index = np.array(MJX_EPISODES)
    plans = jax.tree.map(lambda x: np.asarray(x)[index], world.plans)
    controller = jax.tree.map(np.asarray, world.controller)
    source, target = tmp_path / "in.pkl", tmp_path / "out.npz"
    with open(source, "wb") as f:
        pickle.dump((controller, plans, world.num_steps, 10), f)
    root = Path(__file__).resolve().parents[2]
    # _mjx_run adds the fast-CPU flag where this jaxlib knows it (use_fast_cpu_xla).
    env = dict(os.environ, JAX_PLATFORMS="cpu",
               XLA_FLAGS="--xla_force_host_platform_device_count=4")
    subprocess.run([sys.executable, "-m", "tests.robot._mjx_run", str(source), str(target)],
                   cwd=root, env=env, check=True, timeout=600)
    out = np.load(target)
    assert int(out["devices"]) == 4
    # Compilation is timed apart, once per shape: the second call reuses it.
    assert out["sharded_compile_time"] > 0 and out["single_compile_time"] > 0
    assert out["again_compile_time"] == 0
    np.testing.assert_array_equal(out["again_qpos"], out["single_qpos"])
    # One episode per device against four on one: the programs vectorise differently, so
    # results agree to float32 rounding, not bit for bit.
    for field in ("qpos", "end_effector", "monitor_final_offset", "monitor_grasp_point"):
        assert_close(out[f"sharded_{field}"], out[f"single_{field}"], rtol=0, atol=1e-6,
                     err_msg=field)
    assert_close(out["sharded_monitor_peak_jerk"], out["single_monitor_peak_jerk"], rtol=0.05,
                 atol=0)
    assert_close(out["sharded_qpos"], handovers.qpos[index], atol=AGREEMENT_RAD, rtol=0)
    assert_close(out["sharded_end_effector"], handovers.end_effector[index], atol=AGREEMENT_M,
                 rtol=0)
    mjx_monitor = episode.Monitor(*(out[f"sharded_monitor_{f}"] for f in episode.Monitor._fields))
    c_monitor = jax.tree.map(lambda x: np.asarray(x)[index], handovers.monitor)
    mjx_result = episode.outcomes(world.controller, plans, mjx_monitor, world.labels[index])
    c_result = episode.outcomes(world.controller, plans, c_monitor, world.labels[index])
    np.testing.assert_array_equal(mjx_result.code, c_result.code)
    np.testing.assert_array_equal(mjx_result.held, c_result.held)
    # Jerk is a second difference of velocities, so it amplifies rounding the most.
    assert_close(mjx_result.peak_jerk, c_result.peak_jerk, rtol=0.05, atol=0)
