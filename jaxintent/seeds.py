"""Named seed streams: every random stream of a run is ``SeedSequence([seed, stream, ...])``.

A run's ``config.seed`` is the root; each consumer draws from its own named stream, so
changing how much one part draws leaves every other part untouched, and no two parts can
share a stream by accident. The numbers are part of the results' provenance: append new
streams, never renumber old ones (the world's datasets use ``SeedSequence(seed).spawn``,
see ``jaxintent.world.PARTS``, which never collides with these two-entry sequences).
"""

from __future__ import annotations

import numpy as np

STREAMS: dict[str, int] = {
    # jaxintent stress: the world episodes of the observation pool, per noise level.
    "stress_pool_episodes": 2,
    # jaxintent stress: the degradation of those pool episodes, per noise level.
    "stress_pool_degradation": 3,
    # jaxintent stress: drawing handover episodes from the pool.
    "stress_draws": 4,
    # jaxintent reproduce: degrading the calibration and test episodes per condition.
    "reproduce_conditions": 7,
}


def stream(seed: int, name: str, *index: int) -> np.random.SeedSequence:
    """The seed sequence of stream ``name`` (with optional sub-indices) under ``seed``."""
    if name not in STREAMS:
        raise ValueError(f"unknown seed stream {name!r}; known: {sorted(STREAMS)}")
    return np.random.SeedSequence([int(seed), STREAMS[name], *map(int, index)])


def rng(seed: int, name: str, *index: int) -> np.random.Generator:
    """A numpy generator on stream ``name`` (see :func:`stream`)."""
    return np.random.default_rng(stream(seed, name, *index))
