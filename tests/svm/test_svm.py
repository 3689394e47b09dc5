"""jaxintent.svm against libsvm (scikit-learn's SVC), a float64 optimiser and its own algebra."""


import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.optimize
from jax.test_util import check_grads
from sklearn.svm import SVC

from jaxintent import svm
from tests.helpers import assert_close, count_traces

# scikit-learn 1.9 deprecates SVC(probability=True) and its probA_/probB_, the very
# estimator jaxintent.svm re-implements; it stays the right reference until its removal.
sklearn_probability = pytest.mark.filterwarnings(
    "ignore:The `probability` parameter was deprecated:FutureWarning")
sklearn_platt_attributes = pytest.mark.filterwarnings(
    "ignore:Attribute `prob[AB]_` was deprecated:FutureWarning")


def reference_svc(x_train, y_train, **kwargs) -> SVC:
    """libsvm's probabilistic linear SVC on the features standardised as svm.fit does."""
    mean, std = x_train.mean(0), x_train.std(0)
    svc = SVC(kernel="linear", C=1.0, probability=True, random_state=0, **kwargs)
    svc.fit((x_train - mean) / np.where(std > 0, std, 1.0), y_train)
    svc.standardise = lambda x: (x - mean) / np.where(std > 0, std, 1.0)
    return svc


def assert_matches_sklearn(params, x_train, y_train, x_test, y_test):
    """The issue's parity: accuracy within 2 points, mean |dp| <= 0.05, log-loss within 10 %.

    libsvm cuts its 5 Platt folds with its own generator (seeded by ``random_state``)
    and unstratified; ours are stratified and drawn from the fit's key, so the Platt
    sigmoids, and hence the probabilities, differ by that much and no more.
    """
    svc = reference_svc(x_train, y_train)
    theirs = svc.predict_proba(svc.standardise(x_test))
    ours = np.exp(np.asarray(svm.predict_log_proba(params, jnp.asarray(x_test, jnp.float32))))
    rows = np.arange(y_test.size)
    accuracy = (ours.argmax(1) == y_test).mean(), (theirs.argmax(1) == y_test).mean()
    log_loss = -np.log(ours[rows, y_test]).mean(), -np.log(theirs[rows, y_test]).mean()
    assert abs(accuracy[0] - accuracy[1]) <= 0.02, accuracy
    assert np.abs(ours - theirs).mean() <= 0.05
    assert abs(log_loss[0] - log_loss[1]) <= 0.1 * log_loss[1], log_loss
    return {"accuracy": accuracy, "mean_abs_dp": np.abs(ours - theirs).mean(),
            "log_loss": log_loss}


def blobs(rng, per_class, centers, std=1.6):
    """Gaussian blobs around fixed ``centers`` [K, F], ``per_class`` samples each."""
    y = np.repeat(np.arange(centers.shape[0]), per_class)
    return centers[y] + std * rng.normal(size=(y.size, centers.shape[1])), y


@pytest.fixture(scope="module")
def blob_problem():
    rng = np.random.default_rng(0)
    centers = rng.uniform(-2.0, 2.0, (9, 9))      # 9 classes, 9 features: they overlap
    x, y = blobs(rng, 30, centers)                # the paper's size: 30 per class
    x_test, y_test = blobs(rng, 100, centers)
    return x, y, x_test, y_test, svm.fit(x, y, key=jax.random.key(0))


@sklearn_probability
def test_matches_sklearn_on_overlapping_blobs(blob_problem):
    x, y, x_test, y_test, params = blob_problem
    figures = assert_matches_sklearn(params, x, y, x_test, y_test)
    assert 0.3 < figures["accuracy"][0] < 0.95   # overlapping, not trivial


@pytest.mark.parametrize("tol, bound", [(1e-3, 5e-3), (1e-4, 5e-4)])
def test_hyperplane_is_libsvm_optimum(tol, bound):
    """w within ~tol of the exact optimum (libsvm at tol=1e-12) in max norm, as documented."""
    rng = np.random.default_rng(1)
    x = np.concatenate([rng.normal(0.5, 1.0, (150, 9)), rng.normal(-0.5, 1.0, (150, 9))])
    y = np.repeat([1.0, -1.0], 150)
    exact = SVC(kernel="linear", C=1.0, tol=1e-12).fit(x, y)
    theta, converged = jax.jit(svm.fit_hyperplane, static_argnames=("tol",))(
        jnp.asarray(np.c_[x, np.ones(300)], jnp.float32), jnp.asarray(y, jnp.float32),
        jnp.ones(300, jnp.float32), 1.0, tol=tol)
    theta = np.asarray(theta, float)
    assert converged

    def primal(w, b):
        return 0.5 * w @ w + np.maximum(0.0, 1.0 - y * (x @ w + b)).sum()

    assert np.abs(theta[:-1] - exact.coef_[0]).max() <= bound
    assert abs(theta[-1] - exact.intercept_[0]) <= bound
    optimum = primal(exact.coef_[0], exact.intercept_[0])
    assert -1e-9 * optimum <= primal(theta[:-1], theta[-1]) - optimum <= bound * optimum


def test_sample_weight_zero_drops_sample():
    """A weight-0 sample (padding, held-out fold) has no influence, wherever it lies."""
    rng = np.random.default_rng(2)
    x1 = np.c_[rng.normal(size=(40, 3)), np.ones(40)]
    y = np.where(x1[:, 0] + 0.5 * rng.normal(size=40) > 0, 1.0, -1.0)
    weight = np.r_[np.ones(30), np.zeros(10)]
    moved = x1.copy()
    moved[30:, :3] = 10.0 * rng.normal(size=(10, 3))
    solve = jax.jit(jax.vmap(svm.fit_hyperplane, in_axes=(0, None, None, None)))
    (a, b), _ = solve(jnp.asarray(np.stack([x1, moved]), jnp.float32),
                      jnp.asarray(y, jnp.float32), jnp.asarray(weight, jnp.float32), 1.0)
    assert_close(a, b, atol=1e-5, rtol=1e-5)


def test_platt_matches_float64_optimiser():
    """fit_platt (float32) against BFGS on the same regularised-target objective in float64."""
    rng = np.random.default_rng(3)
    y = np.where(rng.uniform(size=400) < 0.4, 1.0, -1.0)
    decision = 1.3 * y + rng.normal(0.0, 1.0, 400)
    n_pos, n_neg = (y > 0).sum(), (y < 0).sum()
    target = np.where(y > 0, (n_pos + 1) / (n_pos + 2), 1 / (n_neg + 2))

    def objective(ab):
        f = decision * ab[0] + ab[1]
        return np.sum(target * f + np.logaddexp(0.0, -f))

    def gradient(ab):
        d1 = target - 1.0 / (1.0 + np.exp(decision * ab[0] + ab[1]))
        return np.array([np.sum(decision * d1), np.sum(d1)])

    ref = scipy.optimize.minimize(objective, np.zeros(2), jac=gradient, method="BFGS",
                                  options={"gtol": 1e-10}).x
    # Seven masked entries, not samples: whatever they hold, they change nothing.
    mask = jnp.asarray(np.r_[np.ones(400, bool), np.zeros(7, bool)])
    platt = jax.jit(svm.fit_platt)
    fits = [np.array(platt(jnp.asarray(np.r_[decision, np.full(7, pad)], jnp.float32),
                           jnp.asarray(np.r_[y, -np.ones(7)], jnp.float32), mask))
            for pad in (0.0, 50.0)]
    assert_close(fits[0], ref, rtol=1e-4, atol=1e-4)
    assert_close(fits[1], fits[0])


def libsvm_multiclass_probability(r, eps=None):
    """libsvm's multiclass_probability (svm.cpp), line by line, in float64."""
    k = r.shape[0]
    p = np.full(k, 1.0 / k)
    q = np.zeros((k, k))
    for t in range(k):
        for j in range(t):
            q[t, t] += r[j, t] ** 2
            q[t, j] = q[j, t]
        for j in range(t + 1, k):
            q[t, t] += r[j, t] ** 2
            q[t, j] = -r[j, t] * r[t, j]
    eps = 0.005 / k if eps is None else eps
    for _ in range(max(100, k)):
        qp = q @ p
        pqp = p @ qp
        if np.abs(qp - pqp).max() < eps:
            break
        for t in range(k):
            diff = (-qp[t] + pqp) / q[t, t]
            p[t] += diff
            pqp = (pqp + diff * (diff * q[t, t] + 2 * qp[t])) / (1 + diff) / (1 + diff)
            qp = (qp + diff * q[t]) / (1 + diff)
            p /= 1 + diff
    return p


@sklearn_probability
@sklearn_platt_attributes
def test_coupling_matches_libsvm(blob_problem):
    """The closed form is the minimiser libsvm's iteration approaches.

    libsvm stops at max |Qp - p'Qp| < 0.005 / K, which leaves its probabilities up to
    ~1e-3 from that minimiser: the closed form matches the iteration run to convergence
    to 1e-6, and scikit-learn's own output (the port reproduces it exactly) to 2e-3.
    """
    x, y, x_test, _, _ = blob_problem
    svc = reference_svc(x, y, decision_function_shape="ovo")
    xs = svc.standardise(x_test[:60])
    pairwise = np.clip(1.0 / (1.0 + np.exp(svc.decision_function(xs) * svc.probA_ + svc.probB_)),
                       1e-7, 1 - 1e-7)
    first, second = np.triu_indices(9, 1)
    r = np.zeros((60, 9, 9))
    r[:, first, second], r[:, second, first] = pairwise, 1.0 - pairwise
    assert_close(jax.jit(jax.vmap(svm.pairwise_matrix, in_axes=(0, None)), static_argnums=1)(
        jnp.asarray(pairwise, jnp.float32), 9), r.astype(np.float32))
    ours = np.asarray(jax.jit(jax.vmap(svm.couple))(jnp.asarray(r, jnp.float32)))
    libsvm_default = np.stack([libsvm_multiclass_probability(m) for m in r])
    converged = np.stack([libsvm_multiclass_probability(m, eps=1e-13) for m in r])
    assert_close(libsvm_default, svc.predict_proba(xs), atol=1e-12, rtol=0)
    assert_close(ours, converged, atol=1e-6, rtol=0)
    assert np.abs(ours - libsvm_default).max() <= 2e-3
    assert_close(ours.sum(-1), np.ones(60), atol=1e-6)


def test_coupling_recovers_consistent_distribution():
    """If r_ij = p_i / (p_i + p_j) exactly, coupling returns p (the objective is 0 there)."""
    p = np.array([0.5, 0.2, 0.15, 0.1, 0.05])
    r = p[:, None] / (p[:, None] + p[None, :])
    assert_close(jax.jit(svm.couple)(jnp.asarray(r, jnp.float32)), p, atol=1e-6)


def test_coupling_is_differentiable():
    r = jnp.asarray(np.random.default_rng(4).uniform(0.1, 0.9, (4, 4)), jnp.float32)
    r = jnp.triu(r, 1) + jnp.tril(1 - r.T, -1)
    check_grads(jax.jit(lambda m: svm.couple(m)[0]), (r,), order=1, modes="rev",
                              atol=2e-2, rtol=2e-2, eps=1e-2)


def test_predictions_are_consistent(blob_problem):
    x, _, x_test, _, params = blob_problem
    log_p = svm.predict_log_proba(params, jnp.asarray(x_test, jnp.float32))
    assert log_p.shape == (x_test.shape[0], 9)
    assert_close(jnp.exp(jax.nn.logsumexp(log_p, axis=-1)), np.ones(x_test.shape[0]), atol=1e-5)
    assert np.array_equal(svm.predict(params, jnp.asarray(x_test, jnp.float32)),
                          np.argmax(log_p, axis=-1))
    assert svm.decision_function(params, jnp.asarray(x_test)).shape == (x_test.shape[0], 36)
    assert params.num_classes == 9


def test_fit_is_deterministic_and_compiles_once(blob_problem):
    x, y, _, _, params = blob_problem
    with count_traces("_fit") as traced:
        again = svm.fit(x, y, key=jax.random.key(0))
        other_c = svm.fit(x + 0.1, y, key=jax.random.key(1), C=0.5)
    assert traced == []                           # new data, key and C: no retrace
    for a, b in zip(params, again, strict=True):
        assert np.array_equal(a, b)
    assert not np.array_equal(params.weights, other_c.weights)


@pytest.mark.parametrize("change, message", [
    (lambda x, y: (np.where(np.arange(x.size).reshape(x.shape) == 7, np.nan, x), y), "NaN"),
    (lambda x, y: (x[26:], y[26:]), "at least folds=5 samples"),
    (lambda x, y: (x, np.where(y == 8, 9, y)), r"y: intention indices must lie in \[0, 9\)"),
    (lambda x, y: (x, y.astype(float)), "integer"),
    (lambda x, y: (x[:, 0], y), r"\[N, F\]"),
])
def test_bad_input_raises(blob_problem, change, message):
    x, y, *_ = blob_problem
    x, y = change(x, y)
    with pytest.raises(ValueError, match=message):
        svm.fit(x, y, key=jax.random.key(0), num_classes=9)


def test_unconverged_fit_warns(blob_problem):
    x, y, *_ = blob_problem
    with pytest.warns(RuntimeWarning, match="did not converge to tol=0.001 in max_iter=3"):
        svm.fit(x, y, key=jax.random.key(0), max_iter=3)
