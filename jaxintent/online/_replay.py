"""Replaying recorded streams: one ``lax.scan`` of ``update`` and ``posterior`` per episode."""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jaxintent.modality import UNAVAILABLE
from jaxintent.online._checks import validate_events, validate_fusion
from jaxintent.online._state import TIME_DTYPE, Event, _posterior, _update, init
from jaxintent.reliability import Fusion
from jaxintent.validation import call_unchecked, first_index, index_text


class Replay(NamedTuple):
    """The posterior after each event of a stream (leading [E] with ``replay_batch``)."""

    times: jax.Array      # [T] float32, the time of each event, seconds
    log_probs: jax.Array  # [T, K] fused log-probabilities after each event
    available: jax.Array  # [T, M] bool, the modalities fused after each event


def _scan(events: Event, num_modalities: int, fusion) -> Replay:
    state = init(num_modalities, events.log_probs.shape[-1], events.log_probs.dtype)

    def step(state, event):
        state = _update(state, event)
        fused = _posterior(state, fusion)
        return state, Replay(state.time, fused, state.available)

    return jax.lax.scan(step, state, events)[1]


@functools.partial(jax.jit, static_argnames="num_modalities")
def _replay(events, fusion, *, num_modalities):
    return _scan(events, num_modalities, fusion)


@functools.partial(jax.jit, static_argnames="num_modalities")
def _replay_batch(events, fusion, *, num_modalities):
    return jax.vmap(lambda e: _scan(e, num_modalities, fusion))(events)


def _prepared(events, num_modalities, fusion, batched):
    validate_events(events, num_modalities, batched=batched)
    validate_fusion(num_modalities, np.shape(events.log_probs)[-1], fusion)
    events = Event(*(jnp.asarray(x) for x in events))
    return events._replace(time=events.time.astype(TIME_DTYPE))


def replay(events: Event, num_modalities: int, *, fusion: Fusion | None = None) -> Replay:
    """The fused posterior after every event of one recorded stream.

    Starts from ``init(num_modalities, K)`` and runs ``update`` then ``posterior`` for
    each event in one ``lax.scan``, so the result is exactly what a live stream fed the
    same events would have seen. The events are checked on the host first
    (``validate_events``): time-sorted, indices in range, available rows free of NaN.

    Args:
      events: an ``Event`` with a leading [T] axis on every field, sorted by time.
        Events with ``available`` False change nothing but the time, so they may pad
        streams to a common length.
      num_modalities: M (static: one compilation per M, K and T).
      fusion: ``None`` (the Independent Opinion Pool) or a ``reliability.Fusion`` whose
        model reads no quality signals (``reliability.load(path)``,
        ``reliability.weighted(w)``, ...).

    Returns:
      ``Replay(times [T], log_probs [T, K], available [T, M])``.

    Raises:
      ValueError: naming the field and position of the first bad event or argument.

    >>> import jax.numpy as jnp
    >>> lp = jnp.log(jnp.array([[0.75, 0.25], [0.5, 0.5], [0.25, 0.75]]))
    >>> events = Event(jnp.array([0.0, 0.5, 1.0]), jnp.array([0, 1, 0]), lp,
    ...                jnp.array([True, False, True]))
    >>> jnp.exp(replay(events, 2).log_probs).round(2)  # the last replaces the first
    Array([[0.75, 0.25],
           [0.75, 0.25],
           [0.25, 0.75]], dtype=float32)
    """
    events = _prepared(events, num_modalities, fusion, batched=False)
    return call_unchecked(_replay, events, fusion, num_modalities=num_modalities)


def replay_batch(events: Event, num_modalities: int, *, fusion: Fusion | None = None
                 ) -> Replay:
    """``replay`` of E episodes at once: ``events`` fields lead with [E, T].

    One compiled ``vmap`` of the scan; the fusion is shared by all episodes.
    Episodes of different event counts share the shape by padding with unavailable
    events at the end (their time repeating the episode's last, or +inf).

    Returns:
      ``Replay(times [E, T], log_probs [E, T, K], available [E, T, M])``.
    """
    events = _prepared(events, num_modalities, fusion, batched=True)
    return call_unchecked(_replay_batch, events, fusion, num_modalities=num_modalities)


def replay_grid(times, log_probs, available, *, fusion: Fusion | None = None) -> np.ndarray:
    """The streaming posterior at each of F common cuts: ``events_from_grid`` replayed
    with ``replay_batch``, read after each cut's M events.

    Args:
      times: [E, F] cut times, seconds, non-decreasing along F (then each cut's events
        stay together and in grid order under the stable sort by time).
      log_probs: [E, F, M, K]; available: [E, F, M] bool; fusion: as for ``replay``.

    Returns:
      [E, F, K] fused log-probabilities (numpy).

    Raises:
      ValueError: for cut times that fall along F, naming the first episode and cut, and
        for anything ``events_from_grid`` or ``replay_batch`` refuses.
    """
    t = np.asarray(times)
    falls = np.diff(t, axis=-1) < 0
    if falls.any():
        e, f = (int(i) for i in np.argwhere(falls)[0])
        raise ValueError(f"times: cut times must not fall along F; episode {e}: {t[e, f]} "
                         f"at cut {f}, then {t[e, f + 1]}")
    lp = np.asarray(log_probs)
    e, f, m, _ = lp.shape
    replay = replay_batch(events_from_grid(t, lp, available), m, fusion=fusion)
    return np.asarray(replay.log_probs).reshape(e, f, m, -1)[:, :, -1]


def events_from_grid(times, log_probs, available) -> Event:
    """Events from per-modality predictions made at F common cut times (host side).

    Each cut ``f`` of each episode gives one event per modality, ``(times[f], m,
    log_probs[f, m], available[f, m])``; they are stably sorted by time, so at one time
    the modalities arrive in registry order, and cut order breaks no ties it need not.
    Unavailable predictions become events with ``available`` False and ``UNAVAILABLE``
    rows, so that every episode has the same F·M events and ``replay_batch`` takes them
    all in one shape. Feed it the output of each modality's ``predict_prefix`` stacked on
    the modality axis, with the cuts' times on the episode's clock
    (:class:`jaxintent.pipeline.Stream`'s ``times``).

    Args:
      times: [E, F] or [F] (shared by all episodes) cut times, seconds.
      log_probs: [E, F, M, K] (or [F, M, K] for one episode) log-probabilities.
      available: [E, F, M] (or [F, M]) bool.

    Returns:
      An ``Event`` of numpy arrays with fields [E, F·M] (or [F·M]): float32 time, int32
      modality, float32 log_probs [..., F·M, K], bool available.

    Raises:
      ValueError: naming the argument whose shape or dtype is wrong, or the position of a
        NaN time or a NaN/+inf log-probability that is available.
    """
    lp, ok, t = np.asarray(log_probs), np.asarray(available), np.asarray(times)
    if lp.ndim not in (3, 4) or lp.dtype.kind != "f":
        raise ValueError(f"log_probs: expected floating-point [E, F, M, K] or [F, M, K], got "
                         f"shape {lp.shape} of dtype {lp.dtype}")
    lead, (m, k) = lp.shape[:-2], lp.shape[-2:]
    names = "[E, F, M]" if len(lead) == 2 else "[F, M]"
    if ok.shape != lp.shape[:-1] or ok.dtype != bool:
        raise ValueError(f"available: expected bool {names} = {lp.shape[:-1]} as log_probs, "
                         f"got shape {ok.shape} of dtype {ok.dtype}")
    if t.shape not in (lead, lead[-1:]) or t.dtype.kind not in "iuf":
        shapes = f"[E, F] = {lead} or " if len(lead) == 2 else ""
        raise ValueError(f"times: expected real cut times {shapes}[F] = ({lead[-1]},), got "
                         f"shape {t.shape} of dtype {t.dtype}")
    if np.isnan(t).any():
        raise ValueError(f"times: NaN at {index_text(first_index(np.isnan(t)))}")
    bad = ok[..., None] & (np.isnan(lp) | (lp == np.inf))
    if bad.any():
        i = first_index(bad)
        raise ValueError(f"log_probs: {lp[i]} at {index_text(i)} is available; "
                         "log-probabilities must be < +inf and not NaN")
    time = np.repeat(np.broadcast_to(t.astype(np.float32), lead), m, axis=-1)
    modality = np.broadcast_to(np.tile(np.arange(m, dtype=np.int32), lead[-1]), time.shape)
    rows = np.where(ok[..., None], lp, UNAVAILABLE).astype(np.float32)
    rows, ok = rows.reshape(*lead[:-1], lead[-1] * m, k), ok.reshape(*lead[:-1], lead[-1] * m)
    order = np.argsort(time, axis=-1, kind="stable")
    return Event(np.take_along_axis(time, order, -1), np.take_along_axis(modality, order, -1),
                 np.take_along_axis(rows, order[..., None], -2),
                 np.take_along_axis(ok, order, -1))
