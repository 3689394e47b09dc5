"""evaluate_subsets against fuse_subsets + jaxintent.metrics, chunk by chunk."""

import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxintent as ji
from jaxintent import _evaluate_subsets, metrics
from tests.helpers import assert_close, count_traces, load_benchmark

K = 9
M = 4
S = 2**M - 1


def problem(n, seed=0, *, masked_rows=True):
    """[N, M, K] log-probabilities, [N] labels and an [N, M] mask with whole rows off."""
    rng = np.random.default_rng(seed)
    lp = np.log(rng.dirichlet(np.full(K, 0.5), size=(n, M))).astype(np.float32)
    labels = rng.integers(0, K, n).astype(np.int32)
    mask = rng.random((n, M)) < 0.7
    if masked_rows:
        mask[::5] = False  # every subset of these rows fuses to the uniform distribution
    return jnp.asarray(lp), jnp.asarray(labels), jnp.asarray(mask)


@jax.jit
def reference(fused, labels):
    """Every measure of each subset's [N, K] fused log-probabilities by jaxintent.metrics."""
    def one(lp):
        h, sd = metrics.entropy(lp), metrics.score_difference(lp)
        conf, acc, count = metrics.calibration_bins(lp, labels)
        return {"accuracy": metrics.accuracy(lp, labels), "nll": metrics.nll(lp, labels),
                "brier": metrics.brier(lp, labels), "ece": metrics.ece(lp, labels),
                "entropy_mean": jnp.mean(h), "entropy_var": jnp.var(h),
                "score_difference_mean": jnp.mean(sd), "score_difference_var": jnp.var(sd),
                "bin_count": count, "bin_confidence_sum": conf * count,
                "bin_correct_sum": acc * count, "aurc": metrics.aurc(lp, labels),
                "max_probability": metrics.max_probability(lp),
                "correct": metrics.correct(lp, labels)}
    return jax.vmap(one)(fused)


def aurc_from_per_example(confidence, correct):
    """metrics.aurc's formula (stable sort, most confident first) in numpy."""
    order = np.argsort(-confidence, kind="stable")
    errors = (~correct[order]).astype(np.float64)
    return np.mean(np.cumsum(errors) / np.arange(1, len(errors) + 1))


def assert_matches(result, expected, n):
    assert int(result.count) == n
    for name in ("accuracy", "nll", "brier", "ece", "entropy_mean", "entropy_var",
                 "score_difference_mean", "score_difference_var", "bin_confidence_sum"):
        value = getattr(result, name)
        assert value.shape == expected[name].shape, name
        assert_close(value, expected[name], rtol=1e-5, atol=2e-6, err_msg=name)
    np.testing.assert_array_equal(result.bin_count, expected["bin_count"])
    np.testing.assert_array_equal(result.bin_correct_sum, np.rint(expected["bin_correct_sum"]))
    assert_close(result.max_probability, expected["max_probability"], rtol=1e-6, atol=0)
    np.testing.assert_array_equal(result.correct, expected["correct"])
    per_example = [aurc_from_per_example(np.asarray(c), np.asarray(h))
                   for c, h in zip(result.max_probability, result.correct, strict=True)]
    assert_close(np.asarray(per_example, np.float32), expected["aurc"], rtol=1e-5, atol=1e-6)
    assert_close(result.aurc(), expected["aurc"], rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize(("n", "chunk", "with_mask", "with_weights"), [
    (40, 16, True, False),   # uneven last chunk, whole rows masked
    (40, 16, True, True),    # [M] weights
    (40, 8, False, False),   # N a multiple of the chunk, no mask
    (40, 64, True, True),    # chunk ≥ N: one step
    (1, 4, True, False),     # N = 1
])
def test_matches_fuse_subsets_and_metrics(n, chunk, with_mask, with_weights):
    lp, labels, mask = problem(n, seed=n)
    mask = mask if with_mask else None
    weights = jnp.asarray([0.5, 1.0, 2.0, 0.0]) if with_weights else None
    result = ji.evaluate_subsets(lp, labels, mask, weights, chunk=chunk)
    assert_matches(result, reference(ji.fuse_subsets(lp, mask, weights), labels), n)


def test_per_subset_weights_match_fuse_with_each_row():
    lp, labels, mask = problem(40, seed=5)
    rng = np.random.default_rng(6)
    weights = jnp.asarray(rng.uniform(0.0, 2.0, (S, M)), jnp.float32)
    _, subsets = ji.subset_masks(ji.MODALITIES)
    fused = jax.jit(jax.vmap(lambda s, w: ji.fuse(lp, mask & s[None, :], w)))(
        jnp.asarray(subsets), weights)
    result = ji.evaluate_subsets(lp, labels, mask, weights, chunk=16)
    assert_matches(result, reference(fused, labels), 40)


def test_a_chunk_measured_in_lanes_matches_the_reference():
    # 1500 rows in chunks of 512: 8 lanes of 64 rows a step, the last chunk overlapping.
    assert _evaluate_subsets._lanes(512) == _evaluate_subsets.CPU_LANES > 1
    assert _evaluate_subsets._lanes(500) == 1  # not divisible: one part
    lp, labels, mask = problem(1500, seed=9)
    weights = jnp.asarray([0.5, 1.0, 2.0, 0.3])
    result = ji.evaluate_subsets(lp, labels, mask, weights, chunk=512)
    assert_matches(result, reference(ji.fuse_subsets(lp, mask, weights), labels), 1500)


def test_one_hot_bins_as_on_gpu_match_the_segment_sum(monkeypatch):
    lp, labels, mask = problem(40, seed=8)
    by_segment_sum = ji.evaluate_subsets(lp, labels, mask, chunk=16)
    monkeypatch.setattr(_evaluate_subsets, "_SEGMENT_SUM_BACKENDS", ())
    # chunk=13 is a shape no other test compiles, so this traces the one-hot path.
    by_one_hot = ji.evaluate_subsets(lp, labels, mask, chunk=13)
    np.testing.assert_array_equal(by_one_hot.bin_count, by_segment_sum.bin_count)
    np.testing.assert_array_equal(by_one_hot.bin_correct_sum, by_segment_sum.bin_correct_sum)
    assert_close(by_one_hot.bin_confidence_sum, by_segment_sum.bin_confidence_sum, rtol=1e-5)
    assert_close(by_one_hot.ece, by_segment_sum.ece, rtol=1e-5, atol=1e-6)


def test_per_example_off_gives_the_same_summaries():
    lp, labels, mask = problem(40, seed=1)
    full = ji.evaluate_subsets(lp, labels, mask, chunk=16)
    lean = ji.evaluate_subsets(lp, labels, mask, chunk=16, per_example=False)
    assert lean.max_probability is None and lean.correct is None
    for name in ("accuracy", "nll", "ece", "entropy_var", "bin_count"):
        np.testing.assert_array_equal(getattr(lean, name), getattr(full, name), err_msg=name)
    with pytest.raises(ValueError, match="per_example=True"):
        lean.aurc()


def test_chunking_does_not_change_the_result():
    lp, labels, mask = problem(40, seed=2)
    by_16 = ji.evaluate_subsets(lp, labels, mask, chunk=16)
    by_1 = ji.evaluate_subsets(lp, labels, mask, chunk=1)
    for name in ("accuracy", "nll", "brier", "ece", "entropy_mean", "entropy_var",
                 "score_difference_var", "bin_confidence_sum"):
        assert_close(getattr(by_1, name), getattr(by_16, name), rtol=1e-5, atol=1e-6,
                     err_msg=name)
    # XLA lays out a chunk's fusion by its size: the last bit may differ.
    assert_close(by_1.max_probability, by_16.max_probability, rtol=1e-6, atol=0)


def test_compiles_once_per_shape_also_inside_jit():
    lp, labels, mask = problem(40, seed=3)
    lp2, labels2, mask2 = problem(40, seed=4)
    first = ji.evaluate_subsets(lp, labels, mask, chunk=16)
    with count_traces("evaluate_subsets") as traced:
        second = ji.evaluate_subsets(lp2, labels2, mask2, chunk=16)
    assert traced == []
    assert not np.array_equal(first.nll, second.nll)

    @jax.jit
    def nll_of_all_subsets(lp, labels, mask):
        return ji.evaluate_subsets(lp, labels, mask, chunk=16, per_example=False).nll

    with count_traces("nll_of_all_subsets") as traced:
        assert_close(nll_of_all_subsets(lp, labels, mask), first.nll, rtol=1e-6, atol=0)
        assert_close(nll_of_all_subsets(lp2, labels2, mask2), second.nll, rtol=1e-6, atol=0)
    assert traced == ["nll_of_all_subsets"]  # once, for both


def test_merged_variance_survives_a_large_mean():
    # Values near 1000 with standard deviation 0.01: a float32 sum of squares cancels
    # every digit of the variance; Chan et al.'s merge of chunk means and M2 keeps it.
    rng = np.random.default_rng(7)
    x = (1000.0 + 0.01 * rng.standard_normal((256, 128))).astype(np.float32)
    zeros = jnp.zeros((1, 1), jnp.int32)
    empty = _evaluate_subsets._Sums(jnp.zeros((), jnp.int32), zeros[0], jnp.zeros((1, 1)),
                                    jnp.zeros((1, 1)), zeros, zeros, jnp.zeros((1, 1)))

    def step(total, row):
        mean = jnp.mean(row)
        chunk = empty._replace(count=jnp.asarray(row.size, jnp.int32), mean=mean.reshape(1, 1),
                               m2=jnp.sum((row - mean) ** 2).reshape(1, 1))
        return _evaluate_subsets._merge(total, chunk), None

    total, _ = jax.jit(lambda x: jax.lax.scan(step, empty, x))(jnp.asarray(x))
    exact = np.var(x.astype(np.float64))
    assert_close(total.m2[0, 0] / total.count, exact, rtol=1e-3, atol=0)
    naive = np.sum(x**2, dtype=np.float32) / x.size - np.mean(x, dtype=np.float32) ** 2
    assert abs(naive - exact) > 10 * exact


def test_rejects_wrong_shapes():
    lp, labels, mask = problem(10)
    with pytest.raises(ValueError, match="labels"):
        ji.evaluate_subsets(lp, labels[:5])
    with pytest.raises(ValueError, match="weights"):
        ji.evaluate_subsets(lp, labels, mask, jnp.ones((10, M)))
    with pytest.raises(ValueError, match="mask"):
        ji.evaluate_subsets(lp, labels, mask[:, :2])
    with pytest.raises(ValueError, match="chunk"):
        ji.evaluate_subsets(lp, labels, chunk=0)


def test_benchmark_table_renders_the_evaluate_subsets_rows(tmp_path):
    # The rows fusion.py writes into its record (its builder's), as benchmarks/table.py
    # lays them out.
    table, rows_py = load_benchmark("table"), load_benchmark("rows")
    rows = [{"n": n, "jax_examples_per_s": 1e6 * k, "numpy_examples_per_s": 5e5,
             "materialising_examples_per_s": 1e5, "ratio_vs_numpy": 2.0 * k,
             "ratio_vs_materialising": 10.0 * k, "fraction_of_copy_bandwidth": 0.031}
            for k, n in enumerate((10**4, 10**5, 10**6), 1)]
    record = {"benchmark": "fusion", "created": "20261216T000000Z", "M": 4, "K": 9,
              "subsets": 15, "rows": [], "evaluate_rows": rows,
              "machine": {"cpu_count": 2, "cpu_model": "Intel(R) Xeon(R) Processor",
                          "jax_backend": "cpu", "gpus": []}}
    (tmp_path / "fusion.json").write_text(json.dumps(rows_py.rebuilt(record)))
    figure = "metrics of 15 subsets without [S, N, K] (`evaluate_subsets`), N=1e6"
    assert table.headline_rows(tmp_path) == [
        ["CPU 2 cores (Intel Xeon)", "fusion", figure, "3M ex/s",
         "numpy (chunked, BLAS): 500k ex/s", "6×", "3.1% of copy bandwidth"],
        ["CPU 2 cores (Intel Xeon)", "fusion", figure, "3M ex/s",
         "`fuse_subsets` + `metrics`: 100k ex/s", "30×", "3.1% of copy bandwidth"]]
    (scaling,) = table.scaling_rows(tmp_path)
    assert scaling[2] == "N=1e4: 1M ex/s (2×), 1e5: 2M ex/s (4×), 1e6: 3M ex/s (6×)"


def test_the_sharded_form_leaves_out_padding_rows_and_checks_its_mesh():
    # One device here; tests/distributed/test_distributed.py runs it over 2 processes x 2 devices.
    from jax.sharding import Mesh

    mesh = Mesh(np.array(jax.devices()[:1]), ("examples",))
    lp, labels, mask = problem(301)
    padded = [jnp.concatenate([x, jnp.flip(x[:19], 0)]) for x in (lp, labels, mask)]
    result = ji.evaluate_subsets_sharded(*padded, mesh=mesh, count=301, chunk=64)
    expected = ji.evaluate_subsets(lp, labels, mask, chunk=64)
    for name, value in expected._asdict().items():
        got = getattr(result, name)
        if name in ("max_probability", "correct"):
            got = got[:, :301]
        assert_close(got, value, rtol=1e-6, atol=1e-6, err_msg=name)
    with pytest.raises(ValueError, match="count = 0"):
        ji.evaluate_subsets_sharded(lp, labels, mask, mesh=mesh, count=0)
