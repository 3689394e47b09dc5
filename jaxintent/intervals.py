"""Intervals for reported figures: bootstrap over episodes, Student t across seeds.

A figure from one seed of 90 episodes is an anecdote; every headline number of a run is
reported with a 95 % interval, and a difference between two methods on the same episodes
with a paired interval that says whether it excludes zero.

* :func:`bootstrap` — percentile bootstrap of a statistic of per-episode values (Efron &
  Tibshirani 1993, ch. 13), resampling episodes with replacement.
* :func:`paired_bootstrap` — the same for the mean difference of two per-episode series
  measured on the same episodes (the pairing removes the episodes' common difficulty).
* :func:`across_seeds` — mean and Student-t interval of one figure over independent runs
  (each seed regenerates the world, retrains and retests).
* :func:`binomial` — exact (Clopper-Pearson 1934) interval of a share of independent
  trials, e.g. the share of replicates whose test risk exceeded its target.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np
from scipy import stats

LEVEL = 0.95
RESAMPLES = 2000


class Interval(NamedTuple):
    """An estimate with its interval."""

    estimate: float
    low: float
    high: float
    level: float = LEVEL
    n: int = 0              # episodes (bootstrap) or seeds (across seeds)
    method: str = ""

    @property
    def excludes_zero(self) -> bool:
        return bool(self.low > 0 or self.high < 0)

    def to_json(self) -> dict[str, Any]:
        d = self._asdict()
        d["excludes_zero"] = self.excludes_zero
        return d

    def __str__(self) -> str:
        return f"{self.estimate:.3f} [{self.low:.3f}, {self.high:.3f}]"


def bootstrap(values, statistic: Callable[[np.ndarray], float] = np.mean, *,
              seed: int = 0, resamples: int = RESAMPLES, level: float = LEVEL) -> Interval:
    """Percentile-bootstrap interval of ``statistic`` over episodes.

    Args:
      values: [N] per-episode values (e.g. 1 for a correct decision, or an episode's NLL).
      statistic: reduces a resampled [N] array (the mean by default).
      seed: the resampling stream (intervals are reproducible).
      resamples: bootstrap replicates.
      level: coverage of the interval.

    >>> bootstrap(np.r_[np.ones(80), np.zeros(20)]).estimate
    0.8
    """
    x = _check(values, "values")
    index = np.random.default_rng(seed).integers(len(x), size=(resamples, len(x)))
    replicates = np.apply_along_axis(statistic, 1, x[index]) if statistic is not np.mean \
        else x[index].mean(axis=1)
    tail = (1 - level) / 2
    low, high = np.quantile(replicates, [tail, 1 - tail])
    return Interval(float(statistic(x)), float(low), float(high), level, len(x),
                    f"percentile bootstrap, {resamples} resamples")


def bootstrap_rows(values, *, seed: int = 0, resamples: int = RESAMPLES) -> list[Interval]:
    """``bootstrap(row, seed=seed, resamples=resamples)`` of every row of
    ``values`` [C, N] (their means' percentile intervals), on one draw of resampled
    examples shared by all rows.

    ``bootstrap`` draws the same [resamples, N] indices for every series of N
    values and one seed; called per row it would draw (and gather) them C times. Here
    they are drawn once, in blocks of the same stream, and each replicate's means of all
    rows are one product of the examples' counts in it with ``values``: the same
    intervals to float rounding (a test holds them to ``bootstrap``'s).
    """
    x = np.asarray(values, np.float64)
    rows, n = x.shape
    columns = np.ascontiguousarray(x.T)  # [N, C]: a BLAS product (x.T itself is 60× slower)
    rng = np.random.default_rng(seed)
    replicates = np.empty((resamples, rows))
    block = max(1, 2**22 // n)  # resamples per block: [block, N] counts of ≤ 32 MB
    for start in range(0, resamples, block):
        r = min(block, resamples - start)
        index = rng.integers(n, size=(r, n)) + n * np.arange(r)[:, None]
        counts = np.bincount(index.ravel(), minlength=r * n).reshape(r, n)
        replicates[start:start + r] = counts.astype(np.float64) @ columns / n
    tail = (1 - LEVEL) / 2
    low, high = np.quantile(replicates, [tail, 1 - tail], axis=0)
    return [Interval(float(np.mean(row)), float(lo), float(hi), LEVEL, n,
                     f"percentile bootstrap, {resamples} resamples")
            for row, lo, hi in zip(x, low, high, strict=True)]


def paired_bootstrap(a, b, *, seed: int = 0, resamples: int = RESAMPLES,
                     level: float = LEVEL) -> Interval:
    """Interval of ``mean(a - b)`` for two per-episode series on the same episodes."""
    a, b = _check(a, "a"), _check(b, "b")
    if a.shape != b.shape:
        raise ValueError(f"paired_bootstrap: a {a.shape} and b {b.shape} must be paired")
    interval = bootstrap(a - b, seed=seed, resamples=resamples, level=level)
    return interval._replace(method=f"paired {interval.method}")


def paired_ratio(a, b, *, seed: int = 0, resamples: int = RESAMPLES,
                 level: float = LEVEL) -> Interval:
    """Interval of the relative change ``mean(a) / mean(b) − 1`` on the same episodes
    (e.g. −0.2: a's mean NLL is 20 % below b's), resampling episode pairs."""
    a, b = _check(a, "a"), _check(b, "b")
    if a.shape != b.shape:
        raise ValueError(f"paired_ratio: a {a.shape} and b {b.shape} must be paired")
    index = np.random.default_rng(seed).integers(len(a), size=(resamples, len(a)))
    replicates = a[index].mean(axis=1) / b[index].mean(axis=1) - 1
    tail = (1 - level) / 2
    low, high = np.quantile(replicates, [tail, 1 - tail])
    return Interval(float(a.mean() / b.mean() - 1), float(low), float(high), level, len(a),
                    f"paired percentile bootstrap of the ratio, {resamples} resamples")


def across_seeds(values, *, level: float = LEVEL) -> Interval:
    """Mean and Student-t interval over independent runs (one value per seed).

    With one seed the interval is the point itself (nothing to estimate a spread from).
    """
    x = _check(values, "values")
    mean = float(x.mean())
    if len(x) < 2:
        return Interval(mean, mean, mean, level, len(x), "one seed: no interval")
    half = stats.t.ppf((1 + level) / 2, len(x) - 1) * x.std(ddof=1) / np.sqrt(len(x))
    return Interval(mean, mean - half, mean + half, level, len(x),
                    f"Student t over {len(x)} seeds")


def binomial(successes: int, trials: int, *, level: float = LEVEL) -> Interval:
    """Exact (Clopper-Pearson) interval of a share ``successes / trials``.

    >>> binomial(0, 20).high > 0.13
    True
    """
    k, n = int(successes), int(trials)
    if n < 1 or not 0 <= k <= n:
        raise ValueError(f"binomial: need 0 <= successes <= trials and trials >= 1, got "
                         f"{k} of {n}")
    tail = (1 - level) / 2
    low = 0.0 if k == 0 else float(stats.beta.ppf(tail, k, n - k + 1))
    high = 1.0 if k == n else float(stats.beta.ppf(1 - tail, k + 1, n - k))
    return Interval(k / n, low, high, level, n, "Clopper-Pearson (exact binomial)")


def _check(values, name: str) -> np.ndarray:
    x = np.asarray(values, np.float64)
    if x.ndim != 1 or x.size == 0:
        raise ValueError(f"{name}: expected a non-empty 1-D array, got shape {x.shape}")
    if not np.isfinite(x).all():
        bad = int(np.flatnonzero(~np.isfinite(x))[0])
        raise ValueError(f"{name}: holds NaN or inf at index {bad}")
    return x
