"""``evaluate_subsets`` with the examples sharded over a mesh that may span processes.

Each device runs ``evaluate_subsets``'s scan over its own rows; only the per-subset
statistics (a few kB) cross devices, all-gathered and merged in device order.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
from jax import lax

from jaxintent import distributed
from jaxintent._evaluate_subsets import (
    NUM_BINS,
    SubsetSummary,
    _accumulate,
    _check_shapes,
    _merge_stacked,
    _summarise,
    default_chunk,
)


def evaluate_subsets_sharded(log_probs: jax.Array, labels: jax.Array,
                             mask: jax.Array | None = None, weights: jax.Array | None = None,
                             *, mesh: jax.sharding.Mesh, count: int | None = None,
                             chunk: int | None = None, per_example: bool = True,
                             num_bins: int = NUM_BINS) -> SubsetSummary:
    """:func:`evaluate_subsets` with the examples sharded over every device of ``mesh``,
    which may span processes (``jaxintent.distributed``).

    Each device accumulates its own rows chunk by chunk, exactly as
    :func:`evaluate_subsets`; the devices' statistics (a few kB) are then gathered across
    the mesh and merged in device order, so the only traffic between devices, and
    between processes, is those statistics. The result equals :func:`evaluate_subsets`
    on the same rows to float32 rounding (the merge order differs).

    Args:
      log_probs, labels, mask, weights: as :func:`evaluate_subsets`, with N a multiple of
        the mesh's size: host arrays, or global arrays sharded along N over the mesh's
        (first) axis, e.g. from ``jaxintent.distributed.shard_rows``; ``weights`` is
        replicated.
      mesh: a one-axis mesh (its axis is the examples').
      count: the examples that count: rows ``≥ count`` are padding (default: all N).
      chunk, per_example, num_bins: as :func:`evaluate_subsets`.

    Returns:
      A ``SubsetSummary``; its per-example outputs are global [S, N] arrays sharded along
      N (rows ≥ ``count`` are padding; ``jaxintent.distributed.gather`` brings them to
      the host).
    """
    (axis,) = mesh.axis_names
    devices = mesh.devices.size
    n = log_probs.shape[0]
    count = n if count is None else int(count)
    if n % devices or not 0 < count <= n:
        raise ValueError(f"log_probs: N = {n} rows must be a multiple of the mesh's "
                         f"{devices} devices and hold count = {count} ≥ 1 examples")
    _check_shapes(log_probs, labels, mask, weights, chunk)
    chunk = default_chunk() if chunk is None else chunk
    local = n // devices
    distributed.barrier("evaluate_subsets")  # its all_gather: every process at once
    return _sharded(mesh, axis, min(chunk, local), per_example, num_bins,
                    mask is not None, weights is not None)(log_probs, labels, mask, weights,
                                                           jnp.int32(count))


@functools.lru_cache(maxsize=32)
def _sharded(mesh, axis, c, per_example, num_bins, masked, weighted):
    """The jitted shard_map of one configuration (compiled once per input shape)."""
    from jax.sharding import PartitionSpec as P

    def local(log_probs, labels, mask, weights, count):
        n = labels.shape[0]
        rows = lax.axis_index(axis) * n + jnp.arange(n) < count
        total, conf, hit = _accumulate(log_probs, labels, mask, weights, c, per_example,
                                       num_bins, rows)
        every = jax.tree.map(lambda x: lax.all_gather(x, axis), total)
        return _summarise(_merge_stacked(every), conf, hit)

    rows, replicated = P(axis), P()
    per = P(None, axis) if per_example else None
    out = SubsetSummary._make([replicated] * (len(SubsetSummary._fields) - 2) + [per, per])
    function = jax.shard_map(
        local, mesh=mesh, out_specs=out, check_vma=False,
        in_specs=(rows, rows, rows if masked else None, replicated if weighted else None,
                  replicated))
    return jax.jit(function)
