"""The binary solvers: the smoothed-hinge Newton SVM and libsvm's Platt sigmoid fit."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np


def fit_hyperplane(x1: jax.Array, y: jax.Array, weight: jax.Array, C, *, tol: float = 1e-3,
                   max_iter: int = 100) -> tuple[jax.Array, jax.Array]:
    """Binary linear C-SVM with unregularised intercept, for one problem (vmap for more).

    Minimises ``1/2 |w|^2 + C sum_i weight_i max(0, 1 - y_i (w.x_i + b))`` by Newton's
    method on the smoothed hinge ``tau softplus((1 - z) / tau)``, shrinking ``tau`` by 10
    from 1 to ``tol`` each time the Newton step is shorter than ``tau`` (max norm).
    The step length solves the line search ``phi'(t) = 0`` on ``[0, 1]`` by regula falsi
    (Illinois), which needs only derivatives: objective values lose the precision of the
    late steps in float32.

    Args:
      x1: [n, D] features with a trailing column of ones (the intercept's).
      y: [n] labels +-1.
      weight: [n] sample weights (0 drops a sample: padding, held-out fold).
      C: hinge-loss weight.
      tol: final smoothing width in margin units.
      max_iter: Newton steps over all smoothing levels.

    Returns:
      ``(theta [D], converged [])``: the hyperplane ``(w, b)``, and whether the last
      level converged within ``max_iter`` steps.
    """
    dim = x1.shape[-1]
    regularised = jnp.ones(dim, x1.dtype).at[-1].set(0.0)
    # The intercept has no curvature of its own; a tiny ridge keeps H invertible when no
    # sample lies near the margin (all u far from 0).
    ridge = regularised + 1e-6
    cw = C * weight
    # The Hessian is sum_i curvature_i x_i x_i^T: with the outer products' upper triangles
    # formed once, each step is one [n] @ [n, D(D+1)/2] product, and under a vmap over
    # sample weights (the CV folds) one matrix product shared by all of them.
    # (Slices and a 0/1 matrix, not gathers and scatters, which are slow on CPU.)
    outer = jnp.concatenate([x1[:, i:i + 1] * x1[:, i:] for i in range(dim)], axis=-1)
    upper = np.triu_indices(dim)
    symmetric = np.zeros((upper[0].size, dim, dim), np.float32)  # triangle -> matrix
    symmetric[np.arange(upper[0].size), upper[0], upper[1]] = 1.0
    symmetric[np.arange(upper[0].size), upper[1], upper[0]] = 1.0
    unpack = jnp.asarray(symmetric.reshape(-1, dim * dim), x1.dtype)

    def body(state):
        theta, tau, it, _ = state
        z = y * (x1 @ theta)
        u = (1.0 - z) / tau
        s = jax.nn.sigmoid(u)
        grad = regularised * theta - x1.T @ (cw * s * y)
        curvature = cw * s * jax.nn.sigmoid(-u) / tau
        hess = ((curvature @ outer) @ unpack).reshape(dim, dim) + jnp.diag(ridge)
        delta = -jax.scipy.linalg.cho_solve(jax.scipy.linalg.cho_factor(hess), grad)
        # Should float32 rounding break the factorisation, step along the gradient.
        delta = jnp.where(jnp.all(jnp.isfinite(delta)), delta, -grad)
        margin_change = y * (x1 @ delta)
        c0 = jnp.dot(regularised * theta, delta)
        c1 = jnp.dot(regularised * delta, delta)

        def slope(t):  # phi'(t) for phi(t) = objective(theta + t delta)
            return c0 + t * c1 - jnp.sum(cw * jax.nn.sigmoid(u - t * margin_change / tau)
                                         * margin_change)

        t = _line_search(slope, jnp.dot(grad, delta))
        # The full Newton step, not the damped one: a short damped step along a poor
        # direction is no sign of convergence.
        level_done = jnp.max(jnp.abs(delta)) < tau
        done = level_done & (tau <= tol)
        tau = jnp.where(level_done, jnp.maximum(tau * 0.1, tol), tau)
        return theta + t * delta, tau, it + 1, done

    def cond(state):
        _, _, it, done = state
        return ~done & (it < max_iter)

    init = (jnp.zeros(dim, x1.dtype), jnp.asarray(1.0, x1.dtype), jnp.asarray(0),
            jnp.asarray(False))
    theta, _, _, converged = jax.lax.while_loop(cond, body, init)
    return theta, converged


def _line_search(slope, slope0, *, full_step: float = 0.25, aim: float = 0.1,
                 window: tuple[float, float] = (0.01, 0.9), max_iter: int = 20) -> jax.Array:
    """Step ``t`` in ``(0, 1]`` along a descent direction of a convex ``phi``, from slopes only.

    Takes the Newton step ``t = 1`` unless it overshoots the minimum by more than
    ``phi'(1) > full_step |phi'(0)|``; then finds, by the Illinois variant of regula falsi
    aimed at ``phi'(t) = -aim |phi'(0)|``, a ``t`` with ``phi'(t)`` in
    ``-window[1] |phi'(0)| .. -window[0] |phi'(0)|``. On a convex ``phi``,
    ``phi(t) - phi(0) <= t phi'(t)``, so that window is the Wolfe conditions (sufficient
    decrease ``c1 = window[0]``, curvature ``c2 = window[1]``) without objective values,
    whose float32 rounding hides the decrease of late steps.
    """
    a = -slope0
    s1 = slope(jnp.asarray(1.0, slope0.dtype))

    def body(state):
        lo, g_lo, hi, g_hi, _, it = state
        t = (lo * g_hi - hi * g_lo) / (g_hi - g_lo)
        g = slope(t) + aim * a
        right = g > 0
        # Illinois: halve the value kept at the endpoint that did not move.
        lo, g_lo, hi, g_hi = (jnp.where(right, lo, t), jnp.where(right, g_lo * 0.5, g),
                              jnp.where(right, t, hi), jnp.where(right, g, g_hi * 0.5))
        return lo, g_lo, hi, g_hi, (t, g - aim * a), it + 1

    def cond(state):
        (_, s), it = state[4], state[5]
        searching = (s > -window[0] * a) | (s < -window[1] * a)
        return searching & (it < max_iter)

    one, zero = jnp.ones_like(a), jnp.zeros_like(a)
    accept_full = s1 <= full_step * a
    init = (zero, (aim - 1.0) * a, one, s1 + aim * a,
            (one, jnp.where(accept_full, -aim * a, s1)), 0)
    return jax.lax.while_loop(cond, body, init)[4][0]


def fit_platt(decision: jax.Array, y: jax.Array, mask: jax.Array, *, max_iter: int = 100,
              min_step: float = 1e-10, eps: float = 1e-5):
    """Platt's sigmoid ``P(y = +1 | f) = 1 / (1 + exp(A f + B))`` for one class pair.

    The improved Newton method of Lin, Lin & Weng (2007), as libsvm's ``sigmoid_train``:
    regularised targets ``(N+ + 1) / (N+ + 2)`` and ``1 / (N- + 2)``, start
    ``A = 0, B = log((N- + 1) / (N+ + 1))``, Hessian ridge 1e-12, backtracking with
    sufficient decrease 1e-4, stop when both gradient entries are below ``eps``, the step
    falls below ``min_step`` or after ``max_iter`` steps; and, which libsvm in float64
    never needs, when the predicted decrease is below the objective's float rounding.

    Args:
      decision: [n] cross-validated decision values.
      y: [n] labels, +1 or -1.
      mask: [n] bool, which entries are samples.

    Returns:
      ``(A, B)`` scalars.
    """
    dtype = decision.dtype
    m = mask.astype(dtype)
    positive = y > 0
    n_pos = jnp.sum(m * positive)
    n_neg = jnp.sum(m) - n_pos
    target = jnp.where(positive, (n_pos + 1.0) / (n_pos + 2.0), 1.0 / (n_neg + 2.0))

    def objective(a, b):
        f = decision * a + b
        return jnp.sum(m * (target * f + jax.nn.softplus(-f)))

    def body(state):
        a, b, value, it, _ = state
        f = decision * a + b
        p = jax.nn.sigmoid(-f)
        d2 = m * p * (1.0 - p)
        d1 = m * (target - p)
        h11, h22, h21 = jnp.sum(decision**2 * d2) + 1e-12, jnp.sum(d2) + 1e-12, jnp.sum(
            decision * d2)
        g1, g2 = jnp.sum(decision * d1), jnp.sum(d1)
        det = h11 * h22 - h21**2
        da = -(h22 * g1 - h21 * g2) / det
        db = -(-h21 * g1 + h11 * g2) / det
        gd = g1 * da + g2 * db
        # libsvm's rule, plus: stop once the predicted decrease is below the objective's
        # rounding (in float32 the gradient's own rounding can exceed eps; libsvm's
        # line search would then fail after 34 halvings, to the same point).
        converged = ((jnp.abs(g1) < eps) & (jnp.abs(g2) < eps)) | (
            -gd < 4 * jnp.finfo(dtype).eps * value)

        def ls_cond(ls):
            step, new_value = ls
            return ~converged & (step >= min_step) & ~(new_value < value + 1e-4 * step * gd)

        def ls_body(ls):
            step = ls[0] * 0.5
            return step, objective(a + step * da, b + step * db)

        step, new_value = jax.lax.while_loop(
            ls_cond, ls_body, (jnp.ones((), dtype), objective(a + da, b + db)))
        accepted = ~converged & (step >= min_step)
        return (jnp.where(accepted, a + step * da, a), jnp.where(accepted, b + step * db, b),
                jnp.where(accepted, new_value, value), it + 1, ~accepted)

    def cond(state):
        *_, it, stop = state
        return ~stop & (it < max_iter)

    a0 = jnp.zeros((), dtype)
    b0 = jnp.log((n_neg + 1.0) / (n_pos + 1.0))
    a, b, *_ = jax.lax.while_loop(cond, body, (a0, b0, objective(a0, b0), 0, False))
    return a, b
