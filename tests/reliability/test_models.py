"""Learned fusion reliability against float64 references (numpy, scipy), and its fits.

Every fit here sees calibration sets of the same shape, so each kind of fit compiles once.
"""

import ast
import json
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.optimize
import scipy.stats
from jax.test_util import check_grads
from scipy.special import log_softmax

import jaxintent as ji
from jaxintent import cli
from jaxintent import reliability as rl
from jaxintent.data.outputs import ClassifierOutputs, OutputNames, save_outputs
from jaxintent.reliability import _dirichlet, _select, _weighted
from tests.helpers import assert_close

M, K = 4, 9
MODALITIES = ("speech", "gesture", "gaze", "objects")
INTENTIONS = tuple(f"i{k}" for k in range(K))
NAMES = OutputNames(MODALITIES, INTENTIONS)
N_CAL = 270  # 30 calibration examples per intention, in every fit of this file
FLOOR = np.log(ji.PROBABILITY_FLOOR)
CORRUPT = 3  # the modality that reports a random intention, confidently, most of the time


def synthetic(rng, n, corrupt=CORRUPT):
    """Outputs of M classifiers over K intentions with balanced labels.

    Classifier m's output is drawn from Dir(a_m (1 + b_m onehot(shown))), where ``shown``
    is the true intention except for the corrupted modality, which shows a uniformly random
    one 80 % of the time with a concentration far too high for its accuracy. The others
    are honest-to-under-confident, so none of them is exactly what the IOP assumes.
    """
    labels = rng.permutation(np.arange(n) % K)
    lp = np.empty((n, M, K))
    for m, (a, b) in enumerate([(1.0, 8.0), (0.7, 3.0), (0.5, 2.0), (0.2, 30.0)]):
        shown = labels.copy()
        if m == corrupt:
            flip = rng.random(n) < 0.8
            shown[flip] = rng.integers(0, K, flip.sum())
        alpha = a * (1 + b * np.eye(K)[shown])
        lp[:, m] = np.log(np.maximum([rng.dirichlet(al) for al in alpha], 1e-300))
    return ClassifierOutputs(lp.astype(np.float32), np.ones((n, M), bool), labels,
                             MODALITIES, INTENTIONS)


def arrays(outputs):
    return outputs.log_probs, outputs.mask, outputs.labels


def config(**changes):
    c = rl.default_config()
    c.update(changes)
    return c


def random_log_probs(rng, shape, concentration=0.5):
    return np.log(rng.dirichlet(np.full(shape[-1], concentration), size=shape[:-1]))


@pytest.fixture(scope="module")
def comparison():
    rng = np.random.default_rng(0)
    calibration, test = synthetic(rng, N_CAL), synthetic(rng, 900)
    return calibration, test, rl.compare_methods(calibration, test, config())


# --- the models against references ----------------------------------------------------


def test_unit_weights_and_iop_alpha_reproduce_the_iop():
    rng = np.random.default_rng(1)
    lp = random_log_probs(rng, (3, 5, M, K))
    lp[0, 0, 0, :2] = -np.inf  # zero probabilities: floored alike
    lp = jnp.asarray(lp, jnp.float32)
    mask = jnp.asarray(rng.random((3, 5, M)) < 0.7).at[1, 1].set(False)  # one all-masked
    iop = ji.fuse(lp, mask)
    for raw in (jnp.zeros(M), jnp.zeros((M, K))):
        params = rl.WeightedPoolParams(raw, jnp.zeros(()))
        np.testing.assert_array_equal(rl.fuse_weighted(params, lp, mask), iop)
    assert_close(rl.fuse_weighted(rl.WeightedPoolParams.from_weights(np.ones(M)), lp, mask),
                 iop, atol=1e-6)
    iop_alpha = rl.DirichletParams.from_alpha(np.broadcast_to(1 + np.eye(K), (M, K, K)))
    assert_close(rl.fuse_dirichlet(iop_alpha, lp, mask), iop, atol=2e-5)
    assert_close(rl.fuse_dirichlet(rl.DirichletParams(jnp.zeros((M, K, K)), jnp.zeros(K)),
                                   lp, mask), iop, atol=2e-5)


def test_weighted_pool_matches_a_float64_reference():
    rng = np.random.default_rng(2)
    lp = random_log_probs(rng, (20, M, K))
    lp[0, 1, 3] = -np.inf
    mask = rng.random((20, M)) < 0.8
    w, t = rng.uniform(0, 3, (M, K)), 0.7
    floored = np.maximum(lp, FLOOR)
    expected = log_softmax(np.sum(np.where(mask[..., None], w * floored, 0), axis=1) / t, -1)
    lp32, mask_j = jnp.asarray(lp, jnp.float32), jnp.asarray(mask)
    got = rl.fuse_weighted(rl.WeightedPoolParams.from_weights(w, t), lp32, mask_j)
    assert_close(got, expected, rtol=1e-5, atol=5e-5)
    # Per-modality weights are fuse's weights; a temperature is a common weight divisor.
    w_m = rng.uniform(0, 3, M)
    assert_close(rl.fuse_weighted(rl.WeightedPoolParams.from_weights(w_m, 2.0), lp32, mask_j),
                 ji.fuse(lp32, mask_j, jnp.asarray(w_m / 2.0, jnp.float32)), atol=2e-5)


def test_dirichlet_model_matches_scipy_and_the_bayes_posterior():
    rng = np.random.default_rng(3)
    lp = random_log_probs(rng, (6, M, K), concentration=2.0)
    mask = rng.random((6, M)) < 0.75
    labels = rng.integers(0, K, 6)
    alpha = rng.uniform(0.5, 3.0, (M, K, K))
    prior = rng.dirichlet(np.ones(K))
    params = rl.DirichletParams.from_alpha(alpha, prior)
    x = np.exp(np.maximum(lp, FLOOR))
    x /= x.sum(-1, keepdims=True)
    log_dir = np.array([[[scipy.stats.dirichlet.logpdf(x[n, m], alpha[m, y]) for y in range(K)]
                         for m in range(M)] for n in range(6)])  # [N, M, K]
    lp32, mask_j = jnp.asarray(lp, jnp.float32), jnp.asarray(mask)
    expected_ll = np.sum(np.where(mask, log_dir[np.arange(6), :, labels], 0), axis=1)
    assert_close(rl.dirichlet_log_likelihood(params, lp32, mask_j, jnp.asarray(labels)),
                 expected_ll, rtol=1e-4, atol=1e-3)
    # Bayes' rule with the per-modality likelihood ratios floored at 1e-7, as documented.
    ratios = np.maximum(log_dir - log_dir.max(-1, keepdims=True), FLOOR)
    posterior = log_softmax(np.log(prior) + np.sum(np.where(mask[..., None], ratios, 0), 1), -1)
    assert_close(rl.fuse_dirichlet(params, lp32, mask_j), posterior, rtol=1e-4, atol=2e-4)


def test_gradients_match_finite_differences():
    rng = np.random.default_rng(4)
    with jax.enable_x64(True):
        lp = random_log_probs(rng, (6, M, K), concentration=2.0)
        lp[0, 0, 0] = -np.inf  # a floored entry: no kink in the parameters
        lp, labels = jnp.asarray(lp), jnp.asarray(rng.integers(0, K, 6))
        mask = jnp.asarray(rng.random((6, M)) < 0.75)
        # Per-intention weights: per-modality ones are the same code, broadcast.
        params = rl.WeightedPoolParams(jnp.asarray(rng.normal(size=(M, K))), jnp.asarray(0.3))
        check_grads(jax.jit(lambda p: ji.metrics.nll(rl.fuse_weighted(p, lp, mask), labels)),
                    (params,), order=1, modes=("rev",))
        params = rl.DirichletParams(jnp.asarray(rng.normal(scale=0.3, size=(M, K, K))),
                                    jnp.asarray(rng.normal(size=K)))
        smooth = jnp.maximum(lp, -5.0)  # keep the likelihood ratios clear of their floor
        # Through the Dirichlet densities: the same gradient as the fit's objective.
        check_grads(jax.jit(lambda p: ji.metrics.nll(rl.fuse_dirichlet(p, smooth, mask),
                                                     labels)),
                    (params,), order=1, modes=("rev",))


# --- fits ------------------------------------------------------------------------------


def weighted_objective(log_probs, mask, labels, prior_scale):
    """The MAP objective of per-modality weights and its gradient, in float64 numpy."""
    floored = np.where(mask[..., None], np.maximum(log_probs.astype(np.float64), FLOOR), 0)
    onehot = np.eye(K)[labels]
    n = len(labels)

    def f(w):
        logits = np.einsum("nmk,m->nk", floored, w)
        log_p = log_softmax(logits, axis=-1)
        value = -np.mean(log_p[np.arange(n), labels]) + np.sum((w - 1) ** 2) / (
            2 * prior_scale**2 * n)
        grad = np.einsum("nk,nmk->m", np.exp(log_p) - onehot, floored) / n + (w - 1) / (
            prior_scale**2 * n)
        return value, grad

    return f


def test_fitted_weights_are_the_optimum_of_scipy_lbfgs():
    calibration = synthetic(np.random.default_rng(5), N_CAL)
    params = rl.fit_weights(*arrays(calibration), config(), prior_scale=1.0)
    objective = weighted_objective(*arrays(calibration), prior_scale=1.0)
    reference = scipy.optimize.minimize(objective, np.ones(M), jac=True, method="L-BFGS-B",
                                        bounds=[(0, None)] * M,
                                        options={"gtol": 1e-10, "ftol": 1e-14})
    assert reference.success
    assert_close(params.weights, reference.x, rtol=2e-3, atol=1e-3)
    assert objective(np.asarray(params.weights, np.float64))[0] <= reference.fun + 1e-6
    assert float(params.temperature) == 1.0  # not learned


def test_temperature_only_is_temperature_scaling_of_the_iop():
    calibration = synthetic(np.random.default_rng(6), N_CAL)
    params = rl.fit_weights(*arrays(calibration), config(weights="none", temperature=True),
                            prior_scale=1.0)
    np.testing.assert_array_equal(params.weights, np.ones(M))
    lp, mask, labels = arrays(calibration)
    pooled = np.sum(np.where(mask[..., None], np.maximum(lp.astype(np.float64), FLOOR), 0), 1)

    def objective(t):
        log_p = log_softmax(pooled / t, axis=-1)
        return -np.mean(log_p[np.arange(len(labels)), labels]) + (t - 1) ** 2 / (2 * N_CAL)

    reference = scipy.optimize.minimize_scalar(objective, bounds=(0.01, 100), method="bounded",
                                               options={"xatol": 1e-8})
    assert_close(params.temperature, reference.x, rtol=2e-3)


def test_learning_down_weights_the_corrupted_modality_and_lowers_test_nll(comparison):
    _, _, results = comparison
    weights = results["weighted"]["weights"]
    assert list(weights) == list(MODALITIES)
    assert weights["objects"] < 0.25
    assert all(weights["objects"] < weights[m] for m in MODALITIES[:3])
    iop = results["iop"]
    for method in ("weighted", "dirichlet"):
        assert results[method]["nll"] < 0.5 * iop["nll"]
        assert results[method]["accuracy"] > iop["accuracy"]
        assert results[method]["ece"] < iop["ece"]
    assert json.loads(json.dumps(results)) == results  # plain, JSON-ready values
    assert set(results) == {"iop", "weighted", "dirichlet"}  # no quality: no context pool
    assert all(set(r) >= set(rl.METRICS) for r in results.values())
    for method in ("weighted", "dirichlet"):
        selection = results[method]["selection"]
        assert list(selection["held_out_nll"])[0] == "iop"
        assert not selection["falls_back_to_iop"]  # the corrupted modality must be learned
        assert selection["held_out_nll_chosen"] < selection["held_out_nll"]["iop"]
        assert selection["calibration_nll"] <= selection["held_out_nll_chosen"] + 0.05


def test_per_intention_weights_down_weight_the_corrupted_modality(comparison):
    calibration, test, results = comparison
    params = rl.fit_weights(*arrays(calibration), config(weights="modality_intention"))
    weights = np.asarray(params.weights)
    assert weights.shape == (M, K)
    assert np.all(weights[CORRUPT] < 0.5) and np.all(weights[CORRUPT] < weights[0])
    fused = rl.fuse_weighted(params, jnp.asarray(test.log_probs), jnp.asarray(test.mask))
    assert float(ji.metrics.nll(fused, jnp.asarray(test.labels))) < 0.5 * results["iop"]["nll"]


def test_dirichlet_fit_recovers_the_generating_concentrations():
    # Modality 0 is exactly Dirichlet given the truth: α_{0,y} = 1 + 8 δ_y.
    calibration = synthetic(np.random.default_rng(7), N_CAL)
    params = rl.fit_dirichlet(*arrays(calibration), config(), prior_scale=3.0)
    alpha = np.asarray(params.alpha[0])
    assert_close(np.diag(alpha).mean(), 9.0, rtol=0.15)
    assert_close(alpha[~np.eye(K, dtype=bool)].mean(), 1.0, rtol=0.15)
    assert_close(params.log_prior, np.full(K, -np.log(K)), atol=1e-6)
    fitted_prior = rl.fit_dirichlet(*arrays(calibration), config(fit_intention_prior=True),
                                    prior_scale=3.0)
    assert_close(fitted_prior.log_prior, np.full(K, -np.log(K)), atol=1e-6)  # balanced
    assert_close(fitted_prior.raw_alpha, params.raw_alpha, atol=1e-6)


def test_a_classifier_that_is_always_right_keeps_the_dirichlet_fit_finite():
    # Near one-hot, always correct outputs (gesture in the kitchen): their likelihood grows
    # without bound in α. The Gamma prior must hold α where float32 still resolves it.
    calibration = synthetic(np.random.default_rng(11), N_CAL)
    lp, mask, labels = arrays(calibration)
    lp = lp.copy()
    lp[:, 1] = np.where(np.eye(K, dtype=bool)[labels], np.log1p(-8e-7), FLOOR)
    params = rl.fit_dirichlet(lp, mask, labels, config(), prior_scale=3.0)
    alpha = np.asarray(params.alpha)
    assert np.all(np.isfinite(alpha)) and alpha.max() < 1e4
    fused = rl.fuse_dirichlet(params, jnp.asarray(lp), jnp.asarray(mask))
    assert float(ji.metrics.accuracy(fused, jnp.asarray(labels))) == 1.0


def test_fits_compile_once_per_shape(comparison, monkeypatch):
    # The optimiser runs inside each jitted fit: calling it again means a new trace.
    _, test, _ = comparison
    traces = []

    def counted(*args):
        traces.append(args)
        return _minimise(*args)

    _minimise = _weighted._minimise
    for module in (_weighted, _dirichlet):
        monkeypatch.setattr(module, "_minimise", counted)
    other = synthetic(np.random.default_rng(8), N_CAL)
    rl.compare_methods(other, test, config(max_steps=50, weight_prior_scales=(2.0, 0.5),
                                           alpha_prior_scales=(0.2,)))
    assert traces == []


# --- degenerate input ------------------------------------------------------------------


def test_a_modality_never_available_keeps_the_iop_parameters():
    calibration = synthetic(np.random.default_rng(9), N_CAL)
    lp, mask, labels = arrays(calibration)
    mask = mask.copy()
    mask[:, 2] = False
    weights = rl.fit_weights(lp, mask, labels, config(), prior_scale=1.0)
    assert_close(weights.weights[2], 1.0, atol=1e-6)
    dirichlet = rl.fit_dirichlet(lp, mask, labels, config(), prior_scale=3.0)
    np.testing.assert_array_equal(dirichlet.raw_alpha[2], 0.0)


def test_degenerate_calibration_splits_are_clear_errors():
    calibration = synthetic(np.random.default_rng(10), N_CAL)
    lp, mask, labels = arrays(calibration)
    no_towel = labels != 4
    with pytest.raises(ValueError, match=r"fit_dirichlet: .*no example of intention\(s\) \[4\]"):
        rl.fit_dirichlet(lp[no_towel], mask[no_towel], labels[no_towel], config())
    with pytest.raises(ValueError, match=r"fit_weights: .*no example of intention\(s\) \[4\]"):
        rl.fit_weights(lp[no_towel], mask[no_towel], labels[no_towel],
                       config(weights="modality_intention"))
    with pytest.raises(ValueError, match="every modality is masked in every calibration"):
        rl.fit_weights(lp, np.zeros_like(mask), labels, config())
    partial = mask.copy()
    partial[labels == 2, 1] = False
    with pytest.raises(ValueError, match="modality 1 is available for some intentions but "
                       "never for intention 2"):
        rl.fit_dirichlet(lp, partial, labels, config())
    with pytest.raises(ValueError, match="fit_weights: field 'log_probs'.*sum to 1"):
        rl.fit_weights(lp - 1.0, mask, labels, config())
    for bad, match in ((config(weights="all"), "weights must be one of"),
                       (config(weights="none"), "nothing to fit"),
                       (config(max_steps=0), "max_steps must be an integer"),
                       (config(alpha_prior_scales=(1.0, 0.0)),
                        "alpha_prior_scales must hold one or more values > 0"),
                       (config(folds=1), "folds must be an integer ≥ 2")):
        with pytest.raises(ValueError, match=match):
            rl.fit_weights(lp, mask, labels, bad)


def test_missing_intention_is_fine_for_per_modality_weights():
    calibration = synthetic(np.random.default_rng(11), N_CAL)
    lp, mask, labels = arrays(calibration)
    # Same shape as every other fit (no recompilation): relabel intention 4 as 5.
    params = rl.fit_weights(lp, mask, np.where(labels == 4, 5, labels), config())
    assert np.all(np.isfinite(params.weights))


def test_all_masked_examples_fuse_to_the_prior():
    lp = jnp.asarray(random_log_probs(np.random.default_rng(12), (2, M, K)), jnp.float32)
    none = jnp.zeros((2, M), bool)
    prior = np.random.default_rng(13).dirichlet(np.ones(K))
    params = rl.DirichletParams.from_alpha(np.full((M, K, K), 2.0), prior)
    assert_close(rl.fuse_dirichlet(params, lp, none), np.log([prior, prior]), atol=1e-6)
    weighted = rl.WeightedPoolParams.from_weights(np.full(M, 0.5))
    assert_close(rl.fuse_weighted(weighted, lp, none), np.full((2, K), -np.log(K)), atol=1e-6)


# --- parameters on disk, figure, command line --------------------------------------------


def test_params_round_trip_in_the_callers_order(tmp_path):
    rng = np.random.default_rng(14)
    lp = jnp.asarray(random_log_probs(rng, (5, M, K)), jnp.float32)
    mask = jnp.asarray(rng.random((5, M)) < 0.8)
    m_order, k_order = [2, 0, 3, 1], list(rng.permutation(K))
    moved_names = OutputNames(tuple(MODALITIES[i] for i in m_order),
                              tuple(INTENTIONS[i] for i in k_order))
    dirichlet = rl.registry.get("dirichlet")
    for fusion in (rl.weighted(rng.uniform(0, 2, (M, K)), 0.8, names=NAMES),
                   rl.weighted(rng.uniform(0, 2, M), names=NAMES),
                   rl.Fusion(dirichlet, rl.DirichletParams.from_alpha(
                       rng.uniform(0.2, 5, (M, K, K)), rng.dirichlet(np.ones(K))), NAMES)):
        path = rl.save(fusion, tmp_path / "p.json", record={"note": "test"})
        assert json.loads(path.read_text())["fit"] == {"note": "test"}
        same = rl.load(path, NAMES)
        assert same.name == fusion.name and same.names == NAMES
        assert_close(same.fuse(lp, mask), fusion.fuse(lp, mask), atol=2e-5)
        assert rl.load(path).names == NAMES  # the file's own order
        moved = rl.load(path, moved_names)
        fused = moved.fuse(lp[:, m_order][..., k_order], mask[:, m_order])
        assert_close(fused, fusion.fuse(lp, mask)[:, k_order], atol=2e-5)


@pytest.mark.parametrize("record, match", [
    ("{", "not valid JSON"),
    ("", "is empty"),
    ('{"method": "magic"}', "\"method\" one of"),
    ('{"method": ["weighted"]}', "\"method\" one of"),
    ('{"method": "weighted", "modalities": ["speech"], "intentions": ["i0"]}',
     "\"modalities\" must name"),
    ('{"method": "weighted", "modalities": "speech", "intentions": []}',
     "\"modalities\" must be a non-empty list"),
    (lambda r: r | {"weights": {**r["weights"], "speech": -1.0}}, "finite and ≥ 0"),
    (lambda r: r | {"weights": {"speech": 1.0}}, "expected an object with keys"),
    (lambda r: r | {"weights": {**r["weights"], "gaze": "high"}}, "expected a number"),
    (lambda r: {k: v for k, v in r.items() if k != "weights"}, "malformed weighted"),
])
def test_bad_parameter_files_name_the_file(tmp_path, record, match):
    path = tmp_path / "p.json"
    if callable(record):
        good = json.loads(rl.save(rl.weighted(np.ones(M), names=NAMES), path).read_text())
        record = json.dumps(record(good))
    path.write_text(record)
    with pytest.raises(ValueError, match=match) as e:
        rl.load(path, NAMES)
    assert str(e.value).startswith(f"{path}: ")


def test_the_reliability_package_does_not_import_matplotlib():
    # Figures live in jaxintent.plots; the models must import without a plotting stack.
    for source in Path(rl.__file__).parent.glob("*.py"):
        for node in ast.walk(ast.parse(source.read_text())):
            if isinstance(node, ast.Import | ast.ImportFrom):
                names = [a.name for a in node.names] + [getattr(node, "module", None) or ""]
                assert not any(n.split(".")[0] == "matplotlib" for n in names), source.name


def test_command_line_fit_writes_reusable_parameters(comparison, tmp_path, capsys):
    calibration, _, _ = comparison
    source = save_outputs(calibration, tmp_path / "calibration.npz")
    assert cli.main(["reliability", "fit", str(source)]) == 0
    out = capsys.readouterr().out
    assert "use with: jaxintent fuse FILE --weights speech=" in out
    written = tmp_path / "calibration-weighted.json"
    record = json.loads(written.read_text())
    assert record["fit"]["examples"] == N_CAL
    assert record["fit"]["calibration_nll"]["weighted"] < record["fit"]["calibration_nll"]["iop"]
    assert "5-fold cross-validation on the calibration split" in out
    assert record["fit"]["selection"]["held_out_nll"]["iop"] > 0
    loaded = rl.load(written, NAMES)
    direct = rl.fit_weights(*arrays(calibration), config())
    assert_close(loaded.params.weights, direct.weights, rtol=1e-5)
    target = tmp_path / "d.json"
    assert cli.main(["reliability", "fit", str(source), "--method", "dirichlet",
                     "--out", str(target), "--set", "reliability.max_steps=30"]) == 0
    assert json.loads(target.read_text())["fit"]["config"]["max_steps"] == 30
    assert rl.load(target, NAMES).name == "dirichlet"


def test_repeated_fusions_pool_repeated_observations():
    rng = np.random.default_rng(12)
    lp = random_log_probs(rng, (2, M, K))                  # two observations of M modalities
    mask = rng.random((2, M)) < 0.8
    mask[0, 0] = True
    weighted = rl.weighted([0.5, 1.0, 2.0, 0.0], temperature=1.5)
    pooled = weighted.repeat(2).fuse(lp.reshape(2 * M, K), mask.reshape(-1))
    w = np.asarray(weighted.params.weights)[None, :, None]
    logits = (np.where(mask[..., None], w * np.maximum(lp, FLOOR), 0.0).sum((0, 1))
              / float(weighted.params.temperature))
    assert_close(pooled, log_softmax(logits), atol=1e-5)
    dirichlet = rl.Fusion(rl.registry.get("dirichlet"), rl.DirichletParams.from_alpha(
        rng.uniform(0.5, 3.0, (M, K, K)), prior=rng.dirichlet(np.ones(K))))
    pooled = dirichlet.repeat(2).fuse(lp.reshape(2 * M, K), mask.reshape(-1))
    # Bayes: the prior once, each available observation's likelihood multiplied in (its
    # ratios floored at 1e-7, as fuse_dirichlet does for every modality).
    log_lik = np.stack([np.asarray(_dirichlet._log_dirichlet(dirichlet.params.alpha, lp[i]))
                        for i in range(2)])
    ratios = np.maximum(log_lik - log_lik.max(-1, keepdims=True), FLOOR)
    evidence = np.where(mask[..., None], ratios, 0.0).sum((0, 1))
    expected = log_softmax(np.asarray(dirichlet.params.log_prior) + evidence)
    assert_close(pooled, expected, atol=1e-4)
    assert_close(rl.iop().repeat(2).fuse(lp.reshape(2 * M, K), mask.reshape(-1)),
                 ji.fuse(lp.reshape(2 * M, K), mask.reshape(-1)), atol=0)


def test_fuse_command_with_learned_parameters(tmp_path, capsys):
    # Weights ignoring gaze: fusing speech and gaze with them is speech alone.
    path = rl.save(rl.weighted([1.0, 1.0, 0.0, 1.0], names=NAMES), tmp_path / "w.json")
    rows = {"speech": np.linspace(1, 2, K), "gaze": np.linspace(2, 1, K)}
    table = tmp_path / "t.json"
    table.write_text(json.dumps({m: dict(zip(INTENTIONS, (r / r.sum()).tolist(), strict=True))
                                 for m, r in rows.items()}))
    assert cli.main(["fuse", str(table), "--params", str(path), "--json"]) == 0
    fused = json.loads(capsys.readouterr().out)["fused"]
    speech = rows["speech"] / rows["speech"].sum()
    assert_close([fused[i] for i in INTENTIONS], speech, atol=1e-5)
    assert cli.main(["fuse", str(table), "--params", str(path), "--weights", "gaze=1"]) == 1
    assert "exclude each other" in capsys.readouterr().err
    other = rl.save(rl.weighted([1.0, 1.0], names=OutputNames(("speech", "gesture"),
                                                               INTENTIONS)),
                    tmp_path / "o.json")
    assert cli.main(["fuse", str(table), "--params", str(other)]) == 1
    assert "of --params " in (err := capsys.readouterr().err) and "do not know: ['gaze']" in err


def test_command_line_errors(tmp_path, capsys):
    bad = tmp_path / "bad.npz"
    bad.write_text("x")
    assert cli.main(["reliability", "fit", str(bad)]) == 1
    assert capsys.readouterr().err.startswith("jaxintent reliability fit: ")
    assert cli.main(["reliability", "fit", str(bad), "--set", "reliability.nope=1"]) == 1
    assert "no field 'nope'" in capsys.readouterr().err


# --- the regularisation, cross-validated ------------------------------------------------


def test_choose_prefers_the_iop_and_then_the_tighter_of_equal_candidates():
    n, f = 10, 5
    held_out = np.ones((3, f, n))
    held_out[2] = 0.5                                    # the loosest is best
    picked = _select.choose("s", (0.1, 1.0, 10.0), held_out, np.full(n, 0.9))
    assert picked.chosen == 10.0 and picked.held_out_nll == {"iop": 0.9, "0.1": 1.0,
                                                             "1": 1.0, "10": 0.5}
    held_out[:] = 0.9                                    # all tie with the IOP
    assert _select.choose("s", (0.1, 1.0, 10.0), held_out, np.full(n, 0.9)).chosen is None
    held_out[1:] = 0.8                                   # two tie below it: the tighter
    assert _select.choose("s", (0.1, 1.0, 10.0), held_out, np.full(n, 0.9)).chosen == 1.0
    # Only each example's own held-out fold counts.
    held_out[:] = 0.9
    held_out[0, 0, 1] = -100.0                           # example 1 is in fold 1, not 0
    assert _select.choose("s", (0.1, 1.0, 10.0), held_out, np.full(n, 0.9)).chosen is None


def test_an_overfitting_model_falls_back_to_the_iop():
    # 18 calibration examples for 324 concentrations under an almost flat prior: held-out
    # examples show the overfit, so the IOP is deployed, and the record says so.
    calibration = synthetic(np.random.default_rng(15), 2 * K)
    loose = config(alpha_prior_scales=(100.0,), alpha_rate=1e-3, max_steps=50)
    outputs = ClassifierOutputs(*arrays(calibration), MODALITIES, INTENTIONS)
    fusion, record = rl.fit("dirichlet", outputs, config=loose)
    assert record["falls_back_to_iop"] and record["chosen"] is None
    assert record["held_out_nll"]["100"] > record["held_out_nll"]["iop"]
    np.testing.assert_array_equal(fusion.params.raw_alpha, 0.0)
    lp, mask, _ = (jnp.asarray(x) for x in arrays(calibration))
    assert_close(fusion.fuse(lp, mask), ji.fuse(lp, mask), atol=2e-5)
    assert rl.select_alpha_prior(*arrays(calibration), loose).falls_back_to_iop
