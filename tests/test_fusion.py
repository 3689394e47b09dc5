"""Fusion against a float64 numpy reference, and the algebra of the opinion pool."""

import re

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import jaxintent as ji
from jaxintent import validation
from tests.helpers import assert_close, count_traces

K = 9


def reference_fuse(log_probs, mask=None, weights=None):
    """The opinion pool written out in float64 numpy, term by term."""
    lp = np.maximum(np.asarray(log_probs, np.float64), np.log(ji.PROBABILITY_FLOOR))
    m = lp.shape[-2]
    mask = np.ones(lp.shape[:-1], bool) if mask is None else np.asarray(mask)
    w = np.ones(m) if weights is None else np.asarray(weights, np.float64)
    w = np.broadcast_to(w, lp.shape[:-1])
    logits = np.zeros(lp.shape[:-2] + lp.shape[-1:])
    for i in range(m):
        logits += np.where(mask[..., i, None], w[..., i, None] * lp[..., i, :], 0.0)
    logits -= logits.max(-1, keepdims=True)
    return logits - np.log(np.exp(logits).sum(-1, keepdims=True))


def random_log_probs(rng, shape, concentration=0.5):
    return np.log(rng.dirichlet(np.full(shape[-1], concentration), size=shape[:-1]))


def test_fuse_matches_reference_with_masks_and_weights():
    rng = np.random.default_rng(0)
    lp = random_log_probs(rng, (64, 4, K)).astype(np.float32)
    mask = rng.random((64, 4)) < 0.7
    for weights in (None, rng.uniform(0, 2, 4), rng.uniform(0, 2, (64, 4))):
        w = None if weights is None else jnp.asarray(weights, jnp.float32)
        got = ji.fuse(jnp.asarray(lp), jnp.asarray(mask), w)
        assert_close(got, reference_fuse(lp, mask, weights), rtol=1e-5, atol=2e-5)


def test_fuse_result_is_normalised_and_works_under_jit_and_vmap():
    rng = np.random.default_rng(1)
    lp = jnp.asarray(random_log_probs(rng, (5, 3, 4, K)), jnp.float32)
    direct = ji.fuse(lp)
    jitted = jax.jit(ji.fuse)(lp)
    vmapped = jax.vmap(jax.vmap(ji.fuse))(lp)
    assert direct.shape == (5, 3, K)
    assert_close(jnp.exp(direct).sum(-1), np.ones((5, 3)), rtol=1e-6)
    assert_close(jitted, direct, atol=1e-6)
    assert_close(vmapped, direct, atol=1e-6)


def test_all_masked_gives_the_prior():
    lp = jnp.log(jnp.asarray([[0.9, 0.1], [0.8, 0.2]]))
    none = jnp.zeros(2, bool)
    assert_close(jnp.exp(ji.fuse(lp, none)), [0.5, 0.5])
    prior = jnp.log(jnp.asarray([0.3, 0.7]))
    assert_close(jnp.exp(ji.fuse(lp, none, log_prior=prior)), [0.3, 0.7], rtol=1e-6)


def test_zero_probabilities_and_total_conflict_stay_finite():
    lp = jnp.log(jnp.asarray([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]))
    fused = ji.fuse(lp)
    assert jnp.all(jnp.isfinite(fused))
    # Each modality rules out the other's choice: the floor makes them cancel exactly.
    assert_close(jnp.exp(fused)[:2], [0.5, 0.5], atol=1e-6)
    grad = jax.grad(lambda x: ji.fuse(x)[0])(lp)
    assert jnp.all(jnp.isfinite(grad))


def test_gradients_are_finite_and_match_finite_differences():
    rng = np.random.default_rng(2)
    lp = jnp.asarray(random_log_probs(rng, (4, K)), jnp.float32)
    w0 = jnp.asarray([0.5, 1.0, 1.5, 2.0])
    label = 3

    def loss(w):
        return -ji.fuse(lp, weights=w)[label]

    g = jax.grad(loss)(w0)
    assert jnp.all(jnp.isfinite(g))
    eps = 1e-3
    for m in range(4):
        e = jnp.zeros(4).at[m].set(eps)
        fd = (loss(w0 + e) - loss(w0 - e)) / (2 * eps)
        assert_close(g[m], fd, rtol=2e-2, atol=2e-3)


# --- the algebra of the pool (hypothesis) --------------------------------------------

def distributions(m, k=4):
    """m strictly positive distributions over k intentions, as float64 log-probabilities."""
    return hnp.arrays(np.float64, (m, k), elements=st.floats(0.01, 1.0)).map(
        lambda a: np.log(a / a.sum(-1, keepdims=True)))


@settings(max_examples=50, deadline=None)
@given(distributions(3), st.permutations(range(3)))
def test_commutative_over_modalities(lp, perm):
    assert_close(ji.fuse(jnp.asarray(lp, jnp.float32)),
                 ji.fuse(jnp.asarray(lp[list(perm)], jnp.float32)), atol=1e-6)


@settings(max_examples=50, deadline=None)
@given(distributions(2))
def test_uniform_is_the_identity(lp):
    uniform = np.full((1, lp.shape[-1]), -np.log(lp.shape[-1]))
    with_uniform = np.concatenate([lp, uniform])
    assert_close(ji.fuse(jnp.asarray(with_uniform, jnp.float32)),
                 ji.fuse(jnp.asarray(lp, jnp.float32)), atol=1e-6)


@settings(max_examples=50, deadline=None)
@given(distributions(1))
def test_reinforcement_fusing_with_itself_lowers_entropy(lp):
    p = np.exp(lp[0])
    twice = ji.fuse(jnp.asarray(np.concatenate([lp, lp]), jnp.float32))
    h_single = float(ji.metrics.entropy(jnp.asarray(lp[0], jnp.float32)))
    h_twice = float(ji.metrics.entropy(twice))
    if np.ptp(p) < 1e-3:  # uniform over its support: nothing to reinforce
        assert h_twice == pytest.approx(h_single, abs=1e-4)
    else:
        assert h_twice < h_single


def test_mitigation_more_certain_decides_and_result_is_less_certain():
    certain = np.array([0.85, 0.05, 0.05, 0.05])
    vague = np.array([0.1, 0.4, 0.25, 0.25])
    lp = jnp.log(jnp.asarray(np.stack([certain, vague]), jnp.float32))
    fused = ji.fuse(lp)
    assert int(jnp.argmax(fused)) == 0
    assert float(jnp.exp(fused).max()) < certain.max()
    assert float(ji.metrics.entropy(fused)) > float(ji.metrics.entropy(lp[0]))


@settings(max_examples=50, deadline=None)
@given(distributions(3), st.integers(0, 2))
def test_masked_modality_equals_leaving_it_out(lp, drop):
    keep = [i for i in range(3) if i != drop]
    mask = jnp.asarray([i != drop for i in range(3)])
    assert_close(ji.fuse(jnp.asarray(lp, jnp.float32), mask),
                 ji.fuse(jnp.asarray(lp[keep], jnp.float32)), atol=1e-6)


# --- subsets --------------------------------------------------------------------------

def test_subset_masks_order_and_names():
    names, masks = ji.subset_masks(ji.MODALITIES)
    assert masks.shape == (15, 4) and masks.dtype == bool
    assert names[:4] == (("speech",), ("gesture",), ("gaze",), ("objects",))
    assert names[4] == ("speech", "gesture") and names[-1] == ji.MODALITIES
    sizes = masks.sum(1)
    assert np.all(np.diff(sizes) >= 0)
    assert len({tuple(m) for m in masks}) == 15
    for n, m in zip(names, masks, strict=True):
        assert tuple(np.asarray(ji.MODALITIES)[m]) == n
    with pytest.raises(ValueError, match="distinct"):
        ji.subset_masks(["speech", "speech"])


def test_fuse_subsets_matches_fuse_per_subset_and_does_not_retrace():
    rng = np.random.default_rng(3)
    lp = jnp.asarray(random_log_probs(rng, (32, 4, K)), jnp.float32)
    avail = jnp.asarray(rng.random((32, 4)) < 0.8)
    _, masks = ji.subset_masks(ji.MODALITIES)
    out = ji.fuse_subsets(lp, avail)
    assert out.shape == (15, 32, K)
    for s, m in enumerate(masks):
        assert_close(out[s], reference_fuse(lp, np.asarray(avail) & m), rtol=1e-5, atol=2e-5)
    with count_traces("_fuse_subsets") as traced:
        ji.fuse_subsets(lp + 0.0, avail)
        ji.fuse_subsets(jnp.asarray(random_log_probs(rng, (32, 4, K)), jnp.float32), avail)
    assert traced == []
    with count_traces("_fuse_subsets") as new_shape:  # the name counted is the jitted one
        ji.fuse_subsets(lp[:31], avail[:31])
    assert new_shape == ["_fuse_subsets"]


def test_masked_nan_rows_do_not_poison_values_or_weight_gradients():
    lp = jnp.log(jnp.asarray([[0.7, 0.3], [0.5, 0.5]])).at[1].set(jnp.nan)
    mask = jnp.asarray([True, False])
    w = jnp.asarray([1.0, 1.0])
    assert_close(jnp.exp(ji.fuse(lp, mask, w)), [0.7, 0.3], rtol=1e-6)
    grad = jax.grad(lambda w: ji.fuse(lp, mask, w)[0])(w)
    assert jnp.all(jnp.isfinite(grad)) and float(grad[1]) == 0.0
    assert jnp.all(jnp.isfinite(ji.fuse_subsets(lp[None], mask[None], w)))


@pytest.mark.parametrize("implementation", [None, "contraction", "sums", "intention_major"])
def test_fuse_subsets_implementations_agree(implementation):
    rng = np.random.default_rng(4)
    lp = jnp.asarray(random_log_probs(rng, (16, 4, K)), jnp.float32)
    avail = jnp.asarray(rng.random((16, 4)) < 0.8)
    w = jnp.asarray([0.5, 1.0, 2.0, 0.0])
    _, masks = ji.subset_masks(ji.MODALITIES)
    out = ji.fuse_subsets(lp, avail, w, implementation=implementation)
    for s, m in enumerate(masks):
        assert_close(out[s], reference_fuse(lp, np.asarray(avail) & m, np.asarray(w)),
                     rtol=1e-5, atol=2e-5)
    with pytest.raises(ValueError, match="implementation"):
        ji.fuse_subsets(lp, implementation="magic")


# --- the API fails loudly: shapes always, values in the checking mode ----------------

Z = np.zeros


@pytest.mark.parametrize(("call", "message"), [
    (lambda: ji.fuse(Z(9)), "fuse: log_probs must be [..., M, K] (at least 2-D), got shape (9,)"),
    (lambda: ji.fuse(Z((3, 9)), Z(4, bool)),
     "fuse: mask has M = 4 modalities, log_probs has M = 3 (mask shape (4,), log_probs shape "
     "(3, 9))"),
    (lambda: ji.fuse(Z((5, 3, 9)), Z((4, 3), bool)),
     "fuse: mask must be [..., M] with leading axes that broadcast against log_probs' leading "
     "axes (5,), got shape (4, 3)"),
    (lambda: ji.fuse(Z((3, 9)), Z((5, 3), bool)),
     "fuse: mask must be [..., M] with at most 1 axes, one less than log_probs (3, 9), got "
     "shape (5, 3)"),
    (lambda: ji.fuse(Z((3, 9)), weights=Z(2)),
     "fuse: weights has M = 2 modalities, log_probs has M = 3"),
    (lambda: ji.fuse(Z((3, 9)), log_prior=Z(3)),
     "fuse: log_prior has K = 3 intentions, log_probs has K = 9"),
    (lambda: ji.fuse_subsets(Z((5, 3, 9)), Z((5, 4), bool)),
     "fuse_subsets: mask has M = 4 modalities, log_probs has M = 3 (mask shape (5, 4), "
     "log_probs shape (5, 3, 9))"),
    (lambda: ji.fuse_subsets(Z((3, 9))),
     "fuse_subsets: log_probs must be [N, M, K] (3-D), got shape (3, 9)"),
    (lambda: ji.fuse_subsets(Z((5, 0, 9))),
     "fuse_subsets: log_probs must have M ≥ 1 modalities and K ≥ 1 intentions, got shape "
     "(5, 0, 9)"),
])
def test_shapes_that_do_not_fit_are_named(call, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        call()


def test_shapes_are_checked_when_traced_too():
    with pytest.raises(ValueError, match=re.escape("fuse: log_probs must be [..., M, K]")):
        jax.jit(ji.fuse)(jnp.zeros(9))
    with pytest.raises(ValueError, match=re.escape("fuse_subsets: mask has M = 4 modalities")):
        jax.jit(ji.fuse_subsets)(jnp.zeros((5, 3, 9)), jnp.zeros((5, 4), bool))


PROBABILITIES = np.array([[0.6, 0.4], [0.5, 0.5]], np.float32)
LOOK_LIKE = ("fuse: log_probs look like probabilities, not log-probabilities: row 0 has "
             "entries in [0, 1] summing to 1 (their exponentials sum to 3.314); pass "
             "jnp.log(probabilities)")


def test_the_checking_mode_refuses_probabilities_nan_and_bad_weights():
    p = jnp.asarray(PROBABILITIES)
    assert not validation.checks_enabled()
    ji.fuse(p)   # off: wrong in silence, as before (nothing checked, nothing staged)
    with ji.checks():
        assert validation.checks_enabled()
        with pytest.raises(ValueError, match=re.escape(LOOK_LIKE)):
            ji.fuse(p)
        with pytest.raises(ValueError, match=re.escape("fuse_subsets: log_probs look like")):
            ji.fuse_subsets(p[None])
        lp = jnp.log(p)
        ji.fuse(lp)
        ji.fuse(lp - 3.0)  # unnormalised log-probabilities are fine
        ji.fuse(lp.at[1, 0].set(jnp.nan), jnp.asarray([True, False]))  # masked: anything
        ji.fuse(p, jnp.asarray([False, False]))
        with pytest.raises(ValueError, match=re.escape("fuse: log_probs: NaN at (1, 0) in an "
                                                       "available row")):
            ji.fuse(lp.at[1, 0].set(jnp.nan), jnp.asarray([True, True]))
        with pytest.raises(ValueError, match=re.escape("fuse: log_probs: +inf at (0, 1)")):
            ji.fuse(lp.at[0, 1].set(jnp.inf))
        with pytest.raises(ValueError, match=re.escape("fuse: weights must be finite and ≥ 0; "
                                                       "-1 at 1")):
            ji.fuse(lp, weights=jnp.asarray([1.0, -1.0]))
        with ji.checks(False):
            ji.fuse(p)
        assert validation.checks_enabled()
    assert not validation.checks_enabled()
    ji.checks(True)   # a switch as well as a context manager
    try:
        assert validation.checks_enabled()
    finally:
        ji.checks(False)


def test_the_checking_mode_works_inside_jit_and_stages_nothing_when_off():
    p = jnp.asarray(PROBABILITIES)
    off = jax.make_jaxpr(lambda x: ji.fuse(x))(p)
    assert "debug_callback" not in str(off)
    with ji.checks():
        assert "debug_callback" in str(jax.make_jaxpr(lambda x: ji.fuse(x))(p))
        with pytest.raises(jax.errors.JaxRuntimeError, match=re.escape(LOOK_LIKE)):
            jax.block_until_ready(jax.jit(lambda x: ji.fuse(x))(p))
        with pytest.raises(jax.errors.JaxRuntimeError, match="fuse_subsets: log_probs look"):
            jax.block_until_ready(jax.jit(lambda x: ji.fuse_subsets(x))(p[None]))
        lp = jnp.log(p)
        assert_close(jax.jit(lambda x: ji.fuse(x))(lp), ji.fuse(lp))
