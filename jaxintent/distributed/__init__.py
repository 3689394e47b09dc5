"""Runs that span processes, on JAX's own multi-controller runtime.

Every process runs the same program (SPMD). :func:`initialize` joins them through
``jax.distributed.initialize``; afterwards ``jax.devices()`` lists the devices of every
process and a ``jax.sharding.Mesh`` over them spans the run. What is sharded and what is
replicated is decided by the callers:

* the stress test's MJX handovers (``jaxintent.robot.backends.MjxBackend``): episodes
  are sharded over all devices of all processes, each process builds only the shards of
  its own devices (:func:`put`), and the per-episode monitors come back to every
  process (:func:`gather`);
* ``jaxintent.evaluate_subsets_sharded``: examples are sharded, each process reads only its
  own rows (:func:`shard_rows`), and the per-subset sums are
  reduced across devices inside the computation;
* everything else (training, the observation pools, planning, the gate) is replicated:
  every process computes it from the same seeds and gets the same numbers.

Only process 0 writes files (:func:`is_main`); every process's log lines carry its rank.

A run is started either by :func:`launch` (``jaxintent stress ... --processes P`` starts P
local processes: for testing, and for a host with several GPUs, one process each) or by a
cluster manager that starts the same command once per host or GPU with these variables:

====================================  ===================================================
``JAXINTENT_COORDINATOR``             ``host:port`` of process 0's coordinator
``JAXINTENT_NUM_PROCESSES``           how many processes take part
``JAXINTENT_PROCESS_ID``              this process's rank, 0 … P − 1
``JAXINTENT_LOCAL_DEVICE_IDS``        optional: this process's GPUs, e.g. ``0`` or ``0,1``
``JAXINTENT_CPU_DEVICES``             optional: virtual CPU devices per process (CPU runs)
``JAXINTENT_DISTRIBUTED_TIMEOUT``     optional: seconds to wait for every process to join
                                      and for a silent process's heartbeat (default 60)
``JAXINTENT_BARRIER_TIMEOUT``         optional: seconds every collective waits for the
                                      slowest process to reach it (default 1800)
``JAXINTENT_DISTRIBUTED=auto``        instead of the first three: let JAX detect the
                                      cluster (SLURM, Open MPI, Kubernetes, TPU pods)
====================================  ===================================================

A process that never joins makes the others fail at the end of the timeout with an error
that says so; a process that dies later stops sending heartbeats, and JAX's coordination
service ends the others within about the same time, so a run fails rather than hangs.
:func:`launch` also stops the siblings of a failed process at once.
"""

from jaxintent.distributed._launch import free_port, launch
from jaxintent.distributed._runtime import (
    DEFAULT_BARRIER_TIMEOUT_S,
    DEFAULT_TIMEOUT_S,
    ENV_AUTO,
    ENV_BARRIER_TIMEOUT,
    ENV_COORDINATOR,
    ENV_CPU_DEVICES,
    ENV_LOCAL_DEVICE_IDS,
    ENV_NUM_PROCESSES,
    ENV_PROCESS_ID,
    ENV_TIMEOUT,
    Runtime,
    barrier,
    end_now,
    fail_fast,
    gather,
    initialize,
    initialize_from_env,
    is_main,
    process_count,
    process_index,
    put,
    rows_of_process,
    shard_rows,
)

__all__ = [
    "DEFAULT_BARRIER_TIMEOUT_S", "DEFAULT_TIMEOUT_S", "ENV_AUTO", "ENV_BARRIER_TIMEOUT",
    "ENV_COORDINATOR", "ENV_CPU_DEVICES", "ENV_LOCAL_DEVICE_IDS", "ENV_NUM_PROCESSES",
    "ENV_PROCESS_ID", "ENV_TIMEOUT", "Runtime", "barrier", "end_now",
    "fail_fast", "free_port", "gather", "initialize", "initialize_from_env", "is_main",
    "launch", "process_count", "process_index", "put", "rows_of_process", "shard_rows",
]
