"""Streaming fusion: the fused posterior as time-stamped modality predictions arrive.

A robot should not wait for the end of a reach to form a belief. Each modality's
``predict_prefix`` turns what it has observed so far into a distribution; each such
prediction is an ``Event`` (time, modality, log-probabilities, available; the modality
by index or, with ``Event.of(..., modalities=names)``, by name). The ``State`` keeps
one current belief per modality, and the posterior is the Independent Opinion Pool
(``jaxintent.fuse``) of the beliefs available so far:

    p_t(y) ∝ p(y) Π_{m available by t} p_m(y | x_m[≤ t])^{w_m}.

Three rules, each written where it is applied:

* **Replace, never multiply.** A prefix prediction is computed from the whole prefix, so
  it supersedes that modality's previous one: the same evidence and more, not a new
  independent observation. ``update`` replaces the row; multiplying would count the early
  part of the stream once per event. (Repeated *independent* observations, such as a
  robot asking again, are pooled with ``reliability.Fusion.repeat`` instead.)
* **Unavailable changes nothing but the time.** A modality that has not yet produced a
  usable prediction stays out of the fusion; one that has keeps its latest usable belief.
* **Nothing available is the prior.** Before any modality has spoken the pool is an
  empty product, and the posterior is the prior (uniform by default): the IOP's answer.

``update`` and ``posterior`` are pure and jitted, for one state (``step`` is both in one
call); ``jax.vmap`` them over many. ``replay`` runs a recorded stream through them in one
``lax.scan`` (``replay_batch``: a batch of episodes, padded to one shape with unavailable
events), and
``events_from_grid`` builds the streams from predictions at common cut times
(``replay_grid``: both, and the posterior after each cut). Any fusion model of
:mod:`jaxintent.reliability` that reads no quality signals (a ``reliability.Fusion``,
e.g. from ``reliability.load``) is one argument, ``fusion=``, of ``posterior``, ``step``
and the replays; ``None`` is the IOP. Shapes and concrete modality indices are checked
always; values (a traced index, NaN, probabilities passed as log-probabilities) in the
checking mode, ``jaxintent.checks``.

>>> import jax.numpy as jnp
>>> import jaxintent as ji
>>> state = ji.online.init(num_modalities=2, num_intentions=2)
>>> jnp.exp(ji.online.posterior(state))  # nothing available: the uniform prior
Array([0.5, 0.5], dtype=float32)
>>> speech = ji.online.Event.of(0.4, 0, jnp.log(jnp.array([0.6, 0.4])))
>>> state = ji.online.update(state, speech)
>>> later = ji.online.Event.of(0.9, 0, jnp.log(jnp.array([0.25, 0.75])))  # supersedes it
>>> jnp.exp(ji.online.posterior(ji.online.update(state, later))).round(2)
Array([0.25, 0.75], dtype=float32)
"""

from jaxintent.online._checks import validate_events
from jaxintent.online._replay import (
    Replay,
    events_from_grid,
    replay,
    replay_batch,
    replay_grid,
)
from jaxintent.online._state import Event, State, init, posterior, step, update

__all__ = ["Event", "Replay", "State", "events_from_grid", "init", "posterior", "replay",
           "replay_batch", "replay_grid", "step", "update", "validate_events"]
