"""Fusion of per-modality intention distributions: the Independent Opinion Pool.

The Independent Opinion Pool (Berger 1985; Trick et al. 2019) multiplies the modalities'
distributions and renormalises,

    p(y | x_1..M) ∝ p(y) Π_m p_m(y | x_m)^{w_m [m available]},

with w_m = 1 and a uniform prior p(y). Agreeing cues sharpen the result (entropy drops),
conflicting ones flatten it. In log space the product is a masked, weighted sum followed by
``log_softmax``, so a missing modality is a ``False`` in a mask, never a special case, and
all 2^M − 1 modality subsets are one ``vmap`` over masks.
"""

from __future__ import annotations

import functools
import itertools
from collections.abc import Sequence

import jax
import jax.numpy as jnp
import numpy as np

from jaxintent.validation import check_log_probs, run_check, validate_weights

# Probabilities are floored at this value before fusion (libsvm clips pairwise
# probabilities to [1e-7, 1 - 1e-7] for the same reason): a single classifier saying
# "impossible" must not veto every other modality with log(0) = -inf, and the product
# stays finite under total conflict.
PROBABILITY_FLOOR = 1e-7
LOG_PROBABILITY_FLOOR = float(np.log(PROBABILITY_FLOOR))


def fuse(log_probs: jax.Array, mask: jax.Array | None = None,
         weights: jax.Array | None = None, log_prior: jax.Array | None = None) -> jax.Array:
    """Fuses per-modality distributions by the (weighted) Independent Opinion Pool.

    ``fused = log_softmax(log_prior + Σ_m mask_m · w_m · max(log p_m, log 1e-7))``.

    Args:
      log_probs: [..., M, K] log-probabilities of M modalities over K intentions (rows need
        not be normalised: the pool is invariant to a per-modality constant).
      mask: [..., M] bool, False where a modality is unavailable; ``None`` = all available.
        With every modality masked the result is the prior.
      weights: [M] or [..., M] non-negative reliability weights; ``None`` = all ones (the
        Independent Opinion Pool).
      log_prior: [K] or [..., K] log prior over intentions; ``None`` = uniform.

    Returns:
      [..., K] normalised log-probabilities.

    Raises:
      ValueError: for shapes that do not fit ``log_probs`` (always, also when traced:
        "fuse: log_probs must be [..., M, K] (at least 2-D), got shape (9,)"); in the
        checking mode (``jaxintent.checks``) also for NaN or +inf in an available row,
        rows that look like probabilities rather than log-probabilities, and NaN,
        infinite or negative weights.

    >>> import jax.numpy as jnp
    >>> p = jnp.log(jnp.array([[0.6, 0.4], [0.6, 0.4]]))
    >>> [round(float(x), 3) for x in jnp.exp(fuse(p))]
    [0.692, 0.308]
    """
    check_fuse_shapes("fuse", log_probs, mask, weights, log_prior)
    run_check(functools.partial(check_fuse_values, "fuse"), log_probs, mask, weights)
    return _pool(log_probs, mask, weights, log_prior)


def _pool(log_probs, mask=None, weights=None, log_prior=None):
    """``fuse`` without its checks, for callers that have checked (or built) the inputs."""
    logits = jnp.sum(_contributions(log_probs, mask, weights), axis=-2)
    if log_prior is not None:
        logits = logits + _lift(log_prior, logits.ndim)
    return jax.nn.log_softmax(logits, axis=-1)


def check_fuse_shapes(fn: str, log_probs, mask=None, weights=None, log_prior=None, *,
                      batch: bool = False, names=("log_probs", "mask")) -> None:
    """Checks the shapes of fusion arguments against ``log_probs`` [..., M, K].

    Python on ``.shape`` only: free at trace time, so it runs on traced arrays too.

    Args:
      fn: the public function, which starts each message ("fuse: ...").
      log_probs, mask, weights, log_prior: as for ``fuse`` (``None``: not given).
      batch: ``log_probs`` must be exactly [N, M, K] (``fuse_subsets``), not [..., M, K].
      names: what ``log_probs`` and ``mask`` are called in the caller's signature.

    Raises:
      ValueError: naming the argument, the expected shape and the shape it has.
    """
    lp_name, mask_name = names
    shape = tuple(np.shape(log_probs))
    if not batch and len(shape) < 2:
        raise ValueError(f"{fn}: {lp_name} must be [..., M, K] (at least 2-D), got shape "
                         f"{shape}")
    if batch and len(shape) != 3:
        raise ValueError(f"{fn}: {lp_name} must be [N, M, K] (3-D), got shape {shape}")
    lead, (m, k) = shape[:-2], shape[-2:]
    if m < 1 or k < 1:
        raise ValueError(f"{fn}: {lp_name} must have M ≥ 1 modalities and K ≥ 1 intentions, "
                         f"got shape {shape}")
    for name, x, size, axis in ((mask_name, mask, m, "M"), ("weights", weights, m, "M"),
                                ("log_prior", log_prior, k, "K")):
        if x is None:
            continue
        got = tuple(np.shape(x))
        what = "modalities" if axis == "M" else "intentions"
        if not got:
            raise ValueError(f"{fn}: {name} must be [..., {axis}] with {axis} = {size}, got "
                             f"shape ()")
        if len(got) > len(shape) - 1:
            raise ValueError(f"{fn}: {name} must be [..., {axis}] with at most "
                             f"{len(shape) - 1} axes, one less than {lp_name} {shape}, got "
                             f"shape {got}")
        if got[-1] != size:
            raise ValueError(f"{fn}: {name} has {axis} = {got[-1]} {what}, {lp_name} has "
                             f"{axis} = {size} ({name} shape {got}, {lp_name} shape {shape})")
        try:
            np.broadcast_shapes(got[:-1], lead)
        except ValueError:
            raise ValueError(f"{fn}: {name} must be [..., {axis}] with leading axes that "
                             f"broadcast against {lp_name}' leading axes {lead}, got shape {got}"
                             ) from None


def check_fuse_values(fn: str, log_probs, mask=None, weights=None, *,
                      name: str = "log_probs") -> None:
    """The checking mode's host check of fusion inputs (numpy arrays; see ``fuse``)."""
    rows = None if mask is None else np.asarray(mask, bool)
    check_log_probs(log_probs, rows, name=f"{fn}: {name}")
    if weights is not None:
        validate_weights(weights, np.shape(log_probs)[-2], name=fn)


def _contributions(log_probs, mask, weights):
    """[..., M, K] terms mask_m · w_m · max(log p_m, floor) of the pooled sum."""
    contribution = jnp.maximum(log_probs, LOG_PROBABILITY_FLOOR)
    if mask is not None:
        # where, not multiply, and before the weights: a masked modality contributes
        # exactly nothing, even NaN, to the value and to the weights' gradient.
        contribution = jnp.where(_lift(mask[..., None], log_probs.ndim), contribution, 0.0)
    if weights is not None:
        contribution = _lift(weights[..., None], log_probs.ndim) * contribution
    return contribution


def _lift(x: jax.Array, ndim: int) -> jax.Array:
    """Prepends unit axes so that ``x`` broadcasts against an array of rank ``ndim``
    without implicit rank promotion (which the test suite turns into an error)."""
    return jnp.reshape(x, (1,) * (ndim - x.ndim) + x.shape)


def subset_masks(modalities: Sequence[str]) -> tuple[tuple[tuple[str, ...], ...], np.ndarray]:
    """All non-empty subsets of ``modalities``, by size and then by modality order.

    Args:
      modalities: the M modality names, in the order of the ``M`` axis.

    Returns:
      ``(names, masks)``: ``names[s]`` is the tuple of modality names of subset ``s`` and
      ``masks`` is a [2^M − 1, M] bool array with ``masks[s, m]`` true iff modality ``m`` is
      in subset ``s``.

    >>> names, masks = subset_masks(["speech", "gesture"])
    >>> names
    (('speech',), ('gesture',), ('speech', 'gesture'))
    """
    modalities = tuple(modalities)
    if len(set(modalities)) != len(modalities) or not modalities:
        raise ValueError(f"modalities must be distinct and non-empty, got {modalities}")
    m = len(modalities)
    combos = [c for size in range(1, m + 1) for c in itertools.combinations(range(m), size)]
    masks = np.zeros((len(combos), m), dtype=bool)
    for s, c in enumerate(combos):
        masks[s, list(c)] = True
    names = tuple(tuple(modalities[i] for i in c) for c in combos)
    return names, masks


@functools.cache
def _subset_mask_array(num_modalities: int) -> np.ndarray:
    return subset_masks([str(i) for i in range(num_modalities)])[1]


IMPLEMENTATIONS = ("contraction", "sums", "intention_major")


def fuse_subsets(log_probs: jax.Array, mask: jax.Array | None = None,
                 weights: jax.Array | None = None, *,
                 implementation: str | None = None) -> jax.Array:
    """Fuses every non-empty modality subset in one compiled call.

    Equal to ``vmap(lambda s: fuse(log_probs, mask & s, weights))`` over the subset masks;
    the implementations differ only in how XLA lays the work out:

    * ``"contraction"``: ``logits[s] = Σ_m subset[s, m] · contribution[:, m]`` as one dot
      product (on XLA:CPU 2–3× faster than the vmapped masked sums);
    * ``"sums"``: each subset's logits as an explicit sum of its members' slices, which
      XLA can fuse into its consumers without materialising the [S, N, K] sums;
    * ``"intention_major"``: the ``"sums"`` computed on [S, K, N], so the reductions over
      the K = 9 intentions run along a major axis, then transposed to [S, N, K].

    Args:
      log_probs: [N, M, K] per-modality log-probabilities.
      mask: [N, M] bool availability; ``None`` = all available. A subset's fusion uses
        only its available members (none available: uniform).
      weights: optional [M] reliability weights, as in ``fuse``.
      implementation: one of ``IMPLEMENTATIONS``; ``None`` picks ``"contraction"`` on CPU
        and ``"sums"`` elsewhere (``benchmarks/fusion.py`` times all three).

    Returns:
      [S, N, K] fused log-probabilities, S = 2^M − 1, subsets in ``subset_masks`` order.

    Raises:
      ValueError: as ``fuse`` ("fuse_subsets: mask has M = 4 modalities, log_probs has
        M = 3 ..."), and for an unknown ``implementation``.
    """
    if implementation is not None and implementation not in IMPLEMENTATIONS:
        raise ValueError(f"implementation must be one of {IMPLEMENTATIONS} or None, got "
                         f"{implementation!r}")
    check_fuse_shapes("fuse_subsets", log_probs, mask, weights, batch=True)
    run_check(functools.partial(check_fuse_values, "fuse_subsets"), log_probs, mask, weights)
    return _fuse_subsets(log_probs, mask, weights, implementation=implementation)


@functools.partial(jax.jit, static_argnames="implementation")
def _fuse_subsets(log_probs, mask, weights, *, implementation):
    masks = _subset_mask_array(log_probs.shape[-2])
    contribution = _contributions(log_probs, mask, weights)

    def contraction(c):
        # HIGHEST: sums of log-probabilities reach -64 and must not be rounded to TF32.
        logits = jnp.einsum("sm,nmk->snk", jnp.asarray(masks, c.dtype), c,
                            precision=jax.lax.Precision.HIGHEST)
        return jax.nn.log_softmax(logits, axis=-1)

    def sums(c):
        logits = jnp.stack([sum(c[:, m] for m in np.flatnonzero(row)) for row in masks])
        return jax.nn.log_softmax(logits, axis=-1)

    def intention_major(c):
        c = jnp.transpose(c, (1, 2, 0))  # [M, K, N]
        logits = jnp.stack([sum(c[m] for m in np.flatnonzero(row)) for row in masks])
        return jnp.transpose(jax.nn.log_softmax(logits, axis=1), (0, 2, 1))

    chosen = {"contraction": contraction, "sums": sums, "intention_major": intention_major}
    if implementation is None:
        # Chosen when tracing, for the default backend (lax.platform_dependent would keep
        # XLA from fusing the contributions into either branch).
        implementation = "contraction" if jax.default_backend() == "cpu" else "sums"
    return chosen[implementation](contribution)
