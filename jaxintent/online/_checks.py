"""Host-side checks of events, states and fusion arguments, before anything is traced.

Each raises ``ValueError`` naming the field (``events.time``) and the first offending
position, as a numpy index (``(e, t)`` in a batch of episodes, ``t`` in one stream).
Under an outer ``jax.jit`` or ``jax.vmap`` the values cannot be seen: shapes and dtypes
are still checked, values only in the checking mode (``jaxintent.checks``), which stages
the same host checks into the trace.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from jaxintent.validation import (
    check_log_probs,
    checks_enabled,
    first_index,
    index_text,
    run_check,
)

if TYPE_CHECKING:  # _state imports this module: Event is imported where it is used
    from jaxintent.online._state import Event


def _concrete(x) -> bool:
    import jax

    return not isinstance(x, jax.core.Tracer)


def modality_index(modality, modalities: Sequence[str] | None = None, *,
                   fn: str = "Event.of"):
    """A modality given by index or by name, as an int32 index (host-side when it can be).

    Args:
      modality: an integer index into the M modalities, or a modality's name. A traced
        or device index is passed through unread (``update`` checks its range).
      modalities: the M modality names in the state's row order, which resolves a name
        (the registry's order, ``jaxintent.pipeline.registry.names()``, for the states
        the pipeline builds; ``jaxintent.MODALITIES`` for the built-in four).
      fn: the public function, which starts each message.

    Returns:
      A numpy int32 scalar array for a name or a host integer; a jax int32 array for a
      jax one.

    Raises:
      ValueError: for a name without ``modalities``, a name not among them (listing
        them), a negative index or one past ``modalities``, or something that is neither
        an integer nor a string.
    """
    import jax
    import jax.numpy as jnp

    if modalities is not None:
        modalities = tuple(modalities)
        if not all(isinstance(n, str) for n in modalities) or len(set(modalities)) != len(
                modalities):
            raise ValueError(f"{fn}: modalities must be distinct names, got {modalities}")
    if isinstance(modality, str):
        if modalities is None:
            raise ValueError(f"{fn}: modality {modality!r} is a name; pass modalities=, the "
                             "names of the state's M modalities in row order (e.g. "
                             "jaxintent.pipeline.registry.names(), or jaxintent.MODALITIES "
                             "for the built-in four), or give its index")
        if modality not in modalities:
            raise ValueError(f"{fn}: no modality {modality!r}; known: {list(modalities)}")
        return np.asarray(modalities.index(modality), np.int32)
    if isinstance(modality, jax.Array):   # a tracer too: not read here
        if not jnp.issubdtype(modality.dtype, jnp.integer) or modality.ndim:
            raise ValueError(f"{fn}: modality must be an integer index or a modality name, "
                             f"got a jax array of shape {modality.shape} and dtype "
                             f"{modality.dtype}")
        return jnp.asarray(modality, jnp.int32)
    a = np.asarray(modality)
    if a.dtype.kind not in "iu" or a.ndim:
        raise ValueError(f"{fn}: modality must be an integer index or a modality name, got "
                         f"{modality!r}")
    index = int(a)
    if index < 0 or (modalities is not None and index >= len(modalities)):
        known = "" if modalities is None else f" of modalities {list(modalities)}"
        raise ValueError(f"{fn}: modality index {index} is outside [0, "
                         f"{'M' if modalities is None else len(modalities)}){known}")
    return np.asarray(index, np.int32)


def _check_index(modality, num_modalities: int, fn: str) -> None:
    index = int(np.asarray(modality))
    if not 0 <= index < num_modalities:
        raise ValueError(f"{fn}: event.modality {index} is outside [0, {num_modalities}): "
                         f"the state has M = {num_modalities} modalities")


def check_event_shapes(state, event, fn: str) -> None:
    """Checks the types, shapes and dtypes of one state and one event.

    Python on pytree types and ``.shape``: the jitted ``update`` and ``step`` run it when
    they are traced, so it costs nothing per call.

    Raises:
      TypeError: for an event that is not an ``online.Event`` or a state that is not an
        ``online.State``.
      ValueError: naming the function, the field, the shape expected and the one got.
    """
    from jaxintent.online._state import Event, State

    if not isinstance(state, State):
        raise TypeError(f"{fn}: state must be an online.State (from online.init), got "
                        f"{type(state).__name__}")
    if not isinstance(event, Event):
        raise TypeError(f"{fn}: event must be an online.Event (e.g. online.Event.of(time, "
                        f"modality, log_probs)), got {type(event).__name__}")
    shape = np.shape(state.log_probs)
    if len(shape) != 2:
        raise ValueError(f"{fn}: state.log_probs must be [M, K] (one state; jax.vmap {fn} "
                         f"over a batch of states), got shape {shape}")
    m, k = shape
    if np.shape(state.available) != (m,):
        raise ValueError(f"{fn}: state.available must be [M] = ({m},) as state.log_probs, "
                         f"got shape {np.shape(state.available)}")
    for name in ("time", "modality", "available"):
        if np.shape(getattr(event, name)) != ():
            raise ValueError(f"{fn}: event.{name} must be a scalar (one event; jax.vmap "
                             f"{fn} over a batch of events), got shape "
                             f"{np.shape(getattr(event, name))}")
    if np.shape(event.log_probs) != (k,):
        raise ValueError(f"{fn}: event.log_probs must be [K] = ({k},) as the state's rows, "
                         f"got shape {np.shape(event.log_probs)}")
    _check_dtype(event.time, f"{fn}: event.time", "f", "floating-point seconds")
    _check_dtype(event.modality, f"{fn}: event.modality", "iu", "an integer modality index")
    _check_dtype(event.available, f"{fn}: event.available", "b", "bool")
    _check_dtype(event.log_probs, f"{fn}: event.log_probs", "f",
                 "floating-point log-probabilities")


def check_event(state, event, fn: str) -> None:
    """The per-call checks of ``update`` and ``step``, before their compiled code runs.

    A concrete modality index outside ``[0, M)`` is refused always (a host index, as
    ``Event.of`` makes, is free to read; one on the device is read back, a small
    transfer). In the checking mode (``jaxintent.checks``) also the shapes (otherwise
    checked when the jitted function is traced), a traced index, and NaN, +inf or
    probabilities in an available event, staged into the caller's trace when traced.
    Arguments of the wrong shape are left to ``check_event_shapes``.

    Raises:
      ValueError: "update: event.modality 7 is outside [0, 4): the state has M = 4
        modalities".
    """
    if checks_enabled():
        check_event_shapes(state, event, fn)
    modality, available = getattr(event, "modality", None), getattr(state, "available", None)
    if modality is None or available is None or np.ndim(modality) or np.ndim(available) != 1:
        return
    m = np.shape(available)[0]
    if _concrete(modality):
        _check_index(modality, m, fn)
    else:
        run_check(functools.partial(_check_index, num_modalities=m, fn=fn), modality)
    run_check(functools.partial(check_log_probs, name=f"{fn}: event.log_probs"),
              event.log_probs, event.available)


def validate_events(events: Event, num_modalities: int, *, batched: bool = False) -> None:
    """Checks a stream (``[T]`` fields) or a batch of streams (``[E, T]``) of events.

    Padded events (``available`` False) may share a shape between episodes of different
    event counts; they too need a modality index in range and a time in order, e.g. the
    last real event's time repeated, or +inf.

    Values are checked on concrete events; under an outer ``jit`` only in the checking
    mode (``jaxintent.checks``), when the compiled code runs.

    Raises:
      ValueError: a field of the wrong rank, shape or dtype; a NaN time; times that
        decrease along the stream; a modality index outside ``[0, num_modalities)``; NaN
        or +inf log-probabilities in an available event. The message names the field and
        the first offending position.
    """
    from jaxintent.online._state import Event

    if not isinstance(events, Event):
        raise TypeError(f"events: expected an online.Event, got {type(events).__name__}")
    lead = "[E, T]" if batched else "[T]"
    rank = 2 if batched else 1
    shape = np.shape(events.time)
    if len(shape) != rank:
        raise ValueError(f"events.time: expected shape {lead}, got {shape}")
    for name in ("modality", "available"):
        if np.shape(getattr(events, name)) != shape:
            raise ValueError(f"events.{name}: expected shape {lead} = {shape} as events.time, "
                             f"got {np.shape(getattr(events, name))}")
    lp_shape = np.shape(events.log_probs)
    if lp_shape[:-1] != shape or len(lp_shape) != rank + 1 or lp_shape[-1] < 1:
        want = ", ".join([*map(str, shape), "K"])
        raise ValueError(f"events.log_probs: expected shape {lead[:-1]}, K] = ({want}) as "
                         f"events.time, got {lp_shape}")
    _check_dtype(events.time, "events.time", "f", "floating-point seconds")
    _check_dtype(events.modality, "events.modality", "iu", "integer modality indices")
    _check_dtype(events.available, "events.available", "b", "bool")
    _check_dtype(events.log_probs, "events.log_probs", "f", "floating-point log-probabilities")
    if num_modalities < 1:
        raise ValueError(f"num_modalities: must be ≥ 1, got {num_modalities}")
    if all(_concrete(x) for x in events):
        time, modality, log_probs, available = (np.asarray(x) for x in events)
        _check_values(time, modality, log_probs, available, num_modalities)
    else:
        run_check(functools.partial(_check_values, num_modalities=num_modalities), *events)


def _check_dtype(x, name: str, kinds: str, what: str) -> None:
    dtype = np.dtype(x.dtype if hasattr(x, "dtype") else np.asarray(x).dtype)
    if dtype.kind not in kinds:
        raise ValueError(f"{name}: expected {what}, got dtype {dtype}")


def _check_values(time, modality, log_probs, available, num_modalities: int) -> None:
    if np.isnan(time).any():
        raise ValueError(f"events.time: NaN at {index_text(first_index(np.isnan(time)))}")
    back = np.diff(time, axis=-1) < 0
    if back.any():
        i = first_index(back)
        later = (*i[:-1], i[-1] + 1)
        raise ValueError(f"events.time: not sorted: {time[later]:.6g} s at "
                         f"{index_text(later)} comes after {time[i]:.6g} s at {index_text(i)}; "
                         "sort the events by time (stably, so that events of equal time "
                         "keep their order), e.g. with online.events_from_grid, and pad "
                         "with events whose time repeats the last one")
    out = (modality < 0) | (modality >= num_modalities)
    if out.any():
        i = first_index(out)
        raise ValueError(f"events.modality: {modality[i]} at {index_text(i)} is outside "
                         f"[0, {num_modalities}) (num_modalities = {num_modalities})")
    bad = available[..., None] & (np.isnan(log_probs) | (log_probs == np.inf))
    if bad.any():
        i = first_index(bad)
        raise ValueError(f"events.log_probs: {log_probs[i]} at {index_text(i)} in an "
                         "available event; log-probabilities must be < +inf and not NaN "
                         "(−inf is floored like any tiny probability)")


def validate_fusion(num_modalities: int, num_intentions: int, fusion) -> None:
    """Checks ``replay``'s fusion against M and K, before anything is traced.

    Raises:
      TypeError: for something that is not a ``reliability.Fusion``, or a model that reads
        quality signals (the streaming state has none).
      ValueError: for parameters that do not fit M modalities and K intentions.
    """
    if fusion is None:
        return
    import jax

    from jaxintent.reliability import Fusion

    if not isinstance(fusion, Fusion):
        raise TypeError(f"fusion: expected a jaxintent.reliability.Fusion (e.g. "
                        f"reliability.load(path) or reliability.weighted(w)), got "
                        f"{type(fusion).__name__}")
    if fusion.model.needs_quality:
        raise TypeError(f"fusion: the {fusion.name!r} model weighs each observation by its "
                        "quality signals, which the streaming state does not compute from "
                        "prefixes; use a model that reads none")
    m, k = num_modalities, num_intentions
    leaves, treedef = jax.tree.flatten(fusion)
    signature = tuple((np.shape(x), np.result_type(x).str) for x in leaves)
    try:
        shape = _fused_shape(treedef, signature, m, k)
    except (TypeError, ValueError) as e:
        raise ValueError(f"fusion: the {fusion.name!r} model's parameters do not fit M = {m} "
                         f"modalities and K = {k} intentions ({e})") from None
    if shape != (k,):
        raise ValueError(f"fusion: the {fusion.name!r} model fuses [M, K] = ({m}, {k}) into "
                         f"shape {shape}, not [K] = ({k},)")


@functools.lru_cache(maxsize=64)
def _fused_shape(treedef, signature, m: int, k: int) -> tuple[int, ...]:
    """The shape a fusion of this structure gives one [M, K] state (traced once per
    structure, shapes and M, K: not again for every replay)."""
    import jax
    import jax.numpy as jnp

    fusion = jax.tree.unflatten(treedef, [jax.ShapeDtypeStruct(shape, np.dtype(dtype))
                                          for shape, dtype in signature])
    return jax.eval_shape(lambda f: f.fuse(jnp.zeros((m, k)), jnp.ones(m, bool)),
                          fusion).shape
