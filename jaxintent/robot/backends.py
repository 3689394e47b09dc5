"""Two simulators of one model and one controller: MuJoCo C on CPU threads, MJX on devices.

Both run the scene of :func:`jaxintent.robot.scene.build_scene` from the ``home`` posture
at rest, with the person's hand placed as the episode's mocap body, and drive the
position actuators with :func:`jaxintent.robot.episode.reference`; both feed every step's
state and sensors to the same :func:`jaxintent.robot.episode.monitor_update`.

* :class:`MujocoBackend` evaluates the references of a chunk of episodes in JAX and
  passes them as open-loop controls (with the hand's mocap position) to a persistent
  ``mujoco.rollout.Rollout`` thread pool, which steps MuJoCo C in float64 on all cores;
  the monitor then scans the returned states.
* :class:`MjxBackend` jits one function that, for each episode (``vmap``), scans
  ``mjx.step`` while evaluating the reference and the monitor inside the scan, so no
  per-step array ever leaves the device. The batch axis is sharded over a
  ``jax.sharding.Mesh`` of the given devices (all local ones by default) with
  ``jax.shard_map`` (``check_vma=False``: MJX's solver loops are not written for
  shard_map's varying-axis checks); episodes are independent, so the shards never
  communicate, and the same code runs on one device or several. The batch is padded to
  a multiple of the device count. In a multi-process run (``jaxintent.distributed``)
  the mesh spans every process's devices: each process builds only its own devices'
  shards of the plans (every process holds the same plans) and the monitors are gathered
  back to every process.

MJX runs in the default JAX precision (float32), MuJoCo C in float64; ``tests/robot``
checks that their trajectories agree.
"""

from __future__ import annotations

import functools
import os
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import mujoco
import mujoco.rollout
import numpy as np
from jax.sharding import Mesh, NamedSharding
from jax.sharding import PartitionSpec as P

from jaxintent import distributed
from jaxintent.robot.episode import (
    Controller,
    HandoverPlan,
    Monitor,
    monitor_init,
    monitor_states,
    monitor_update,
    reference,
)
from jaxintent.robot.scene import Scene
from jaxintent.timing import Timings

BACKENDS = ("mujoco", "mjx")
# XLA's CPU fusion emitters in jaxlib 0.10 run vmapped MJX about 1000x slower than with
# them off (mjx.kinematics under vmap: ~40 ms instead of ~0.03 ms a step on a 2-core CPU).
# jaxlib 0.11 no longer knows the flag (and refuses to start with it).
FAST_CPU_XLA_FLAG = "--xla_cpu_use_fusion_emitters=false"


def use_fast_cpu_xla() -> bool:
    """Adds :data:`FAST_CPU_XLA_FLAG` to ``XLA_FLAGS`` under jaxlib 0.10, unless set already.

    XLA reads its flags once, when JAX starts its first backend or joins a multi-process
    run: call this before any JAX computation and before ``jaxintent.distributed``'s
    ``initialize`` (entry points do; a library must not). It affects only XLA's CPU
    backend.

    Returns:
      Whether the flag is now set.
    """
    import importlib.metadata

    flags = os.environ.get("XLA_FLAGS", "")
    if "xla_cpu_use_fusion_emitters" in flags:
        return True
    if not importlib.metadata.version("jaxlib").startswith("0.10."):
        return False
    os.environ["XLA_FLAGS"] = f"{flags} {FAST_CPU_XLA_FLAG}".strip()
    return True


class Simulation(NamedTuple):
    """A batch of simulated episodes (B episodes, T steps)."""

    monitor: Monitor           # every field with a leading [B] axis
    qpos: np.ndarray | None    # [B, T // record_every, 7] joint angles, if recorded
    end_effector: np.ndarray | None  # [B, T // record_every, 3] tool centre, if recorded
    num_steps: int             # T
    wall_time: float           # s, simulation and monitoring, compilation excluded
    physics_time: float        # s inside the simulator alone (MuJoCo C: the rollout calls,
    #                            without the JAX references and monitor; MJX: wall_time)
    compile_time: float = 0.0  # s compiling in this call (MJX: the first call of a batch
    #                            size, step count and recording; MuJoCo C: none)

    @property
    def env_steps(self) -> int:
        return int(self.monitor.step.shape[0]) * self.num_steps


def _check(plans: HandoverPlan, num_steps: int, record_every: int) -> int:
    batch = int(plans.start.shape[0])
    if batch == 0:
        raise ValueError("no episodes to simulate")
    if num_steps < 1:
        raise ValueError(f"num_steps must be positive, got {num_steps}")
    if record_every and (record_every < 0 or num_steps % record_every):
        raise ValueError(f"record_every ({record_every}) must divide num_steps ({num_steps})")
    return batch


@functools.partial(jax.jit, static_argnames="num_steps")
def _controls(plans: HandoverPlan, timestep, num_steps: int):
    """[B, T, 7] references at t = i·dt, i = 0 … T − 1 (the control of step i)."""
    t = jnp.arange(num_steps, dtype=timestep.dtype) * timestep
    return jax.vmap(lambda p: jax.vmap(lambda s: reference(p, s))(t))(plans)


class MujocoBackend:
    """MuJoCo C, batched with ``mujoco.rollout`` on a persistent thread pool.

    Args:
      scene: the handover scene.
      nthread: rollout threads (default: every core of this machine).
      chunk_size: episodes per rollout call; bounds memory (each chunk holds its
        controls, states and sensors: about 350 bytes per episode step).
    """

    def __init__(self, scene: Scene, *, nthread: int | None = None, chunk_size: int = 256):
        self.scene = scene
        self.nthread = int(nthread or os.cpu_count() or 1)
        self.chunk_size = int(chunk_size)
        self._rollout = mujoco.rollout.Rollout(nthread=self.nthread)
        self._data = [mujoco.MjData(scene.model) for _ in range(self.nthread)]
        m = scene.model
        self._qpos = slice(1, 1 + m.nq)  # mjSTATE_FULLPHYSICS: time, qpos, qvel, act, ...
        self._qvel = slice(1 + m.nq, 1 + m.nq + m.nv)
        self._nstate = mujoco.mj_stateSize(m, mujoco.mjtState.mjSTATE_FULLPHYSICS)
        self._spec = int(mujoco.mjtState.mjSTATE_CTRL | mujoco.mjtState.mjSTATE_MOCAP_POS)

    def close(self):
        """Stops the thread pool."""
        self._rollout.close()

    def simulate(self, controller: Controller, plans: HandoverPlan, num_steps: int, *,
                 record_every: int = 0, progress=None) -> Simulation:
        """Simulates B planned episodes for ``num_steps`` steps each.

        Args:
          controller: the episodes' controller (limits for the monitor).
          plans: B plans (a leading batch axis on every field).
          num_steps: T, the same for every episode.
          record_every: if positive, also return the joint angles and tool centre after
            every ``record_every``-th step (it must divide T).
          progress: an optional progress bar (``jaxintent.progress.bar``), advanced by episodes.

        Returns:
          The :class:`Simulation`.
        """
        batch = _check(plans, num_steps, record_every)
        m, c = self.scene.model, min(self.chunk_size, batch)
        monitors, qpos_out, ee_out = [], [], []
        start = np.zeros((c, self._nstate))
        start[:, self._qpos] = np.asarray(controller.home, np.float64)[None, :]
        mocap = np.tile(m.body_pos[m.body_mocapid >= 0][None], (c, 1, 1))  # [c, nmocap, 3]
        timings = Timings()
        for lo in range(0, batch, c):
            n = min(c, batch - lo)
            # A fixed chunk shape keeps the jitted parts at one compilation.
            index = np.minimum(np.arange(lo, lo + c), batch - 1)
            chunk = jax.tree.map(lambda x: x[index], plans)  # noqa: B023
            ctrl = np.asarray(_controls(chunk, controller.timestep, num_steps), np.float64)
            hands = mocap.copy()
            hands[:, self.scene.hand_mocap] = np.asarray(chunk.hand, np.float64)
            control = np.concatenate(
                [ctrl, np.broadcast_to(hands.reshape(c, 1, -1), (c, num_steps, hands[0].size))],
                axis=2)
            with timings.timed("physics"):
                state, sensors = self._rollout.rollout(
                    m, self._data, start, control, control_spec=self._spec, nstep=num_steps)
            f32 = functools.partial(np.asarray, dtype=np.float32)
            monitor = monitor_states(
                controller, chunk, f32(state[..., self._qpos]), f32(state[..., self._qvel]),
                f32(sensors[..., self.scene.end_effector]),
                f32(sensors[..., self.scene.end_effector_in_hand]))
            monitors.append(jax.tree.map(lambda x: np.asarray(x)[:n], monitor))  # noqa: B023
            if record_every:
                k = record_every
                qpos_out.append(state[:n, k - 1::k, self._qpos])
                ee_out.append(sensors[:n, k - 1::k, self.scene.end_effector])
            if progress is not None:
                progress.update(n)
        wall, physics = timings.total(), timings.seconds.get("physics", 0.0)
        monitor = jax.tree.map(lambda *x: np.concatenate(x), *monitors)
        return Simulation(monitor=monitor,
                          qpos=np.concatenate(qpos_out) if record_every else None,
                          end_effector=np.concatenate(ee_out) if record_every else None,
                          num_steps=num_steps, wall_time=wall, physics_time=physics)


class MjxBackend:
    """MJX (the JAX implementation), jitted, vmapped and sharded over devices.

    Args:
      scene: the handover scene.
      devices: the devices to shard episodes over (default: ``jax.devices()``, which in a
        multi-process run are every process's).
    """

    def __init__(self, scene: Scene, *, devices=None):
        from mujoco import mjx

        self.scene = scene
        self.devices = list(jax.devices() if devices is None else devices)
        self.mesh = Mesh(np.array(self.devices), ("batch",))
        replicated = NamedSharding(self.mesh, P())
        # MJX's default device is jax.devices()[0], another process's in a multi-process run.
        local = jax.local_devices()[0]
        model = mjx.put_model(scene.model, device=local, impl="jax")
        self._model = _nonempty(distributed.put(model, replicated))
        self._data = _nonempty(distributed.put(mjx.make_data(model, device=local,
                                                             impl="jax"), replicated))
        self._compiled: dict[Any, Any] = {}

    def close(self):
        """Drops the compiled simulations (their device buffers go with them)."""
        self._compiled.clear()

    def _function(self, args, num_steps: int, record_every: int):
        """The compiled simulation for these argument shapes (compiled on first use) and
        the seconds this call spent compiling it (0 once compiled)."""
        key = (num_steps, record_every, args[-1].start.shape[0])
        if key in self._compiled:
            return self._compiled[key], 0.0
        run = functools.partial(_mjx_episode, hand_mocap=self.scene.hand_mocap,
                                end_effector=self.scene.end_effector,
                                end_effector_in_hand=self.scene.end_effector_in_hand,
                                num_steps=num_steps, record_every=record_every)
        batched = jax.vmap(run, in_axes=(None, None, None, 0))

        def body(model_leaves, data_leaves, controller, plans):
            return batched(self._model.rebuild(model_leaves),
                           self._data.rebuild(data_leaves), controller, plans)

        function = jax.jit(jax.shard_map(
            body, mesh=self.mesh, in_specs=(P(), P(), P(), P("batch")),
            out_specs=P("batch"), check_vma=False))
        timings = Timings()
        with timings.timed("compile"):
            self._compiled[key] = function.lower(*args).compile()
        return self._compiled[key], timings.seconds["compile"]

    def simulate(self, controller: Controller, plans: HandoverPlan, num_steps: int, *,
                 record_every: int = 0, progress=None) -> Simulation:
        """Simulates B planned episodes for ``num_steps`` steps each (see
        :meth:`MujocoBackend.simulate`; here the whole batch is one call, and the first
        call for a batch size, ``num_steps`` and ``record_every`` compiles, outside
        ``wall_time``)."""
        batch = _check(plans, num_steps, record_every)
        shards = len(self.devices)
        index = np.minimum(np.arange(-(-batch // shards) * shards), batch - 1)
        sharded = NamedSharding(self.mesh, P("batch"))
        padded = distributed.put(jax.tree.map(lambda x: np.asarray(x)[index], plans), sharded)
        replicated = distributed.put(controller, NamedSharding(self.mesh, P()))
        args = (self._model.leaves, self._data.leaves, replicated, padded)
        compiled, compile_time = self._function(args, num_steps, record_every)
        timings = Timings()
        with timings.timed("simulate"):
            monitor, recorded = jax.block_until_ready(compiled(*args))
        wall = timings.seconds["simulate"]
        monitor, recorded = distributed.gather((monitor, recorded))
        monitor = jax.tree.map(lambda x: x[:batch], monitor)
        if progress is not None:
            progress.update(batch)
        qpos, ee = ((r[:batch] for r in recorded) if record_every else (None, None))
        return Simulation(monitor=monitor, qpos=qpos, end_effector=ee, num_steps=num_steps,
                          wall_time=wall, physics_time=wall,
                          compile_time=compile_time)


class _Nonempty(NamedTuple):
    """A pytree's leaves that hold data, and how to put the zero-sized ones back."""

    leaves: list
    treedef: object
    empty: tuple  # (index, shape, dtype) of each zero-sized leaf

    def rebuild(self, leaves):
        """The pytree again, its zero-sized leaves made afresh (they carry no data)."""
        full, kept = [], iter(leaves)
        empty = {i: (shape, dtype) for i, shape, dtype in self.empty}
        for i in range(len(self.leaves) + len(self.empty)):
            full.append(jnp.zeros(*empty[i]) if i in empty else next(kept))
        return jax.tree.unflatten(self.treedef, full)


def _nonempty(tree) -> _Nonempty:
    """Splits off a pytree's zero-sized leaves. They must not cross the shard_map boundary:
    jaxlib 0.11.2's Shardy partitioner crashes (SIGSEGV while compiling) on a manual
    computation with a zero-sized parameter, and an MJX model of an arm with no contacts
    has several (e.g. its contact arrays)."""
    leaves, treedef = jax.tree.flatten(tree)
    empty = tuple((i, x.shape, x.dtype) for i, x in enumerate(leaves) if x.size == 0)
    return _Nonempty([x for x in leaves if x.size != 0], treedef, empty)


def _mjx_episode(model, data, controller: Controller, plan: HandoverPlan, *, hand_mocap,
                 end_effector, end_effector_in_hand, num_steps, record_every):
    """One episode in MJX: scan steps in blocks of ``record_every`` (all at once if 0)."""
    from mujoco import mjx

    dtype = controller.home.dtype
    block = record_every or num_steps
    data = data.replace(qpos=plan.start.astype(data.qpos.dtype),
                        qvel=jnp.zeros_like(data.qvel), ctrl=plan.start.astype(data.ctrl.dtype),
                        mocap_pos=data.mocap_pos.at[hand_mocap].set(plan.hand))

    def step(carry, i):
        d, monitor = carry
        d = mjx.step(model, d.replace(ctrl=reference(plan, i.astype(dtype) * controller.timestep)))
        monitor = monitor_update(controller, plan, monitor, d.qpos, d.qvel,
                                 d.sensordata[end_effector], d.sensordata[end_effector_in_hand])
        return (d, monitor), None

    def run_block(carry, first):
        carry = jax.lax.scan(step, carry, first + jnp.arange(block))[0]
        d = carry[0]
        return carry, (d.qpos, d.sensordata[end_effector])

    starts = jnp.arange(0, num_steps, block)
    (_, monitor), recorded = jax.lax.scan(run_block, (data, monitor_init(dtype)), starts)
    return monitor, (recorded if record_every else ())


def make_backend(name: str, scene: Scene, **options):
    """A backend by name: ``"mujoco"`` (:class:`MujocoBackend`) or ``"mjx"``."""
    if name == "mujoco":
        return MujocoBackend(scene, **options)
    if name == "mjx":
        return MjxBackend(scene, **options)
    raise ValueError(f"unknown backend {name!r}; use one of {BACKENDS}")
