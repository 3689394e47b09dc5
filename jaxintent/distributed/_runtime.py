"""The multi-process runtime: joining a run, laying out and gathering arrays, barriers."""

from __future__ import annotations

import contextlib
import dataclasses
import os
import re
import socket
import sys
import time
import traceback
from collections.abc import Mapping, Sequence

import numpy as np

ENV_COORDINATOR = "JAXINTENT_COORDINATOR"
ENV_NUM_PROCESSES = "JAXINTENT_NUM_PROCESSES"
ENV_PROCESS_ID = "JAXINTENT_PROCESS_ID"
ENV_LOCAL_DEVICE_IDS = "JAXINTENT_LOCAL_DEVICE_IDS"
ENV_CPU_DEVICES = "JAXINTENT_CPU_DEVICES"
ENV_TIMEOUT = "JAXINTENT_DISTRIBUTED_TIMEOUT"
ENV_AUTO = "JAXINTENT_DISTRIBUTED"
ENV_BARRIER_TIMEOUT = "JAXINTENT_BARRIER_TIMEOUT"
DEFAULT_TIMEOUT_S = 60
# Processes may reach a collective far apart (one compiles or writes longer); gloo waits
# only 30 s for its peers, so every collective is preceded by a barrier that waits this
# long. A dead process is caught sooner, by its missing heartbeats.
DEFAULT_BARRIER_TIMEOUT_S = 1800
_runtime = None  # this process's Runtime once initialize() has run


@dataclasses.dataclass(frozen=True)
class Runtime:
    """This process's place in a multi-process run."""

    process_id: int
    num_processes: int
    coordinator: str | None  # None: detected by JAX (``JAXINTENT_DISTRIBUTED=auto``)
    barrier_timeout_s: int = DEFAULT_BARRIER_TIMEOUT_S

    @property
    def is_main(self) -> bool:
        return self.process_id == 0


def initialize(coordinator: str | None, num_processes: int | None, process_id: int | None,
               *, local_device_ids: Sequence[int] | None = None,
               cpu_devices: int | None = None, timeout_s: int = DEFAULT_TIMEOUT_S,
               barrier_timeout_s: int = DEFAULT_BARRIER_TIMEOUT_S) -> Runtime:
    """Joins this process to a multi-process run (``jax.distributed.initialize``).

    Call it before any JAX computation. On CPU the cross-process collectives use gloo.

    Args:
      coordinator: ``host:port`` of process 0 (it listens there); ``None`` with the two
        counts ``None`` lets JAX detect a cluster manager.
      num_processes: how many processes take part.
      process_id: this process's rank.
      local_device_ids: the accelerators this process drives (default: all it sees).
      cpu_devices: virtual CPU devices of this process (``jax_num_cpu_devices``).
      timeout_s: how long to wait for every process to join, and how long a process may
        miss heartbeats before the run is ended.
      barrier_timeout_s: how long :func:`barrier` waits for the slowest process.

    Raises:
      RuntimeError: a process other than 0 could not reach the coordinator within
        ``timeout_s``. (Where process 0 waits in vain for the others, JAX ends it with a
        ``DEADLINE_EXCEEDED`` message after the line this function writes to stderr.)
    """
    import jax

    jax.config.update("jax_cpu_collectives_implementation", "gloo")
    if cpu_devices is not None:
        jax.config.update("jax_num_cpu_devices", int(cpu_devices))
    if coordinator is not None:
        print(f"jaxintent: process {process_id} of {num_processes} joining the run at "
              f"{coordinator} (waiting at most {timeout_s} s for every process)",
              file=sys.stderr, flush=True)
        if process_id:
            _wait_for(coordinator, timeout_s, process_id, num_processes)
    try:
        jax.distributed.initialize(
            coordinator, num_processes, process_id, local_device_ids=local_device_ids,
            initialization_timeout=int(timeout_s), heartbeat_timeout_seconds=int(timeout_s),
            shutdown_timeout_seconds=int(timeout_s))
    except Exception as e:  # XlaRuntimeError (DEADLINE_EXCEEDED, UNAVAILABLE, ...)
        raise RuntimeError(
            f"process {process_id} of {num_processes} could not join the run at "
            f"{coordinator or 'the detected coordinator'} within {timeout_s} s (did every "
            f"process start, with the same {ENV_COORDINATOR}?): {e}") from e
    global _runtime
    _runtime = Runtime(jax.process_index(), jax.process_count(), coordinator,
                       int(barrier_timeout_s))
    return _runtime


_barriers = 0  # barriers passed so far: each gets its own id, the same in every process


def barrier(name: str) -> None:
    """Waits until every process of the run has reached this point (JAX's coordination
    service; nothing to do in a single-process run). Every process must call the same
    barriers in the same order.

    Raises:
      RuntimeError: a process did not arrive within the run's barrier timeout.
    """
    global _barriers
    if _runtime is None or _runtime.num_processes == 1:
        return
    from jax._src import distributed as jax_distributed  # the runtime's own client

    _barriers += 1
    client = jax_distributed.global_state.client
    if client is None:
        raise RuntimeError(f"barrier {name!r}: JAX's distributed runtime is not initialised "
                           "in this process (jaxintent.distributed.initialize first)")
    try:
        client.wait_at_barrier(
            f"jaxintent/{_barriers}/{name}", _runtime.barrier_timeout_s * 1000)
    except Exception as e:
        raise RuntimeError(f"process {_runtime.process_id}: not every process reached "
                           f"barrier {name!r} within {_runtime.barrier_timeout_s} s "
                           f"({ENV_BARRIER_TIMEOUT}): {e}") from e


@contextlib.contextmanager
def fail_fast():
    """In a multi-process run, an exception inside ends this process at once, after its
    traceback, rather than in JAX's shutdown barrier, where it would wait for the others
    (which would wait for it in their next collective)."""
    try:
        yield
    except BaseException:
        if _runtime is None or _runtime.num_processes == 1:
            raise
        traceback.print_exc()
        end_now(1)


def end_now(status: int) -> None:
    """Ends this process with ``status`` at once, skipping JAX's shutdown barrier (for a
    failed process of a multi-process run: the others are told by its absence)."""
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(status)


def _wait_for(coordinator: str, timeout_s: float, process_id, num_processes) -> None:
    """Waits until the coordinator accepts connections (JAX itself would abort the
    process with a bare DEADLINE_EXCEEDED)."""
    host, _, port = coordinator.rpartition(":")
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            with socket.create_connection((host, int(port)), timeout=1.0):
                return
        except (OSError, ValueError) as e:
            if time.monotonic() > deadline or isinstance(e, ValueError):
                raise RuntimeError(
                    f"process {process_id} of {num_processes} could not reach the "
                    f"coordinator at {coordinator} within {timeout_s} s (is process 0 "
                    f"running, with the same {ENV_COORDINATOR}?): {e}") from e
            time.sleep(0.2)


def initialize_from_env(environ: Mapping[str, str] | None = None) -> Runtime | None:
    """:func:`initialize` from the ``JAXINTENT_*`` variables (module docstring).

    Returns:
      The runtime, or ``None`` where the variables describe no multi-process run (a
      plain single-process run: nothing is initialised).

    Raises:
      ValueError: a variable is malformed or missing (named in the message).
    """
    env = os.environ if environ is None else environ
    cpu = _int(env, ENV_CPU_DEVICES, minimum=1)
    timeout = _int(env, ENV_TIMEOUT, minimum=1) or DEFAULT_TIMEOUT_S
    barrier_s = _int(env, ENV_BARRIER_TIMEOUT, minimum=1) or DEFAULT_BARRIER_TIMEOUT_S
    ids = env.get(ENV_LOCAL_DEVICE_IDS) or None
    if ids is not None and not re.fullmatch(r"\d+(,\d+)*", ids):
        raise ValueError(f"{ENV_LOCAL_DEVICE_IDS}={ids!r}: expected device numbers "
                         "separated by commas, e.g. 0 or 0,1")
    device_ids = None if ids is None else [int(i) for i in ids.split(",")]
    if env.get(ENV_AUTO, "").lower() == "auto":
        return initialize(None, None, None, local_device_ids=device_ids, cpu_devices=cpu,
                          timeout_s=timeout, barrier_timeout_s=barrier_s)
    count = _int(env, ENV_NUM_PROCESSES, minimum=1)
    if count is None or count == 1:
        if cpu is not None:
            import jax

            jax.config.update("jax_num_cpu_devices", cpu)
        return None
    coordinator, rank = env.get(ENV_COORDINATOR), _int(env, ENV_PROCESS_ID, minimum=0)
    if not coordinator or rank is None:
        missing = [n for n, v in ((ENV_COORDINATOR, coordinator), (ENV_PROCESS_ID, rank))
                   if v in (None, "")]
        raise ValueError(f"{ENV_NUM_PROCESSES}={count} needs {' and '.join(missing)} too")
    if rank >= count:
        raise ValueError(f"{ENV_PROCESS_ID}={rank}: expected 0 … {count - 1} "
                         f"({ENV_NUM_PROCESSES}={count})")
    return initialize(coordinator, count, rank, local_device_ids=device_ids, cpu_devices=cpu,
                      timeout_s=timeout, barrier_timeout_s=barrier_s)


def _int(env: Mapping[str, str], name: str, *, minimum: int) -> int | None:
    value = env.get(name)
    if value in (None, ""):
        return None
    try:
        number = int(value)
    except ValueError:
        number = None
    if number is None or number < minimum:
        raise ValueError(f"{name}={value!r}: expected an integer ≥ {minimum}")
    return number


def process_index() -> int:
    """This process's rank (0 in a single-process run)."""
    import jax

    return jax.process_index()


def process_count() -> int:
    """How many processes the run has (1 in a single-process run)."""
    import jax

    return jax.process_count()


def is_main() -> bool:
    """Whether this process writes the run's files (rank 0)."""
    return process_index() == 0


def put(tree, sharding):
    """A global copy of every leaf of ``tree`` (the same host values in every process)
    laid out by ``sharding``, replicated or sharded; each process transfers only its own
    devices' parts (``jax.make_array_from_callback``; ``jax.device_put`` of a committed
    array would be a cross-host transfer)."""
    import jax

    def one(leaf):
        host = np.asarray(leaf)
        return jax.make_array_from_callback(host.shape, sharding, lambda index: host[index])

    return jax.tree.map(one, tree)


def rows_of_process(total: int, multiple: int = 1) -> slice:
    """The rows ``[start, stop)`` of ``total`` that this process holds in a row-sharded
    run (:func:`shard_rows`), after padding ``total`` up to a multiple of ``multiple``
    (the global device count) and splitting it evenly over the processes; rows past
    ``total`` are padding."""
    import jax

    padded = -(-total // multiple) * multiple
    count = jax.process_count()
    per = padded // count
    start = jax.process_index() * per
    return slice(start, start + per)


def shard_rows(read, count: int, sharding):
    """A global array of ``count`` rows sharded by rows over ``sharding``'s mesh, of which
    this process reads only its own (``jax.make_array_from_process_local_data``).

    Args:
      read: ``read(rows) -> array`` for a ``slice`` of the rows ``[0, count)`` (a numpy
        array, a memory-mapped file, a generator of synthetic rows).
      count: the rows that exist.
      sharding: a ``NamedSharding`` whose first mesh axis splits the rows.

    Returns:
      A [P, ...] global array with P = ``count`` padded to a multiple of the mesh's size;
      rows ≥ ``count`` are zeros (pass ``count`` on, e.g. to ``evaluate_subsets_sharded``).
    """
    import jax

    rows = rows_of_process(count, sharding.mesh.devices.size)
    mine = np.asarray(read(slice(rows.start, min(rows.stop, count))))
    local = np.zeros((rows.stop - rows.start, *mine.shape[1:]), mine.dtype)
    local[:len(mine)] = mine
    total = (rows.stop - rows.start) * jax.process_count()
    return jax.make_array_from_process_local_data(sharding, local, (total, *local.shape[1:]))


def gather(tree):
    """Every leaf of ``tree`` as a host numpy array holding all of its rows, in every
    process (``process_allgather`` in a multi-process run)."""
    import jax

    if jax.process_count() == 1:
        return jax.tree.map(np.asarray, tree)
    from jax.experimental import multihost_utils

    barrier("gather")
    return jax.tree.map(np.asarray, multihost_utils.process_allgather(tree, tiled=True))


