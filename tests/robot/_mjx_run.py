"""Runs MJX on plans pickled by test_backends.py, sharded over every device and on one.

Started in a subprocess with ``XLA_FLAGS=--xla_force_host_platform_device_count=4`` (the
flags must be set before JAX starts): ``python -m tests.robot._mjx_run IN.pkl OUT.npz``.
"""

import pickle
import sys

import jax
import numpy as np

from jaxintent.config import load_config
from jaxintent.robot.backends import MjxBackend, use_fast_cpu_xla
from jaxintent.robot.scene import build_scene
from jaxintent.scenario import Scenario


def main(source: str, target: str) -> None:
    with open(source, "rb") as f:
        controller, plans, num_steps, record_every = pickle.load(f)
    scenario = Scenario.from_dict(load_config("smoke").scenario.to_dict())
    scene = build_scene(scenario)
    results = {"devices": np.array(len(jax.devices()))}
    for name, devices in (("sharded", jax.devices()), ("single", jax.devices()[:1])):
        backend = MjxBackend(scene, devices=devices)
        sim = backend.simulate(controller, plans, num_steps, record_every=record_every)
        results[f"{name}_compile_time"] = np.array(sim.compile_time)
        results[f"{name}_qpos"] = sim.qpos
        results[f"{name}_end_effector"] = sim.end_effector
        for field, value in sim.monitor._asdict().items():
            results[f"{name}_monitor_{field}"] = value
    # The same shapes again: compiled already (the last backend's cache).
    again = backend.simulate(controller, plans, num_steps, record_every=record_every)
    results["again_compile_time"] = np.array(again.compile_time)
    results["again_qpos"] = again.qpos
    np.savez(target, **results)


if __name__ == "__main__":
    use_fast_cpu_xla()  # before JAX starts (MJX on XLA:CPU)
    main(*sys.argv[1:])
