"""The context-conditioned opinion pool: the IOP at zero, float64 gradients, recovery of a
quality-dependent reliability, the prior with scarce data, parameter files, compilation.

Synthetic data where the Bayes-optimal fusion is known: modality m's classifier reports
``log_softmax(ℓ_m / w*_m)`` with ℓ_m the true log-likelihood of its evidence, so that
``Σ_m w*_m log p_m = Σ_m ℓ_m + const`` and the weighted pool with weights w* is the
posterior. Modality 0's w* follows its SNR; modality 1 is honest (w* = 1).
"""

import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.special import log_softmax, softplus

import jaxintent as ji
from jaxintent import reliability as rl
from jaxintent.data.outputs import OutputNames
from jaxintent.reliability import _context
from tests.helpers import assert_close

K = 5
MODALITIES = ("speech", "gaze")
INTENTIONS = tuple(f"i{k}" for k in range(K))
SIGNALS = (("snr", "distractor"), ("confidence",))  # gaze has one signal: column 1 is padding
NAMES = OutputNames(MODALITIES, INTENTIONS, SIGNALS)
CONTEXT = rl.registry.get("context")
Q = 2
SLOPE, BIAS = 1.0, 0.0  # speech's true w* = positive(BIAS + SLOPE · z), z = its standard SNR
FLOOR = np.log(ji.PROBABILITY_FLOOR)


def positive(x):
    return softplus(x) / np.log(2.0)


def synthetic(rng, n):
    """``(log_probs, mask, labels, quality, w_true)`` with [N, 2, K] outputs, [N, 2, Q]
    signals and speech's true weight [N]."""
    labels = rng.integers(0, K, n)
    z = rng.normal(size=n)
    w_true = positive(BIAS + SLOPE * z)
    lp = np.empty((n, 2, K))
    for m, (separation, weight) in enumerate([(1.5, w_true), (1.0, np.ones(n))]):
        # Evidence x ~ N(d e_y, I): its log-likelihood of intention y' is d x_y' + const.
        evidence = separation * np.eye(K)[labels] + rng.normal(size=(n, K))
        lp[:, m] = log_softmax(separation * evidence / weight[:, None], axis=-1)
    quality = np.zeros((n, 2, Q))
    quality[:, 0, 0] = 10.0 + 3.0 * z           # an SNR in dB
    quality[:, 0, 1] = rng.normal(size=n)        # a signal that says nothing
    quality[:, 1, 0] = rng.normal(size=n)
    return (lp.astype(np.float32), np.ones((n, 2), bool), labels, quality.astype(np.float32),
            w_true)


def random_params(rng, m=2, q=Q, dtype=jnp.float32):
    return rl.ContextPoolParams(*(jnp.asarray(x, dtype) for x in (
        rng.normal(size=m), rng.normal(size=(m, q)), rng.normal(size=(m, q)),
        rng.uniform(0.5, 2.0, (m, q)))))


def random_log_probs(rng, shape):
    return np.log(rng.dirichlet(np.full(shape[-1], 0.5), size=shape[:-1]))


@pytest.fixture(scope="module")
def recovery():
    rng = np.random.default_rng(0)
    calibration, test = synthetic(rng, 3000), synthetic(rng, 3000)
    return calibration, test, rl.fit_context(*calibration[:4], rl.default_config())


# --- the model -------------------------------------------------------------------------


def test_zero_bias_and_kernel_is_the_iop_exactly():
    rng = np.random.default_rng(1)
    lp = random_log_probs(rng, (3, 4, 3, K))
    lp[0, 0, 0, :2] = -np.inf
    lp = jnp.asarray(lp, jnp.float32)
    mask = jnp.asarray(rng.random((3, 4, 3)) < 0.7).at[1, 1].set(False)  # one all-masked
    quality = jnp.asarray(rng.normal(scale=5.0, size=(3, 4, 3, Q)), jnp.float32)
    some = random_params(rng, m=3)
    iop = rl.ContextPoolParams.iop(some.center, some.scale)
    np.testing.assert_array_equal(rl.context_weights(iop, quality), 1.0)
    np.testing.assert_array_equal(rl.fuse_context(iop, lp, quality, mask), ji.fuse(lp, mask))
    np.testing.assert_array_equal(rl.fuse_context(iop, lp, quality), ji.fuse(lp))


def test_fusion_is_the_pool_with_the_signals_weights():
    rng = np.random.default_rng(2)
    params = random_params(rng, m=3)
    lp = random_log_probs(rng, (20, 3, K))
    mask = rng.random((20, 3)) < 0.8
    quality = rng.normal(size=(20, 3, Q))
    p = {f: np.asarray(getattr(params, f), np.float64) for f in params._fields}
    w = positive(p["raw_bias"] + np.sum(p["kernel"] * (quality - p["center"]) / p["scale"], -1))
    got = rl.context_weights(params, jnp.asarray(quality, jnp.float32))
    assert_close(got, w, rtol=1e-5)
    expected = log_softmax(np.sum(np.where(mask[..., None], w[..., None]
                                           * np.maximum(lp, FLOOR), 0), 1), -1)
    fused = rl.fuse_context(params, jnp.asarray(lp, jnp.float32),
                            jnp.asarray(quality, jnp.float32), jnp.asarray(mask))
    assert_close(fused, expected, rtol=1e-5, atol=5e-5)


@pytest.mark.parametrize("garbage", [3e38, np.nan])
def test_garbage_signals_of_a_masked_modality_change_nothing(garbage):
    # 3e38 would overflow the weight to inf in float32, and fuse's 0 · inf is NaN.
    rng = np.random.default_rng(3)
    params = random_params(rng)._replace(kernel=jnp.full((2, Q), 2.0))
    lp = jnp.asarray(random_log_probs(rng, (6, 2, K)), jnp.float32)
    mask = jnp.asarray(rng.random((6, 2)) < 0.5).at[:, 0].set(True)
    quality = jnp.asarray(rng.normal(size=(6, 2, Q)), jnp.float32)
    dirty_quality = jnp.where(mask[..., None], quality, jnp.float32(garbage))
    labels = jnp.asarray(rng.integers(0, K, 6))

    def loss(p, q):
        return ji.metrics.nll(rl.fuse_context(p, lp, q, mask), labels)

    np.testing.assert_array_equal(rl.fuse_context(params, lp, dirty_quality, mask),
                                  rl.fuse_context(params, lp, quality, mask))
    clean, dirty = jax.grad(loss)(params, quality), jax.grad(loss)(params, dirty_quality)
    for field in ("raw_bias", "kernel"):
        assert np.all(np.isfinite(getattr(dirty, field)))
        np.testing.assert_array_equal(getattr(dirty, field), getattr(clean, field))


def test_the_fits_gradients_match_central_differences():
    rng = np.random.default_rng(4)
    with jax.enable_x64(True):
        lp, mask, labels, quality, _ = synthetic(rng, 12)
        mask[::2, 1] = False
        quality = np.where(mask[..., None], quality.astype(np.float64), 1e300)  # garbage
        center, scale = _context._standardisation(np.where(mask[..., None], quality, 0), mask)
        args = (jnp.asarray(lp, jnp.float64), jnp.asarray(mask), jnp.asarray(labels),
                jnp.asarray(quality, jnp.float64), 0.7, 0.4,
                jnp.asarray(rng.uniform(0.5, 1.5, len(labels))))  # example weights too
        fixed = rl.ContextPoolParams(jnp.zeros(2), jnp.zeros((2, Q)),
                                     jnp.asarray(center, jnp.float64),
                                     jnp.asarray(scale, jnp.float64))
        theta = {"raw_bias": jnp.asarray(rng.normal(scale=0.5, size=2)),
                 "kernel": jnp.asarray(rng.normal(scale=0.5, size=(2, Q)))}

        def objective(theta):
            return _context._context_objective(fixed._replace(**theta), *args)

        grad = jax.grad(objective)(theta)
        eps = 1e-6
        for field, value in theta.items():
            assert np.all(np.isfinite(grad[field]))
            numeric = np.zeros(value.shape)
            for i in np.ndindex(value.shape):
                step = jnp.zeros(value.shape).at[i].set(eps)
                plus = objective(theta | {field: value + step})
                minus = objective(theta | {field: value - step})
                numeric[i] = (plus - minus) / (2 * eps)
            assert_close(grad[field], numeric, rtol=1e-6, atol=1e-9, err_msg=field)


# --- fits -------------------------------------------------------------------------------


def test_the_fit_recovers_a_quality_dependent_reliability(recovery):
    (lp, mask, labels, _, _), test, params = recovery
    t_lp, t_mask, t_labels, t_quality, w_true = test
    weights = np.asarray(rl.context_weights(params, jnp.asarray(t_quality)))
    assert np.corrcoef(weights[:, 0], w_true)[0, 1] > 0.99
    assert_close(params.kernel[0, 0], SLOPE, rtol=0.1)  # the SNR's slope, standardised
    assert abs(float(params.raw_bias[0]) - BIAS) < 0.1
    assert abs(float(params.kernel[0, 1])) < 0.1         # the distractor is ignored
    assert_close(weights[:, 1], 1.0, atol=0.1)          # honest gaze keeps weight 1
    assert float(params.kernel[1, 1]) == 0.0             # padding: no gradient, no prior pull
    assert_close(params.center[0, 0], 10.0, rtol=0.02)
    assert_close(params.scale[0, 0], 3.0, rtol=0.05)
    np.testing.assert_array_equal(params.center[1, 1], 0.0)
    np.testing.assert_array_equal(params.scale[1, 1], 1.0)

    static = rl.fit_weights(lp, mask, labels, rl.default_config())
    lp32, mask_j, labels_j = jnp.asarray(t_lp), jnp.asarray(t_mask), jnp.asarray(t_labels)
    nll = {"iop": ji.metrics.nll(ji.fuse(lp32, mask_j), labels_j),
           "static": ji.metrics.nll(rl.fuse_weighted(static, lp32, mask_j), labels_j),
           "context": ji.metrics.nll(rl.fuse_context(params, lp32, jnp.asarray(t_quality),
                                                     mask_j), labels_j),
           "bayes": ji.metrics.nll(jnp.asarray(log_softmax(
               t_lp[:, 0] * w_true[:, None] + t_lp[:, 1], -1)), labels_j)}
    nll = {k: float(v) for k, v in nll.items()}
    assert nll["context"] < nll["static"] - 0.05 < nll["iop"] - 0.1, nll
    assert nll["context"] < nll["bayes"] + 0.01, nll


def test_with_five_examples_the_prior_holds_the_weights_near_one():
    spread = {}
    for scale in (1.0, 100.0):
        config = rl.default_config()
        config.context_prior_scale = scale
        config.context_slope_prior_scales = (scale,)  # both priors at this scale
        spread[scale] = []
        for seed in range(10):
            lp, mask, labels, quality, _ = synthetic(np.random.default_rng(seed), 5)
            params = rl.fit_context(lp, mask, labels, quality, config, slope_prior_scale=scale)
            weights = rl.context_weights(params, jnp.asarray(quality))
            spread[scale].append(float(jnp.max(jnp.abs(jnp.log(weights)))))
    assert max(spread[1.0]) < np.log(4.0) and np.median(spread[1.0]) < np.log(3.0), spread
    assert np.median(spread[100.0]) > 3 * np.median(spread[1.0]), spread


def test_a_modality_never_available_keeps_weight_one():
    lp, mask, labels, quality, _ = synthetic(np.random.default_rng(5), 200)
    mask[:, 1] = False
    quality[:, 1] = 1e30  # garbage, but finite in float32
    params = rl.fit_context(lp, mask, labels, quality, rl.default_config())
    np.testing.assert_array_equal(params.raw_bias[1], 0.0)
    np.testing.assert_array_equal(params.kernel[1], 0.0)
    np.testing.assert_array_equal(params.center[1], 0.0)
    np.testing.assert_array_equal(params.scale[1], 1.0)


def test_standardisation_uses_available_rows_only():
    quality = np.zeros((4, 2, 3), np.float32)
    quality[:, 0, 0] = [1.0, 3.0, 1e30, 5.0]   # row 2 masked: garbage
    quality[:, 0, 1] = 7.0                      # constant
    mask = np.array([[1, 0], [1, 0], [0, 0], [1, 0]], bool)  # modality 1 never available
    center, scale = _context._standardisation(quality, mask)
    assert_close(center[0], [3.0, 7.0, 0.0])
    assert_close(scale[0], [np.sqrt(8 / 3), 1.0, 1.0])
    np.testing.assert_array_equal(center[1], 0.0)
    np.testing.assert_array_equal(scale[1], 1.0)


def test_the_fit_compiles_once_per_shape(monkeypatch):
    # The optimiser and the weights run inside the jitted fit and fusion: a call to
    # either means a new trace.
    lp, mask, labels, quality, _ = synthetic(np.random.default_rng(6), 40)
    rl.fit_context(lp, mask, labels, quality, rl.default_config())
    traces = []
    for name in ("_minimise", "_weights_one"):
        original = getattr(_context, name)
        monkeypatch.setattr(_context, name, lambda *a, f=original, n=name: (
            traces.append(n), f(*a))[1])
    lp, mask, labels, quality, _ = synthetic(np.random.default_rng(7), 40)
    config = rl.default_config()
    config.update({"context_prior_scale": 3.0, "max_steps": 20, "tolerance": 1e-3,
                   "context_slope_prior_scales": (0.5, 2.0)})
    rl.fit_context(lp, mask & (np.arange(40) % 3 > 0)[:, None], labels, quality, config)
    assert traces == []


def test_bad_calibration_input_is_a_clear_error():
    lp, mask, labels, quality, _ = synthetic(np.random.default_rng(8), 10)
    config = rl.default_config()
    with pytest.raises(ValueError, match=r"fit_context: field 'quality' must be a real array "
                       r"\[N, M, Q\] with \[N, M\] = \[10, 2\]"):
        rl.fit_context(lp, mask, labels, quality[:, :1], config)
    bad = quality.copy()
    bad[3, 1, 0] = np.nan
    with pytest.raises(ValueError, match=r"must be finite .* at index \[3, 1, 0\]"):
        rl.fit_context(lp, mask, labels, bad, config)
    with pytest.raises(ValueError, match=r"at index \[0, 0, 1\]"):
        rl.fit_context(lp, mask, labels, quality.astype(np.float64) * [1, 1e300], config)
    with pytest.raises(ValueError, match="every modality is masked in every calibration"):
        rl.fit_context(lp, np.zeros_like(mask), labels, quality, config)
    with pytest.raises(ValueError, match="fit_context: field 'log_probs'"):
        rl.fit_context(lp - 1.0, mask, labels, quality, config)
    config.context_prior_scale = 0.0
    with pytest.raises(ValueError, match="context_prior_scale must be > 0"):
        rl.fit_context(lp, mask, labels, quality, config)


# --- the fusion model, repeated observations ---------------------------------------------


def test_the_context_model_fuses_with_the_signals_and_needs_them():
    rng = np.random.default_rng(9)
    fusion = rl.Fusion(CONTEXT, random_params(rng))
    lp = jnp.asarray(random_log_probs(rng, (4, 2, K)), jnp.float32)
    mask = jnp.asarray(rng.random((4, 2)) < 0.8)
    quality = jnp.asarray(rng.normal(size=(4, 2, Q)), jnp.float32)
    np.testing.assert_array_equal(fusion.fuse(lp, mask, quality),
                                  rl.fuse_context(fusion.params, lp, quality, mask))
    with pytest.raises(ValueError, match=r"the context-conditioned pool .* pass "
                       r"quality \[\.\.\., M, Q\]"):
        fusion.fuse(lp, mask)
    assert CONTEXT.needs_quality and "context" in rl.registry.names()
    np.testing.assert_array_equal(fusion.weights(quality),
                                  rl.context_weights(fusion.params, quality))
    assert_close(fusion.weights(), rl.positive(fusion.params.raw_bias))  # at the mean


def test_repeated_fusions_weigh_each_observation_by_its_own_signals():
    rng = np.random.default_rng(10)
    params = random_params(rng)
    r = 3
    lp = jnp.asarray(random_log_probs(rng, (r, 2, K)), jnp.float32)
    mask = jnp.asarray(rng.random((r, 2)) < 0.8).at[0, 0].set(True)
    quality = jnp.asarray(rng.normal(size=(r, 2, Q)), jnp.float32)
    repeated = rl.Fusion(CONTEXT, params).repeat(r)
    assert all(getattr(repeated.params, f).shape[0] == r * 2 for f in params._fields)
    pooled = repeated.fuse(lp.reshape(r * 2, K), mask.reshape(-1), quality.reshape(r * 2, Q))
    expected = ji.fuse(lp.reshape(r * 2, K), mask.reshape(-1),
                       rl.context_weights(params, quality).reshape(-1))
    assert_close(pooled, expected, atol=1e-6)


# --- parameters on disk -----------------------------------------------------------------


def _permuted_signals(quality, signals, new_signals, m_order):
    """The caller's [N, M', Q'] quality array for modalities ``m_order`` with signals in the
    order ``new_signals`` (padded to its longest list)."""
    q = max(len(row) for row in new_signals)
    out = np.zeros(quality.shape[:1] + (len(m_order), q), quality.dtype)
    for i, m in enumerate(m_order):
        for j, name in enumerate(new_signals[i]):
            out[:, i, j] = quality[:, m, list(signals[m]).index(name)]
    return out


def test_params_round_trip_in_the_callers_orders(tmp_path, recovery):
    _, (_, _, _, quality, _), params = recovery
    path = rl.save(rl.Fusion(CONTEXT, params, NAMES), tmp_path / "c.json",
                   record={"note": "test"})
    record = json.loads(path.read_text())
    assert record["method"] == "context" and record["quality"] == {
        "speech": ["snr", "distractor"], "gaze": ["confidence"]}
    assert set(record["kernel"]["gaze"]) == {"confidence"}  # no padded column on disk
    weights = rl.context_weights(params, jnp.asarray(quality))
    for names in (NAMES, OutputNames(MODALITIES, INTENTIONS), None):  # the file's order
        same = rl.load(path, names)
        assert same.name == "context" and same.names == NAMES
        assert_close(same.weights(jnp.asarray(quality)), weights)
    m_order = [1, 0]
    new_signals = (("confidence",), ("distractor", "snr"))
    moved = rl.load(path, OutputNames(tuple(MODALITIES[i] for i in m_order), INTENTIONS[::-1],
                                      new_signals))
    caller = _permuted_signals(np.asarray(quality), SIGNALS, new_signals, m_order)
    assert_close(moved.weights(jnp.asarray(caller)), weights[:, m_order])


def test_saving_context_parameters_needs_the_signal_names(tmp_path, recovery):
    params = recovery[2]
    for names, match in (((), "need the quality signals' names"),
                         ((("snr",),), "need the quality signals' names"),
                         ((("snr",), ("confidence",)), "non-zero slope in a column past its 1"),
                         ((("snr", "distractor", "x"), ("confidence",)), "at most Q = 2"),
                         ((("snr", "snr"), ("confidence",)), "distinct signals")):
        with pytest.raises(ValueError, match=match):
            rl.save(rl.Fusion(CONTEXT, params, OutputNames(MODALITIES, INTENTIONS, names)),
                    tmp_path / "c.json")


def test_padding_columns_past_every_modalitys_signals_are_left_out(tmp_path):
    rng = np.random.default_rng(11)
    params = random_params(rng, q=3)
    params = params._replace(kernel=params.kernel.at[:, 2].set(0.0).at[1, 1].set(0.0))
    path = rl.save(rl.Fusion(CONTEXT, params, NAMES), tmp_path / "c.json")
    loaded = rl.load(path, OutputNames(MODALITIES, INTENTIONS)).params
    assert loaded.kernel.shape == (2, 2)
    quality = jnp.asarray(rng.normal(size=(7, 2, 3)), jnp.float32).at[:, :, 2].set(0.0)
    assert_close(rl.context_weights(loaded, quality[..., :2]),
                 rl.context_weights(params, quality.at[:, 1, 1].set(0.0)))


@pytest.mark.parametrize("change, match", [
    (lambda r: r | {"method": "contextual"}, "\"method\" one of"),
    (lambda r: r | {"kernel": r["kernel"] | {"speech": {"snr": 1.0}}},
     r"\"kernel\"\['speech'\]: expected an object with keys \['snr', 'distractor'\]"),
    (lambda r: r | {"quality": r["quality"] | {"speech": ["snr"]}},
     r"\"quality\"\['speech'\] must name \['snr', 'distractor'\]"),
    (lambda r: r | {"scale": r["scale"] | {"gaze": {"confidence": float("inf")}}},
     r"\"scale\"\['gaze'\]\['confidence'\] must be finite and > 0, got inf"),
    (lambda r: r | {"scale": r["scale"] | {"gaze": {"confidence": 0.0}}},
     r"\"scale\"\['gaze'\]\['confidence'\] must be finite and > 0"),
    (lambda r: r | {"bias": r["bias"] | {"gaze": float("nan")}},
     r"\"bias\"\['gaze'\] must be finite"),
    (lambda r: {k: v for k, v in r.items() if k != "center"}, "malformed context parameters"),
])
def test_bad_context_files_name_the_file_and_entry(tmp_path, recovery, change, match):
    path = rl.save(rl.Fusion(CONTEXT, recovery[2], NAMES), tmp_path / "c.json")
    path.write_text(json.dumps(change(json.loads(path.read_text()))))
    with pytest.raises(ValueError, match=match) as e:
        rl.load(path, NAMES)
    assert str(e.value).startswith(f"{path}: ")


def test_cross_validation_keeps_slopes_only_where_held_out_examples_support_them():
    """Signals that matter get a loose slope prior; pure-noise signals a tight one (the
    static pool), each chosen on held-out folds of the calibration split alone."""
    lp, mask, labels, quality, _ = synthetic(np.random.default_rng(7), 1500)
    config = rl.default_config()
    selection = rl.select_slope_prior(lp, mask, labels, quality, config)
    scores = selection.held_out_nll
    assert list(scores) == ["iop"] + [f"{s:g}" for s in config.context_slope_prior_scales]
    assert selection.chosen is not None and selection.chosen >= 0.3, scores
    assert f"{selection.chosen:g}" == min(scores, key=scores.get)
    noise = np.random.default_rng(8).normal(size=quality.shape).astype(np.float32)
    noisy = rl.select_slope_prior(lp, mask, labels, noise, config)
    assert noisy.chosen is None or noisy.chosen <= 0.1, noisy.held_out_nll
    with pytest.raises(ValueError, match="folds must be an integer"):
        config.folds = 1
        rl.select_slope_prior(lp, mask, labels, quality, config)
