"""Checks at the boundary: user-supplied distributions, labels and weights.

These run on the host, outside ``jit``. Each raises ``ValueError`` naming what was
checked (``name``), the problem and the expected form. A bad value is reported with its
own position, as a numpy index: ``(n, k)`` for an entry of a 2-D array, a plain ``k`` in
1-D (``index_text``). Callers that know names for the axes (``jaxintent fuse`` names rows
by modality and columns by intention) format the position of ``first_problem`` themselves.

The jitted API (``jaxintent.fuse``, ``fuse_subsets``, ``online``) checks shapes always,
which costs nothing once traced, and values only in the checking mode (``checks``), where
``run_check`` runs such a host check on concrete inputs or stages it into a trace.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from decimal import Decimal
from typing import NamedTuple

import numpy as np

# Rows must sum to 1 within this absolute tolerance: loose enough for probabilities
# written to three decimals by hand or by another tool, tight enough to catch unnormalised
# scores passed by mistake.
SUM_TOLERANCE = 1e-3


class Problem(NamedTuple):
    """The first thing wrong with a stack of distributions.

    ``position`` is an entry of the array (every axis) or, when ``row`` is set, a row (every
    axis but the last) whose sum is off; ``text`` words the problem given its position.
    """

    position: tuple[int, ...]
    row: bool
    what: str                # e.g. "log-probabilities must be ≤ 0"
    found: str | None        # the offending value or row sum, as printed

    def text(self, at: str) -> str:
        """The problem at ``at``, a position in words (``"(0, 2)"``, ``"row 'speech'"``)."""
        if self.row:
            return f"{self.what}; {at} sums to {self.found}"
        return f"{self.what}; {self.found} at {at}" if self.found else f"{self.what} at {at}"


def validate_distribution(x, *, log: bool = False, num_classes: int | None = None,
                          atol: float = SUM_TOLERANCE, name: str = "distribution",
                          ) -> np.ndarray:
    """Checks that ``x`` holds categorical distributions over its last axis.

    >>> validate_distribution([[0.2, 0.5, 0.3]], log=True)
    Traceback (most recent call last):
    ValueError: distribution: log-probabilities must be ≤ 0; 0.2 at (0, 0)

    Args:
      x: [..., K] probabilities (``log=False``) or log-probabilities (``log=True``).
      log: whether ``x`` holds log-probabilities (entries ≤ 0, −inf allowed).
      num_classes: expected K, if known.
      atol: tolerance on ``|Σ_k p_k − 1|`` per row.
      name: what ``x`` is, for the error message (e.g. a file and field).

    Returns:
      ``x`` as a float64 numpy array.

    Raises:
      ValueError: wrong rank, K mismatch, NaN, +inf, negative or > 1 probabilities (log-
        probabilities > 0), or a row not summing to 1 within ``atol``; the message gives the
        first offending value and its index.
    """
    try:
        a = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise ValueError(f"{name}: expected numbers, got {type(x).__name__} ({e})") from None
    if a.ndim < 1 or a.shape[-1] < 1:
        raise ValueError(f"{name}: expected an array [..., K] with K ≥ 1, got shape {a.shape}")
    if num_classes is not None and a.shape[-1] != num_classes:
        raise ValueError(f"{name}: expected K = {num_classes} intentions on the last axis, "
                         f"got {a.shape[-1]} (shape {a.shape})")
    problem = first_problem(a, log=log, atol=atol)
    if problem is not None:
        if problem.row:
            at = "it" if a.ndim == 1 else f"row {index_text(problem.position)}"
        else:
            at = index_text(problem.position)
        raise ValueError(f"{name}: {problem.text(at)}")
    return a


def first_problem(a: np.ndarray, *, log: bool = False, atol: float = SUM_TOLERANCE
                  ) -> Problem | None:
    """The first problem of the float array ``a`` [..., K] as distributions, or ``None``.

    Checks run in the order NaN, infinities, the range of each entry, the row sums; within
    a check the first offending entry in C order is reported, with its own value.
    """
    def entry(bad: np.ndarray, what: str, show=None) -> Problem | None:
        if not bad.any():
            return None
        index = first_index(bad)
        return Problem(index, False, what, None if show is None else _shown(a[index], 4, show))

    tol = Decimal(repr(atol))
    checks: tuple[tuple[np.ndarray, str, Callable[[Decimal], bool] | None], ...]
    if log:
        checks = ((np.isnan(a), "contains NaN", None),
                  (a == np.inf, "log-probabilities contain +inf", None),
                  (a > atol, "log-probabilities must be ≤ 0", lambda d: d > tol))
    else:
        checks = ((np.isnan(a), "contains NaN", None),
                  (np.isinf(a), "probabilities contain inf", None),
                  (a < 0, "probabilities must be ≥ 0", lambda d: d < 0),
                  (a > 1 + atol, "probabilities must be ≤ 1", lambda d: d > 1 + tol))
    for bad, what, show in checks:
        problem = entry(bad, what, show)
        if problem is not None:
            return problem
    sums = (np.exp(a) if log else a).sum(axis=-1)
    off = np.abs(sums - 1) > atol
    if off.any():
        index = first_index(off)
        return Problem(index, True, f"probabilities must sum to 1 (±{atol})",
                       _shown(sums[index], 6, lambda d: abs(d - 1) > tol))
    return None


def _shown(x, digits: int, outside) -> str:
    """``x`` with the fewest significant digits, from ``digits`` on, whose decimal value
    is itself outside the bound (``outside`` of a ``Decimal``): a row summing to 0.99899
    must not print as 0.999 beside a tolerance of ±0.001. ``repr`` where none is."""
    for precision in range(digits, 18):
        text = f"{x:.{precision}g}"
        if outside(Decimal(text)):
            return text
    return repr(float(x))


def validate_labels(labels, num_classes: int, *, name: str = "labels",
                    shape: tuple[int, ...] | None = None) -> np.ndarray:
    """Checks integer labels in [0, num_classes); returns them as an int32 array.

    Args:
      labels: [N] intention indices (or of ``shape``, if given).
      num_classes: K.
      name: what is checked, for the message.
      shape: the labels' expected shape; ``None``: any 1-D array.
    """
    a = np.asarray(labels)
    if shape is None and a.ndim != 1:
        raise ValueError(f"{name}: expected [N] intention indices, got shape {a.shape}")
    if shape is not None and a.shape != tuple(shape):
        raise ValueError(f"{name}: expected shape {list(shape)} (the leading axes of the "
                         f"outputs), got {list(a.shape)}")
    if a.dtype.kind not in "iu":
        raise ValueError(f"{name}: expected integer intention indices, got dtype {a.dtype}")
    bad = (a < 0) | (a >= num_classes)
    if bad.any():
        i = first_index(bad)
        raise ValueError(f"{name}: intention indices must lie in [0, {num_classes}); "
                         f"{a[i]} at {index_text(i)}")
    return a.astype(np.int32)


def validate_weights(weights, num_modalities: int, *, name: str = "weights") -> np.ndarray:
    """Checks fusion weights: finite, non-negative, last axis of length M."""
    a = np.asarray(weights, dtype=np.float64)
    if a.ndim < 1 or a.shape[-1] != num_modalities:
        raise ValueError(f"{name}: expected shape [..., {num_modalities}] (one weight per "
                         f"modality), got {a.shape}")
    bad = ~np.isfinite(a) | (a < 0)
    if bad.any():
        i = first_index(bad)
        raise ValueError(f"{name}: weights must be finite and ≥ 0; {a[i]:.4g} at "
                         f"{index_text(i)}")
    return a


def first_index(mask: np.ndarray) -> tuple[int, ...]:
    """The index of the first True entry of ``mask`` (C order)."""
    return tuple(int(i) for i in np.unravel_index(int(np.argmax(mask)), mask.shape))


def index_text(index: tuple[int, ...]) -> str:
    """A numpy index as error messages print it: ``(3, 1, 0)``, or ``3`` in one dimension."""
    return str(index[0]) if len(index) == 1 else f"({', '.join(map(str, index))})"


# --- the checking mode -----------------------------------------------------------------

_checking = False             # the switch, process-wide
_suppressed = threading.local()   # .on: this thread is inside call_unchecked


class _Restore:
    """Puts the checking mode back as it was on leaving a ``with checks(...)`` block."""

    def __init__(self, previous: bool):
        self._previous = previous

    def __enter__(self) -> _Restore:
        return self

    def __exit__(self, *exc_info) -> None:
        global _checking
        _checking = self._previous


def checks(enabled: bool = True) -> _Restore:
    """Turns the checking mode on (or off, ``checks(False)``): value checks of API inputs.

    Shapes, ranks and sizes (M of a mask against M of the log-probabilities, K of a prior)
    are always checked: the check is Python on ``.shape``, run once when a function is
    traced. What needs the data is checked only in this mode, because inside ``jit`` it
    needs the data on the host: ``fuse`` and ``fuse_subsets`` refuse NaN or +inf in an
    available row, rows that look like probabilities rather than log-probabilities
    (entries in [0, 1] summing to 1, whose exponentials do not) and weights that are NaN,
    infinite or negative; ``online.update`` and ``online.step`` refuse a traced modality
    index outside ``[0, M)`` (a concrete one is refused always) and NaN or +inf in an
    available event; ``online.replay`` checks its events under an outer ``jit`` too.

    Works as a switch (``jaxintent.checks(True)``, for the rest of the process) and as a
    context manager (``with jaxintent.checks():``, restored on leaving the block).

    On concrete arrays the check runs at once and raises ``ValueError``. On traced ones
    (inside ``jit``, ``vmap``, ``scan`` or ``grad``) it is staged as a
    ``jax.debug.callback`` that runs the same host check on the values when the compiled
    code runs; its ``ValueError`` reaches the caller as a ``jax.errors.JaxRuntimeError``
    whose message ends with the same text. A host callback rather than
    ``jax.experimental.checkify``: a checkify error is a value that every enclosing
    ``jit`` must return and throw, so a check inside a function jitted by someone else
    (``reliability``'s models, a user's training step) would fail to trace unless each
    caller functionalises it; a callback raises wherever it is staged. Its price is a
    device-to-host copy of the checked arrays and a numpy pass per call (under ``vmap``,
    per element), which is why the mode is off by default: off, nothing is staged and
    compiled code is unchanged.

    The mode is read when a function is traced: a function of yours jitted with the mode
    off keeps no checks when it is turned on (and one jitted with it on keeps them) until
    it is traced again, e.g. after ``jax.clear_caches()``. The library's own jitted entry
    points stage their checks outside their compiled code, so they follow the switch call
    by call.

    >>> import jax.numpy as jnp
    >>> import jaxintent as ji
    >>> p = jnp.array([[0.6, 0.4], [0.5, 0.5]])  # probabilities, where fuse wants logs
    >>> with ji.checks():  # doctest: +ELLIPSIS
    ...     ji.fuse(p)
    Traceback (most recent call last):
    ValueError: fuse: log_probs look like probabilities, not log-probabilities: row 0 ...
    >>> with ji.checks():
    ...     fused = ji.fuse(jnp.log(p))

    Args:
      enabled: whether value checks run.

    Returns:
      A context manager that restores the previous mode on exit.
    """
    global _checking
    previous, _checking = _checking, bool(enabled)
    return _Restore(previous)


def checks_enabled() -> bool:
    """Whether the checking mode (``checks``) is on (and not suppressed in this thread by
    ``call_unchecked``)."""
    return _checking and not getattr(_suppressed, "on", False)


def run_check(check: Callable[..., None], *args) -> None:
    """Runs ``check(*args)``, a host check that raises ``ValueError``, in the checking mode.

    ``args`` is a pytree of arrays (``None`` allowed). Concrete: ``check`` runs now on
    numpy copies. Traced: it is staged with ``jax.debug.callback`` and runs on the values
    when the computation does. With the mode off it does nothing and stages nothing.
    """
    if not checks_enabled():
        return
    import jax

    if any(isinstance(x, jax.core.Tracer) for x in jax.tree.leaves(args)):
        jax.debug.callback(lambda *a: check(*jax.tree.map(np.asarray, a)), *args)
    else:
        check(*jax.tree.map(np.asarray, args))


def call_unchecked(f: Callable, *args, **kwargs):
    """``f(*args, **kwargs)`` with the checking mode off in this thread while it runs.

    For a jitted entry point whose inputs its wrapper has just checked (or staged a
    check of): functions traced inside it then stage no second check into its compiled
    code, which would outlive the mode. Other threads keep the mode.
    """
    if not checks_enabled():
        return f(*args, **kwargs)
    _suppressed.on = True
    try:
        return f(*args, **kwargs)
    finally:
        _suppressed.on = False


def check_log_probs(log_probs, available=None, *, name: str = "log_probs") -> None:
    """Checks the available rows of ``log_probs`` [..., K] as (unnormalised) log-probabilities.

    Refuses NaN and +inf (−inf is a probability of 0, which fusion floors) and rows that
    look like probabilities: entries in [0, 1] summing to 1 within ``SUM_TOLERANCE``
    whose exponentials do not. A normalised row of log-probabilities is ≤ 0, so it lies in
    [0, 1] only if it is all zeros, which sums to 0 (or, for K = 1, is also normalised as
    log-probabilities); fusion accepts unnormalised rows, which would have to sum to 1 by
    chance.

    Args:
      log_probs: [..., K] float array.
      available: [...] bool, broadcasting against the rows (``None``: every row); an
        unavailable row may hold anything.
      name: what is checked, e.g. ``"fuse: log_probs"``.

    Raises:
      ValueError: naming the first offending entry or row as a numpy index.
    """
    a = np.asarray(log_probs, dtype=np.float64)
    rows = (np.ones(a.shape[:-1], bool) if available is None
            else np.broadcast_to(np.asarray(available, bool), a.shape[:-1]))
    for bad, what in ((np.isnan(a), "NaN"), (a == np.inf, "+inf")):
        bad = bad & rows[..., None]
        if bad.any():
            raise ValueError(f"{name}: {what} at {index_text(first_index(bad))}"
                             + ("" if available is None else
                                " in an available row (a masked one may hold anything)"))
    with np.errstate(over="ignore"):
        in_unit = ((a >= 0) & (a <= 1)).all(-1)
        sums = a.sum(-1)
        exp_sums = np.exp(a).sum(-1)
    looks = rows & in_unit & (np.abs(sums - 1) <= SUM_TOLERANCE) & (
        np.abs(exp_sums - 1) > SUM_TOLERANCE)
    if looks.any():
        i = first_index(looks) if looks.ndim else ()
        row = f"row {index_text(i)}" if i else "the row"
        raise ValueError(f"{name} look like probabilities, not log-probabilities: {row} "
                         f"has entries in [0, 1] summing to {sums[i]:.4g} "
                         f"(their exponentials sum to {exp_sums[i]:.4g}); pass "
                         "jnp.log(probabilities)")
