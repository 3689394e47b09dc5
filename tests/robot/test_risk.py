"""Learn-then-Test gate thresholds: a brute-force reference, the guarantee, edge cases."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy import special, stats

from jaxintent import metrics
from jaxintent.robot import risk as risk_lib
from jaxintent.robot.gate import decide
from jaxintent.robot.risk import risk_at, risk_controlling_threshold
from tests.helpers import assert_close

P_VALUES = risk_lib.P_VALUES


def _episodes(rng, n, observations, decimals=None):
    """Synthetic episodes: confidence ~ Beta(4, 1), wrong with probability 1 − c²."""
    confidence = rng.beta(4.0, 1.0, size=(n, observations))
    if decimals is not None:            # ties, as float32 confidences saturating near 1
        confidence = np.round(confidence, decimals)
    return confidence, rng.random(confidence.shape) > confidence**2


# ---- a plain-Python reference ----------------------------------------------------------

def _reference_p_value(losses, n, alpha, method):
    """The p-value of H0: R > α from the formulas, term by term."""
    if alpha >= 1:
        return 0.0
    cdf = lambda k: sum(math.comb(n, j) * alpha**j * (1 - alpha) ** (n - j)
                        for j in range(int(k) + 1))
    if method == "binomial":
        return cdf(losses)
    a = min(losses / n, alpha)
    h = (a * math.log(a / alpha) if a > 0 else 0.0) + (1 - a) * math.log((1 - a) / (1 - alpha))
    return min(math.exp(-n * h), math.e * cdf(math.ceil(losses)), 1.0)


def _reference_walk(confidence, wrong, alpha, delta, method, grid=None):
    """Fixed-sequence Learn-then-Test, one candidate and one episode at a time.

    Returns the deployed threshold and whether a looser candidate than the first
    non-rejection would have been rejected (where stopping there matters).
    """
    n, observations = confidence.shape
    if grid is None:
        grid = sorted({float(c) for c in confidence.ravel()}, reverse=True)
    deployed, stopped = math.inf, False
    for lam in sorted(grid, reverse=True):
        losses = 0
        for i in range(n):
            for a in range(observations):
                if confidence[i, a] >= lam:
                    losses += bool(wrong[i, a])
                    break
        rejected = _reference_p_value(losses, n, alpha, method) <= delta
        if stopped and rejected:
            return deployed, True
        stopped = stopped or not rejected
        if not stopped:
            deployed = lam
    return deployed, False


def _reference_threshold(*args, **kwargs):
    return _reference_walk(*args, **kwargs)[0]


@pytest.mark.parametrize("method", P_VALUES)
def test_the_threshold_matches_a_plain_loop_implementation(method):
    rng = np.random.default_rng(0)
    inside, skipped = 0, 0
    for trial in range(16):
        n, observations = int(rng.integers(40, 90)), int(rng.integers(1, 4))
        confidence, wrong = _episodes(rng, n, observations, decimals=[None, 2][trial % 2])
        if trial % 4 == 3:              # overconfident at the top: the risk is not monotone
            wrong |= (confidence > 0.97) & (rng.random(confidence.shape) < 0.5)
        alpha, delta = [0.1, 0.2, 0.3][trial % 3], [0.05, 0.1, 0.2][trial % 3]
        rc = risk_controlling_threshold(confidence, wrong, alpha, delta, p_value=method)
        expected, stopped_early = _reference_walk(confidence, wrong, alpha, delta, method)
        assert rc.threshold == expected, trial
        assert rc.candidates == len(np.unique(confidence)) and rc.num_calibration == n
        skipped += stopped_early
        if math.isfinite(expected):
            risk, coverage = risk_at(confidence, wrong, expected)
            assert (rc.calibration_risk, rc.calibration_coverage) == (risk, coverage)
            assert_close(rc.p_value, _reference_p_value(round(risk * n), n, alpha, method),
                         rtol=1e-9)
            assert rc.p_value <= delta
            inside += expected > confidence.min()
    assert inside >= 4          # the walk stopped inside the grid, not only at its ends
    assert skipped >= 2         # and some looser candidate would have been rejected


@pytest.mark.parametrize("method", P_VALUES)
def test_a_fixed_grid_matches_the_plain_loop(method):
    confidence, wrong = _episodes(np.random.default_rng(1), 80, 3)
    grid = np.linspace(0.3, 1.0, 29)
    rc = risk_controlling_threshold(confidence, wrong, 0.15, 0.1, candidates=grid[::-1][::2],
                                    p_value=method)
    assert rc.candidates == 15
    assert rc.threshold == _reference_threshold(confidence, wrong, 0.15, 0.1, method,
                                                grid[::-1][::2])
    thinned = risk_controlling_threshold(confidence, wrong, 0.15, 0.1, candidates=10,
                                         p_value=method)
    values = np.unique(confidence)[::-1]
    kept = values[np.rint(np.linspace(0, len(values) - 1, 10)).astype(int)]
    assert thinned.candidates == 10
    assert thinned.threshold == _reference_threshold(confidence, wrong, 0.15, 0.1, method,
                                                     kept)


@pytest.mark.parametrize("method", P_VALUES)
def test_p_values_against_their_formulas(method):
    n, alpha = 200, 0.07
    losses = np.arange(0, 41, 5)
    p = {"binomial": risk_lib.binomial_p_value,
         "hoeffding_bentkus": risk_lib.hoeffding_bentkus_p_value}[method](losses / n, n, alpha)
    assert_close(p, [_reference_p_value(k, n, alpha, method) for k in losses], rtol=1e-9)
    assert np.all(np.diff(p) >= 0) and p[0] < 1e-5 and p[-1] > 0.999


def test_the_exact_binomial_p_value_is_never_larger():
    risk = np.arange(0, 301) / 300
    assert np.all(risk_lib.binomial_p_value(risk, 300, 0.1)
                  <= risk_lib.hoeffding_bentkus_p_value(risk, 300, 0.1) + 1e-15)


def test_risk_at_follows_the_jitted_gate():
    rng = np.random.default_rng(2)
    n, observations, k = 500, 3, 4
    logits = rng.normal(size=(n, observations, k)) * rng.choice([0.5, 2.0, 6.0], (n, 1, 1))
    fused = jax.nn.log_softmax(jnp.asarray(logits, jnp.float32))
    labels = rng.integers(0, k, n)
    confidence = np.asarray(metrics.confidence(fused, "max_probability"))     # float32
    wrong = np.asarray(jnp.argmax(fused, -1)) != labels[:, None]
    rc = risk_controlling_threshold(confidence, wrong, 0.2, 0.1, p_value="binomial")
    assert rc.passed and rc.threshold in set(confidence.ravel().tolist())
    for threshold in (rc.threshold, 0.5, float(np.median(confidence))):
        d = jax.vmap(decide, in_axes=(0, None, None))(fused, "max_probability", threshold)
        act = np.asarray(d.act)
        expected = (np.mean(act & (np.asarray(d.intention) != labels)), np.mean(act))
        assert risk_at(confidence, wrong, threshold) == pytest.approx(expected, abs=1e-12)
    assert risk_at(confidence, wrong, rc.threshold) == (rc.calibration_risk,
                                                        rc.calibration_coverage)


# ---- the guarantee ---------------------------------------------------------------------

def _true_risk(threshold, observations, a=4.0, b=1.0):
    """R(λ) and coverage in the synthetic world, analytically.

    With F the Beta(a, b) CDF, one observation acts wrongly at λ with probability
    r(λ) = ∫_λ^1 (1 − c²) f(c) dc = S_{a,b}(λ) − B(a + 2, b)/B(a, b) · S_{a+2,b}(λ); with
    k i.i.d. observations the first passing one is the j-th with probability F(λ)^j, so
    R(λ) = r(λ) Σ_{j<k} F(λ)^j and the coverage is 1 − F(λ)^k. λ = inf never acts.
    """
    threshold = np.asarray(threshold, float)
    finite = np.isfinite(threshold)
    lam = np.where(finite, threshold, 1.0)
    f = stats.beta.cdf(lam, a, b)
    single = (stats.beta.sf(lam, a, b)
              - special.beta(a + 2, b) / special.beta(a, b) * stats.beta.sf(lam, a + 2, b))
    risk = single * sum(f**j for j in range(observations))
    return np.where(finite, risk, 0.0), np.where(finite, 1 - f**observations, 0.0)


@pytest.mark.parametrize("observations", [1, 3])
def test_the_analytic_world_matches_a_large_sample(observations):
    confidence, wrong = _episodes(np.random.default_rng(3), 400_000, observations)
    for threshold in (0.5, 0.85, 0.95):
        expected = tuple(map(float, _true_risk(threshold, observations)))
        assert risk_at(confidence, wrong, threshold) == pytest.approx(expected, abs=3e-3)


@pytest.mark.parametrize("observations", [1, 3])
def test_the_true_risk_exceeds_alpha_in_at_most_a_delta_of_calibration_draws(observations):
    draws, n, alpha, delta = 400, 500, 0.05, 0.1
    confidence, wrong = _episodes(np.random.default_rng(4), draws * n, observations)
    confidence = confidence.reshape(draws, n, observations)
    wrong = wrong.reshape(draws, n, observations)
    lam = np.linspace(0.0, 1.0, 100_001)
    oracle = _true_risk(lam[_true_risk(lam, observations)[0] <= alpha].min(), observations)[1]
    thresholds = {}
    for method in P_VALUES:
        thresholds[method] = np.array([
            risk_controlling_threshold(confidence[d], wrong[d], alpha, delta,
                                       p_value=method).threshold for d in range(draws)])
        risk, coverage = _true_risk(thresholds[method], observations)
        exceeded, median_coverage = np.mean(risk > alpha), np.median(coverage)
        print(f"{observations} obs, {method}: P(R > α) = {exceeded:.4f}, median coverage "
              f"{median_coverage:.3f} (oracle {oracle:.3f})")
        # δ plus 3.5 binomial standard deviations of a 400-draw frequency.
        assert exceeded <= delta + 3.5 * math.sqrt(delta * (1 - delta) / draws)
        assert median_coverage > 0.75 * oracle      # not trivially conservative
    assert np.all(thresholds["binomial"] <= thresholds["hoeffding_bentkus"])
    # The same world defeats the plug-in rule (the loosest λ with R̂ ≤ α): the check bites.
    grid = np.linspace(0.5, 1.0, 501)
    plug_in = []
    for d in range(100):
        passed = confidence[d, :, :, None] >= grid
        first = np.take_along_axis(wrong[d, :, :, None], passed.argmax(1)[:, None], 1)[:, 0]
        empirical = np.mean(passed.any(1) & first, axis=0)
        plug_in.append(grid[empirical <= alpha].min())
    assert np.mean(_true_risk(np.array(plug_in), observations)[0] > alpha) > 0.3


# ---- edge cases and inputs -------------------------------------------------------------

@pytest.mark.parametrize("method", P_VALUES)
def test_too_few_episodes_never_act(method):
    confidence, wrong = _episodes(np.random.default_rng(5), 20, 3)
    wrong[:] = False                    # no loss at all, yet (1 − α)^n = 0.36 > δ
    rc = risk_controlling_threshold(confidence, wrong, 0.05, 0.1, p_value=method)
    assert not rc.passed and rc.threshold == math.inf
    assert (rc.calibration_risk, rc.calibration_coverage, rc.p_value) == (0.0, 0.0, 1.0)
    assert rc.candidates == 60 and rc.method == method
    assert risk_at(confidence, wrong, rc.threshold) == (0.0, 0.0)


@pytest.mark.parametrize("method", P_VALUES)
def test_alpha_one_deploys_the_loosest_candidate(method):
    confidence, wrong = _episodes(np.random.default_rng(6), 30, 2)
    wrong[:] = True
    rc = risk_controlling_threshold(confidence, wrong, 1.0, p_value=method)
    assert rc.threshold == confidence.min() and rc.calibration_coverage == 1.0
    assert rc.calibration_risk == 1.0 and rc.p_value == 0.0


def test_one_observation_may_be_given_flat():
    confidence, wrong = _episodes(np.random.default_rng(7), 300, 1)
    assert (risk_controlling_threshold(confidence[:, 0], wrong[:, 0], 0.1)
            == risk_controlling_threshold(confidence, wrong, 0.1))


@pytest.mark.parametrize(("kwargs", "name"), [
    ({"alpha": 0.0}, "alpha"), ({"alpha": -0.1}, "alpha"), ({"alpha": 1.5}, "alpha"),
    ({"alpha": math.nan}, "alpha"), ({"delta": 0.0}, "delta"), ({"delta": 1.0}, "delta"),
    ({"delta": math.nan}, "delta"), ({"wrong": np.zeros((50, 2), bool)}, "wrong"),
    ({"wrong": np.full((50, 3), 2)}, "wrong"), ({"confidence": "nan"}, "confidence"),
    ({"confidence": "empty"}, "confidence"), ({"p_value": "bonferroni"}, "p_value"),
    ({"candidates": 0}, "candidates"), ({"candidates": [0.5, math.nan]}, "candidates"),
])
def test_invalid_inputs_name_the_argument(kwargs, name):
    confidence, wrong = _episodes(np.random.default_rng(8), 50, 3)
    if kwargs.get("confidence") == "nan":
        confidence[3, 1] = np.nan
        kwargs = {}
    elif kwargs.get("confidence") == "empty":
        confidence, wrong, kwargs = confidence[:0], wrong[:0], {}
    arguments = {"confidence": confidence, "wrong": wrong, "alpha": 0.1, "delta": 0.1,
                 "p_value": "binomial"} | kwargs
    with pytest.raises(ValueError, match=f"^{name}"):
        risk_controlling_threshold(**arguments)


def test_risk_at_validates_its_inputs():
    confidence, wrong = _episodes(np.random.default_rng(9), 10, 3)
    with pytest.raises(ValueError, match="^wrong"):
        risk_at(confidence, wrong[:, :2], 0.5)
    with pytest.raises(ValueError, match="^threshold"):
        risk_at(confidence, wrong, math.nan)


def test_labels_of_the_test_set_never_change_the_threshold():
    """The stress test's property: the threshold reads only the calibration episodes."""
    rng = np.random.default_rng(10)
    calibration = _episodes(rng, 2000, 3)
    test = _episodes(rng, 2000, 3)
    kept = [a.copy() for a in calibration]
    before = risk_controlling_threshold(*calibration, 0.05)
    test_risk = risk_at(*test, before.threshold)
    test[1][:] = ~test[1]               # relabel the test episodes only
    assert risk_controlling_threshold(*calibration, 0.05) == before
    assert risk_at(*test, before.threshold) != test_risk
    for array, copy in zip(calibration, kept, strict=True):
        np.testing.assert_array_equal(array, copy)      # nor writes to its arguments
    # Whereas relabelling the calibration episodes does move it: the check can fail.
    assert risk_controlling_threshold(calibration[0], ~calibration[1], 0.05) != before
