"""The streaming state: one current belief per modality, replaced as events arrive."""

from __future__ import annotations

import functools
from collections.abc import Sequence
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jaxintent.fusion import _pool, check_fuse_shapes, check_fuse_values
from jaxintent.modality import UNAVAILABLE
from jaxintent.online._checks import check_event, check_event_shapes, modality_index
from jaxintent.reliability import Fusion
from jaxintent.validation import call_unchecked, checks_enabled, run_check

TIME_DTYPE = jnp.float32


class Event(NamedTuple):
    """One modality's new prediction, as it arrives.

    Batches (a stream of T events, E episodes of them) are the same NamedTuple with
    leading axes on every field.
    """

    # Device or host arrays: a replay builds its event streams in numpy.
    time: jax.Array | np.ndarray       # [] float32, seconds on the stream's clock
    modality: jax.Array | np.ndarray   # [] int32, index into the M modalities (the state's
    #                                    row order: registry order); numpy from Event.of,
    #                                    kept on the host
    log_probs: jax.Array | np.ndarray  # [K] the modality's distribution from its
    #                                    observation prefix
    available: jax.Array | np.ndarray  # [] bool, False: the modality has nothing usable yet

    @classmethod
    def of(cls, time, modality, log_probs, available=True, *,
           modalities: Sequence[str] | None = None) -> Event:
        """An event with the canonical dtypes (float32 time, int32 modality, bool).

        Python scalars are weakly typed in JAX; fixing the dtypes here keeps an event
        built from ``0.5`` and one built from ``np.float32(0.5)`` on one compilation.

        The modality is an index or, with ``modalities`` (the state's M modality names
        in row order, e.g. ``jaxintent.pipeline.registry.names()``), a name. Names are
        resolved here, in Python, before anything is traced. A name or host index stays
        on the host (a numpy int32), so that ``update`` checks its range without reading
        the device.

        Raises:
          ValueError: for a name without ``modalities`` or not among them (listing them),
            a negative index or one past ``modalities``, or a modality that is neither an
            integer nor a string.

        >>> import jax.numpy as jnp
        >>> import jaxintent as ji
        >>> lp = jnp.log(jnp.array([0.5, 0.3, 0.2]))
        >>> int(Event.of(0.0, "objects", lp, modalities=ji.MODALITIES).modality)
        3
        >>> Event.of(0.0, "object", lp, modalities=ji.MODALITIES)
        Traceback (most recent call last):
        ValueError: Event.of: no modality 'object'; known: ['speech', 'gesture', 'gaze', 'objects']
        """
        return cls(jnp.asarray(time, TIME_DTYPE), modality_index(modality, modalities),
                   jnp.asarray(log_probs), jnp.asarray(available, bool))


class State(NamedTuple):
    """What a stream has seen: each modality's latest usable belief."""

    log_probs: jax.Array  # [M, K] each modality's current belief; UNAVAILABLE rows unseen
    available: jax.Array  # [M] bool, the modality has produced a usable prediction
    time: jax.Array       # [] float32, time of the last event (−inf before the first)
    updates: jax.Array    # [] int32, events that replaced a row (available events)


def init(num_modalities: int, num_intentions: int, dtype=jnp.float32) -> State:
    """The state before any event: nothing available, rows ``UNAVAILABLE`` (0.0).

    Args:
      num_modalities: M, the modalities in registry order.
      num_intentions: K.
      dtype: of the belief rows.

    Returns:
      A ``State`` whose posterior is the prior (uniform by default).
    """
    if num_modalities < 1 or num_intentions < 1:
        raise ValueError(f"online.init: need num_modalities ≥ 1 and num_intentions ≥ 1, got "
                         f"{num_modalities} and {num_intentions}")
    return State(jnp.full((num_modalities, num_intentions), UNAVAILABLE, dtype),
                 jnp.zeros(num_modalities, bool), jnp.asarray(-jnp.inf, TIME_DTYPE),
                 jnp.zeros((), jnp.int32))


def _update(state: State, event: Event) -> State:
    # A one-hot row mask rather than `.at[m].set`: under `vmap` over states the scatter
    # becomes a batched scatter, while `where` is one elementwise pass that XLA fuses with
    # the posterior, and an out-of-range index simply matches no row.
    hit = (jnp.arange(state.available.shape[-1]) == event.modality) & event.available
    log_probs = jnp.where(hit[:, None], event.log_probs.astype(state.log_probs.dtype)[None, :],
                          state.log_probs)
    return State(log_probs, state.available | hit, jnp.asarray(event.time, state.time.dtype),
                 state.updates + jnp.any(hit).astype(state.updates.dtype))


@jax.jit
def _update_jit(state, event):
    check_event_shapes(state, event, "update")   # when traced: once per shape
    return _update(state, event)


def update(state: State, event: Event) -> State:
    """The state after ``event``.

    A modality's incremental prediction is computed from its whole observation prefix,
    so it *supersedes* that modality's previous one: it is the same evidence and more,
    not a new independent observation. Multiplying it into the old row would count the
    early evidence twice; the row is replaced.

    The availability rule: an event with ``available`` True replaces row
    ``event.modality`` and marks it available; one with ``available`` False changes
    nothing but the time. So a modality that has not yet produced a usable prediction
    stays unavailable (it is left out of the fusion, never stood in for by a uniform
    row), and one that has keeps its latest usable belief (a sensor dropping out for a
    moment does not erase what it has already said).

    Checked: the shapes and dtypes of state and event (when traced, so once per shape),
    and on every call a modality index outside ``[0, M)``, which is a ``ValueError``, not
    a dropped update (free for the host index ``Event.of`` makes; an index on the device
    is read back, a small transfer). Under ``jit`` or
    ``vmap`` a traced index cannot be read before the event runs: there an index outside
    ``[0, M)`` matches no row, so the event changes only the time, unless the checking
    mode (``jaxintent.checks``) is on, which raises when the compiled code runs and also
    refuses NaN, +inf or probabilities in an available event. Not checked: that events
    come in time order (the state's time is the last event's); ``validate_events``
    checks a recorded stream. Write it for one state and ``jax.vmap`` it over a batch of
    states and events.

    Args:
      state: the current ``State`` ([M, K] rows).
      event: one ``Event`` ([K] log-probabilities over the same intentions).

    Returns:
      The new ``State``.

    Raises:
      ValueError: "update: event.modality 7 is outside [0, 4): the state has M = 4
        modalities", and for shapes or dtypes that do not fit the state.

    >>> import jax.numpy as jnp
    >>> s = update(init(2, 2), Event.of(0.1, 1, jnp.log(jnp.array([0.8, 0.2]))))
    >>> s.available.tolist(), jnp.exp(posterior(s)).round(3)
    ([False, True], Array([0.8, 0.2], dtype=float32))
    """
    check_event(state, event, "update")
    return _update_jit(state, event)


def _posterior(state: State, fusion: Fusion | None = None) -> jax.Array:
    if fusion is None:
        return _pool(state.log_probs, state.available)
    if fusion.model.needs_quality:
        raise TypeError(f"online: the {fusion.name!r} fusion model weighs each observation "
                        "by its quality signals, which the streaming state does not compute "
                        "from prefixes; fuse with a model that reads none")
    return fusion.fuse(state.log_probs, state.available)


def _check_fusion(fusion, fn: str) -> None:
    # Per call, not in the trace, where an array passed by mistake is already a tracer.
    if fusion is not None and not isinstance(fusion, Fusion):
        raise TypeError(f"{fn}: fusion must be None (the IOP) or a jaxintent.reliability."
                        f"Fusion (e.g. reliability.load(path)), got {type(fusion).__name__}")


def _check_state_shapes(state, fn: str) -> None:
    check_fuse_shapes(fn, state.log_probs, state.available,
                      names=("state.log_probs", "state.available"))


@jax.jit
def _posterior_jit(state, fusion):
    _check_state_shapes(state, "posterior")   # when traced: once per shape
    return _posterior(state, fusion)


def posterior(state: State, fusion: Fusion | None = None) -> jax.Array:
    """The fused intention distribution of the state's available beliefs.

    The Independent Opinion Pool (``jaxintent.fuse(state.log_probs, state.available)``)
    over the modalities that have spoken, or with ``fusion`` (any
    :class:`~jaxintent.reliability.Fusion` whose model reads no quality signals, e.g.
    from ``reliability.load``) ``fusion.fuse(state.log_probs, state.available)``. With
    nothing available yet the pool is an empty product, and the answer is the prior
    (uniform for the IOP): no evidence, no preference — the IOP's own answer, not a
    special case. A fusion's parameters are an ordinary argument, so new values do not
    recompile.

    Args:
      state: a ``State``; leading batch axes ([..., M, K] rows) are fused row by row.
      fusion: ``None`` (the IOP) or a fitted fusion model.

    Returns:
      [..., K] fused log-probabilities.

    Raises:
      ValueError: for state fields whose shapes do not fit ("posterior: state.available
        has M = 3 modalities, state.log_probs has M = 4 ..."); in the checking mode
        (``jaxintent.checks``) also for NaN, +inf or probabilities in an available row.
      TypeError: for a ``fusion`` that is not a ``reliability.Fusion``, or one whose
        model reads quality signals.

    >>> import jax.numpy as jnp
    >>> from jaxintent import reliability
    >>> s = update(init(2, 2), Event.of(0.1, 0, jnp.log(jnp.array([0.75, 0.25]))))
    >>> s = update(s, Event.of(0.2, 1, jnp.log(jnp.array([0.1, 0.9]))))
    >>> ignore_second = reliability.weighted([1.0, 0.0])
    >>> bool(jnp.allclose(jnp.exp(posterior(s, ignore_second)), jnp.array([0.75, 0.25])))
    True
    """
    _check_fusion(fusion, "posterior")
    if checks_enabled():
        _check_state_shapes(state, "posterior")
        run_check(functools.partial(check_fuse_values, "posterior", name="state.log_probs"),
                  state.log_probs, state.available)
    return call_unchecked(_posterior_jit, state, fusion)


@jax.jit
def _step(state, event, fusion):
    check_event_shapes(state, event, "step")
    new = _update(state, event)
    return new, _posterior(new, fusion)


def step(state: State, event: Event, fusion: Fusion | None = None
         ) -> tuple[State, jax.Array]:
    """:func:`update` then :func:`posterior` in one compiled call: ``(new state, [K] fused
    log-probabilities)``.

    The same numbers as the two calls; for a control loop that updates one state at a
    time, one dispatch instead of two (16 µs against 19 µs at batch 1 on a 2-core CPU,
    ``benchmarks/online.py``; most of what is left is returning the new state). Checked
    as ``update`` is.

    >>> import jax.numpy as jnp
    >>> s, p = step(init(2, 2), Event.of(0.1, 1, jnp.log(jnp.array([0.8, 0.2]))))
    >>> jnp.exp(p).round(3)
    Array([0.8, 0.2], dtype=float32)
    """
    check_event(state, event, "step")
    _check_fusion(fusion, "step")
    return call_unchecked(_step, state, event, fusion)
