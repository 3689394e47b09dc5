"""Fitting: host validation, the stratified folds and the pairs, then one vmapped solve."""

from __future__ import annotations

import functools
import warnings

import jax
import jax.numpy as jnp
import numpy as np

from jaxintent.svm._predict import SVMParams
from jaxintent.svm._solver import fit_hyperplane, fit_platt
from jaxintent.validation import validate_labels


def fit(X, y, *, key: jax.Array, C: float = 1.0, num_classes: int | None = None,
        folds: int = 5, tol: float = 1e-3, max_iter: int = 100) -> SVMParams:
    """Fits the probabilistic one-vs-one linear SVM.

    Standardises the features, splits the data into ``folds`` stratified folds (from
    ``key``), and fits all ``K (K - 1) / 2`` pairs on each fold's complement and on all
    of their data in one jitted call, then the Platt sigmoids on the held-out decision
    values. Warns (``RuntimeWarning``) if a binary problem has not converged.

    >>> import jax, numpy as np
    >>> from jaxintent.svm import predict
    >>> x = np.r_[np.zeros((6, 1)), np.ones((6, 1)), 2 * np.ones((6, 1))]
    >>> x = x + 0.1 * np.random.default_rng(0).normal(size=x.shape)
    >>> params = fit(x, np.repeat([0, 1, 2], 6), key=jax.random.key(0))
    >>> predict(params, np.array([[0.0], [1.0], [2.0]])).tolist()
    [0, 1, 2]

    Args:
      X: [N, F] finite features.
      y: [N] integer labels in ``[0, num_classes)``.
      key: ``jax.random`` key for the cross-validation split.
      C: hinge-loss weight, as libsvm's ``C``.
      num_classes: K; defaults to ``max(y) + 1``. Every class needs ``folds`` samples.
      folds: cross-validation folds for the Platt fit (libsvm: 5).
      tol: final smoothing width of the hinge, in margin units (see :mod:`jaxintent.svm`).
      max_iter: Newton steps per binary problem, over all smoothing levels.

    Returns:
      The fitted ``SVMParams``.

    Raises:
      ValueError: for non-finite features, mismatched shapes, labels outside the
        classes, or a class with fewer samples than folds.
    """
    X, y, k, counts = _validated(X, y, num_classes=num_classes, folds=folds, C=C, tol=tol)
    fold = _stratified_folds(key, y, counts, folds)
    index, sign, valid = _pair_problems(y, counts, k)
    dtype = jnp.result_type(float)
    params, converged = _fit(jnp.asarray(X, dtype), jnp.asarray(index),
                             jnp.asarray(sign, dtype), jnp.asarray(valid),
                             jnp.asarray(fold, jnp.int32), jnp.asarray(C, dtype),
                             folds=folds, tol=float(tol), max_iter=int(max_iter))
    if not converged:
        warnings.warn(f"svm.fit: some pair's hyperplane did not converge to tol={tol} in "
                      f"max_iter={max_iter} Newton steps; raise max_iter (or tol)",
                      RuntimeWarning, stacklevel=2)
    return params


def _validated(X, y, *, num_classes, folds, C, tol):
    """Host validation of ``fit``'s arguments: ``(X, y, k, counts)`` as numpy.

    Raises:
      ValueError: as :func:`fit` documents.
    """
    X = np.asarray(X)
    y = np.asarray(y)
    if X.ndim != 2 or X.shape[0] == 0 or not np.issubdtype(X.dtype, np.number):
        raise ValueError(f"svm.fit: X must be a numeric [N, F] array with N > 0, got shape "
                         f"{X.shape} of dtype {X.dtype}")
    bad = np.flatnonzero(~np.isfinite(X).all(axis=1))
    if bad.size:
        raise ValueError(f"svm.fit: X holds NaN or inf in {bad.size} rows (first: "
                         f"{bad[:5].tolist()}); features must be finite")
    if y.shape != (X.shape[0],) or not np.issubdtype(y.dtype, np.integer):
        raise ValueError(f"svm.fit: y must be [N] = [{X.shape[0]}] integer labels, got shape "
                         f"{y.shape} of dtype {y.dtype}")
    k = int(y.max()) + 1 if num_classes is None else int(num_classes)
    if k < 2:
        raise ValueError(f"svm.fit: needs at least 2 classes, got num_classes={k}")
    y = validate_labels(y, k, name="svm.fit: y")
    counts = np.bincount(y, minlength=k)
    if counts.min() < folds:
        few = {int(c): int(counts[c]) for c in np.flatnonzero(counts < folds)}
        raise ValueError(f"svm.fit: every class needs at least folds={folds} samples for the "
                         f"cross-validated Platt fit; class: count = {few}")
    if not (np.isfinite(C) and C > 0):
        raise ValueError(f"svm.fit: C must be a positive number, got {C}")
    if not 0 < tol < 1:
        raise ValueError(f"svm.fit: tol must lie in (0, 1), got {tol}")
    return X, y, k, counts


def _stratified_folds(key, y, counts, folds):
    """[N] fold of each sample: a random order within each class, dealt round-robin."""
    u = np.asarray(jax.random.uniform(key, (y.shape[0],)))
    order = np.lexsort((u, y))
    rank = np.empty_like(order)
    rank[order] = np.arange(order.size) - np.repeat(np.cumsum(counts) - counts, counts)
    fold = rank % folds
    return fold


def _pair_problems(y, counts, k):
    """Each pair's samples, padded to the largest pair (padding has weight 0).

    Returns ``(index, sign, valid)``, each [P, n]: the samples' rows in ``X``, +1 for the
    pair's first class and -1 for its second, and which entries are samples.
    """
    members = [np.flatnonzero(y == c) for c in range(k)]
    first, second = np.triu_indices(k, 1)
    width = int(max(counts[i] + counts[j] for i, j in zip(first, second, strict=True)))
    index = np.zeros((first.size, width), np.int32)
    sign = np.ones((first.size, width), np.float32)
    valid = np.zeros((first.size, width), bool)
    for p, (i, j) in enumerate(zip(first, second, strict=True)):
        n_i, n = counts[i], counts[i] + counts[j]
        index[p, :n] = np.concatenate([members[i], members[j]])
        sign[p, n_i:n] = -1.0
        valid[p, :n] = True
    return index, sign, valid


@functools.partial(jax.jit, static_argnames=("folds", "tol", "max_iter"))
def _fit(x, index, sign, valid, fold, C, *, folds, tol, max_iter):
    """Jitted core of ``fit``: all pairs x (folds + full data) in one vmapped solve.

    Returns ``(params, converged)``; ``converged`` says every binary problem reached ``tol``.
    """
    mean = jnp.mean(x, axis=0)
    std = jnp.std(x, axis=0)
    scale = jnp.where(std > 0, std, 1.0)
    xs = (x - mean[None]) / scale[None]
    x1 = jnp.concatenate([xs[index], jnp.ones(index.shape + (1,), x.dtype)], axis=-1)
    pair_fold = fold[index]                                                    # [P, n]
    # Problem k < folds trains without fold k; problem `folds` trains on all of the pair.
    held_out = pair_fold[:, None, :] == jnp.arange(folds + 1)[None, :, None]  # [P, folds+1, n]
    weight = (valid[:, None, :] & ~held_out).astype(x.dtype)
    solve = functools.partial(fit_hyperplane, tol=tol, max_iter=max_iter)
    theta, converged = jax.vmap(jax.vmap(solve, in_axes=(None, None, 0, None)),
                                in_axes=(0, 0, 0, None))(x1, sign, weight, C)  # [P, folds+1, F+1]
    cv_theta = jnp.take_along_axis(theta, pair_fold[..., None], axis=1)        # [P, n, F+1]
    cv_decision = jnp.sum(x1 * cv_theta, axis=-1)
    a, b = jax.vmap(fit_platt)(cv_decision, sign, valid)
    params = SVMParams(mean=mean, scale=scale, weights=theta[:, folds, :-1],
                       bias=theta[:, folds, -1], platt_a=a, platt_b=b)
    return params, jnp.all(converged)
