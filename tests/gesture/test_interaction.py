"""The mixture of interaction primitives on generated demonstrations, against references."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.stats
from scipy.special import logsumexp

from jaxintent import cli, gesture
from jaxintent.arm import kinematics
from jaxintent.data.types import Episodes, Reaches
from jaxintent.gesture import promp
from jaxintent.modality import UNAVAILABLE
from jaxintent.world import reaching
from tests.helpers import assert_close, count_traces, smoke_gesture


@pytest.fixture(scope="module")
def setup():
    return smoke_gesture(5)


def _end_point_H(params):
    """Dense numpy H of the wrist at phase 1, built independently of the library."""
    c, h = np.asarray(params.centers, np.float64), float(params.width)
    act = np.exp(-0.5 * ((1.0 - c) / h) ** 2)
    phi = act / act.sum()
    b = len(c)
    H = np.zeros((3, params.mean.shape[1]))
    for d in range(3):
        H[d, d * b:(d + 1) * b] = phi
    return H


def test_log_likelihoods_match_scipy(setup):
    _, _, _, test, params = setup
    H = _end_point_H(params)
    mean, cov = np.asarray(params.mean, np.float64), np.asarray(params.cov, np.float64)
    noise = np.asarray(params.noise_cov, np.float64)
    for x in test.human[:4]:
        y = x[-1]
        ll = np.array([scipy.stats.multivariate_normal(H @ m, H @ s @ H.T + noise).logpdf(y)
                       for m, s in zip(mean, cov, strict=True)])
        expected = np.asarray(params.log_prior) + ll
        expected -= logsumexp(expected)
        got = gesture.predict_log_proba(params, x)
        assert_close(got, expected, rtol=1e-4, atol=1e-3)
        assert_close(logsumexp(np.asarray(got, np.float64)), 0.0, atol=1e-5)


def test_classification_far_above_chance(setup):
    scenario, _, _, test, params = setup
    log_probs = np.stack([gesture.predict_log_proba(params, x) for x in test.human])
    accuracy = np.mean(log_probs.argmax(1) == test.labels)
    assert accuracy > 3 / scenario.num_intentions  # chance is 1/9


def test_predictions_compile_once_for_any_trajectory_length(setup):
    _, _, _, test, params = setup
    gesture.predict_log_proba(params, test.human[0])
    with count_traces("end_point_log_proba") as traced:
        for x in test.human[1:6]:  # lengths differ; only the last point is traced
            gesture.predict_log_proba(params, x)
    assert traced == []


def test_conditioning_matches_dense_float64_posterior(setup):
    _, _, _, test, params = setup
    H = _end_point_H(params)
    k, y = 3, test.human[15][-1]
    mean, cov = np.asarray(params.mean[k], np.float64), np.asarray(params.cov[k], np.float64)
    gain = cov @ H.T @ np.linalg.inv(H @ cov @ H.T + np.asarray(params.noise_cov))
    w_mean = mean + gain @ (y - H @ mean)
    w_cov = cov - gain @ H @ cov
    b = params.centers.shape[0]
    z = np.asarray(params.phase, np.float64)
    act = np.exp(-0.5 * ((z[:, None] - np.asarray(params.centers)[None, :])
                         / float(params.width)) ** 2)
    phi = act / act.sum(1, keepdims=True)
    psi = np.kron(np.eye(7), phi)          # [7 T, 7 B], dof-major rows
    robot = slice(3 * b, None)
    expected_mean = (psi @ w_mean[robot]).reshape(7, -1).T
    full_cov = psi @ w_cov[robot, robot] @ psi.T
    t = len(z)
    expected_cov = np.stack([full_cov[i::t, i::t] for i in range(t)])
    got_mean, got_cov = gesture.condition_on_end_point(params, jnp.asarray(k),
                                                       jnp.asarray(y, jnp.float32))
    assert got_mean.shape == (t, 7) and got_cov.shape == (t, 7, 7)
    assert_close(got_mean, expected_mean, rtol=1e-3, atol=1e-3)
    assert_close(got_cov, expected_cov, rtol=1e-2, atol=1e-4)


def test_batched_conditioning_equals_single_calls(setup):
    _, _, _, test, params = setup
    ks = jnp.asarray(test.labels[::5])
    ys = jnp.asarray(np.stack([x[-1] for x in test.human[::5]]), jnp.float32)
    means = jax.jit(jax.vmap(lambda k, y: gesture.condition_on_end_point(params, k, y)[0]))(
        ks, ys)
    for i in (0, len(ks) - 1):
        assert_close(means[i], gesture.condition_on_end_point(params, ks[i], ys[i])[0],
                     rtol=1e-4, atol=1e-5)


def test_conditioning_pulls_the_end_effector_to_the_handover_point(setup):
    scenario, config, _, test, params = setup
    ends = np.stack([x[-1] for x in test.human])
    means, _ = jax.vmap(gesture.condition_on_end_point, in_axes=(None, 0, 0))(
        params, jnp.asarray(test.labels), jnp.asarray(ends, jnp.float32))

    def tool(q):
        return kinematics.forward_kinematics(q, scenario.robot_base, scenario.robot_yaw)[0]

    conditioned = np.asarray(jax.vmap(tool)(means[:, -1]))
    prior_end = jnp.stack([  # the unconditioned mean's last joint configuration
        promp.trajectory_distribution(gesture.robot_primitive(params, k),
                                      params.phase[-1:])[0][0]
        for k in range(scenario.num_intentions)])
    unconditioned = np.asarray(jax.vmap(tool)(prior_end[test.labels]))
    target = np.stack([reaching.handover_point(scenario, config.world.gesture, e)
                       for e in ends])
    err_conditioned = np.linalg.norm(conditioned - target, axis=1)
    err_unconditioned = np.linalg.norm(unconditioned - target, axis=1)
    assert err_conditioned.mean() < 0.5 * err_unconditioned.mean()
    assert np.mean(err_conditioned < err_unconditioned) > 0.8


def test_predict_episodes_marks_unusable_gestures_unavailable(setup):
    scenario, config, _, test, params = setup
    human = list(test.human[:4])
    human[1] = np.where(np.arange(len(human[1]))[:, None] == 3, np.nan, human[1])
    human[2] = human[2][:5]
    episodes = Episodes(labels=test.labels[:4], speech=None, gaze=None, objects=None,
                        gesture=Reaches(human=tuple(human), robot=None,
                                        labels=test.labels[:4]))
    log_probs, available = gesture.predict_episodes(params, episodes, scenario, config.gesture)
    np.testing.assert_array_equal(available, [True, False, False, True])
    # The project's one rule (jaxintent.modality): an unavailable row is all UNAVAILABLE.
    np.testing.assert_array_equal(log_probs[1:3], np.full((2, scenario.num_intentions),
                                                          UNAVAILABLE, np.float32))
    assert log_probs.dtype == jnp.float32 and available.dtype == bool
    for i in (0, 3):
        assert_close(log_probs[i], gesture.predict_log_proba(params, human[i]), atol=1e-6)
    bad = dataclasses.replace(episodes, gesture=dataclasses.replace(
        episodes.gesture, human=(np.zeros((30, 2)),) + tuple(human[1:])))
    with pytest.raises(ValueError, match=r"episodes.gesture.human\[0\]: expected an array"):
        gesture.predict_episodes(params, bad, scenario, config.gesture)


def test_modality_fits_alike_and_checkpoints_round_trip(setup, tmp_path):
    scenario, config, demos, _, params = setup
    fitted = gesture.MODALITY.fit(demos, scenario, config.gesture, key=jax.random.key(0))
    for got, want in zip(fitted, params, strict=True):  # closed form: the key changes nothing
        np.testing.assert_array_equal(np.asarray(got), np.asarray(want))
    path = gesture.MODALITY.save(params, tmp_path / "gesture.npz")
    loaded = gesture.MODALITY.load(path)
    assert isinstance(loaded, gesture.MoIPParams)
    for got, want in zip(loaded, params, strict=True):
        assert np.asarray(got).dtype == np.asarray(want).dtype
        np.testing.assert_array_equal(np.asarray(got), np.asarray(want))


def test_modality_load_rejects_other_files(tmp_path):
    text = tmp_path / "notes.npz"
    text.write_text("not a checkpoint")
    with pytest.raises(ValueError, match="notes.npz"):
        gesture.MODALITY.load(text)
    other = tmp_path / "other.npz"
    np.savez(other, format=np.asarray("jaxintent.gaze.SVMParams/1"), mean=np.zeros(3))
    with pytest.raises(ValueError, match=r"other\.npz: not a 'jaxintent.gesture.MoIPParams/2'"):
        gesture.MODALITY.load(other)
    with pytest.raises(ValueError, match="missing.npz"):
        gesture.MODALITY.load(tmp_path / "missing.npz")


def test_priors_uniform_or_class_frequencies(setup):
    scenario, config, demos, _, _ = setup
    keep = np.flatnonzero((demos.labels != 0) | (np.arange(len(demos.labels)) % 3 == 0))
    subset = Reaches(human=tuple(demos.human[i] for i in keep),
                     robot=tuple(demos.robot[i] for i in keep), labels=demos.labels[keep])
    frequency = config.gesture.copy_and_resolve_references()
    frequency.prior = "frequency"
    params = gesture.fit(subset, scenario, frequency)
    counts = np.bincount(subset.labels)
    assert_close(params.log_prior, np.log(counts / counts.sum()), atol=1e-6)
    uniform = gesture.fit(subset, scenario, config.gesture)
    assert_close(uniform.log_prior, np.full(9, -np.log(9)), atol=1e-6)


@pytest.mark.parametrize("change, match", [
    (lambda r: dataclasses.replace(r, robot=None), "needs robot demonstrations"),
    (lambda r: dataclasses.replace(r, labels=np.where(r.labels == 4, 5, r.labels)),
     r"gesture\.fit: the recordings do not cover the scenario: no gesture demonstrations "
     r"\(reach/ and robot/ files\) of \['bowl'\]\. .* Drop these intentions from the scenario"),
    (lambda r: dataclasses.replace(r, labels=r.labels + 1), r"must lie in \[0, 9\)"),
    (lambda r: dataclasses.replace(r, human=r.human[:-1]), "must be as many"),
    (lambda r: dataclasses.replace(r, human=(r.human[0][:, :2],) + r.human[1:]),
     r"reaches.human\[0\]: expected an array \[T, 3\]"),
    (lambda r: dataclasses.replace(r, robot=r.robot[:7] + (r.robot[7][:4],) + r.robot[8:]),
     r"reaches.robot\[7\]: has 4 samples"),
    (lambda r: dataclasses.replace(r, human=r.human[:2] + (r.human[2] * np.nan,)
                                   + r.human[3:]), r"reaches.human\[2\]: holds NaN"),
])
def test_fit_rejects_bad_demonstrations(setup, change, match):
    scenario, config, demos, _, _ = setup
    with pytest.raises(ValueError, match=match):
        gesture.fit(change(demos), scenario, config.gesture)


def test_predict_log_proba_rejects_bad_trajectories(setup):
    _, _, _, test, params = setup
    with pytest.raises(ValueError, match=r"human_trajectory: expected an array \[T, 3\]"):
        gesture.predict_log_proba(params, test.human[0][:, :2])
    with pytest.raises(ValueError, match="human_trajectory: holds NaN"):
        gesture.predict_log_proba(params, test.human[0] * np.nan)
    with pytest.raises(ValueError, match="fewer than the 12"):
        gesture.predict_log_proba(params, test.human[0][:3], min_samples=12)


def test_plot_and_cli(tmp_path, capsys):
    out = tmp_path / "fig.png"
    assert cli.main(["gesture", "plot", "--config", "smoke", "--out", str(out),
                     "--intention", "stand_up"]) == 0
    assert out.stat().st_size > 10_000
    assert cli.main(["gesture", "evaluate", "--config", "smoke", "--json"]) == 0
    assert '"accuracy"' in capsys.readouterr().out
    assert cli.main(["gesture", "evaluate", "--config", "smoke", "--set", "gesture.bases=3"]) == 1
    assert "no field 'bases'" in capsys.readouterr().err


# --- EM on unlabelled demonstrations ----------------------------------------------------


def test_em_recovers_a_well_separated_mixture():
    rng = np.random.default_rng(3)
    means = np.array([[0.0, 0.0, 0.0], [4.0, 0.0, 0.0], [0.0, 4.0, 1.0]])
    sizes = np.array([60, 40, 20])
    labels = np.repeat(np.arange(3), sizes)
    x = means[labels] + rng.normal(0, 0.5, (sizes.sum(), 3))
    # Start from a poor hard assignment: every point to a random component.
    start = jax.nn.one_hot(rng.integers(3, size=len(x)), 3)
    start = 0.5 * start + 0.5 * jax.nn.one_hot(labels, 3)  # but not hopeless
    log_prior, mean, cov, _, history = gesture.em(jnp.asarray(x, jnp.float32), start, 1e-6,
                                                  iterations=30)
    order = np.argsort(np.asarray(mean)[:, 0] + 10 * np.asarray(mean)[:, 1])
    assert_close(np.asarray(mean)[order], means, atol=0.2)
    assert_close(np.exp(np.asarray(log_prior))[order], sizes / sizes.sum(), atol=0.02)
    assert_close(np.asarray(cov)[order], np.broadcast_to(0.25 * np.eye(3), (3, 3, 3)),
                 atol=0.12)
    # EM never lowers the likelihood (up to float32 rounding of a sum over 120 points).
    assert np.all(np.diff(np.asarray(history)) >= -1e-3)


def test_em_from_the_labelled_fit_only_raises_its_likelihood(setup):
    scenario, config, demos, _, labelled = setup
    params, history = gesture.fit_em(demos, scenario, config.gesture,
                                     key=jax.random.PRNGKey(0), init="labels", iterations=5)
    history = np.asarray(history)
    # history[0] is the labelled fit's mixture (uniform π replaced by class frequencies).
    assert_close(params.mean.shape, labelled.mean.shape)
    assert np.all(np.isfinite(history)) and np.all(np.diff(history) >= -1e-3 * abs(history[0]))
    assert np.all(np.isfinite(np.asarray(params.cov)))
    assert_close(np.exp(np.asarray(params.log_prior)).sum(), 1.0, atol=1e-5)
    # The components stay usable by the robot: conditioning gives finite trajectories.
    mean, _ = gesture.condition_on_end_point(params, 0, demos.human[0][-1])
    assert np.all(np.isfinite(np.asarray(mean)))


def test_em_from_random_starts_is_deterministic_by_key(setup):
    scenario, config, demos, _, _ = setup
    a, ha = gesture.fit_em(demos, scenario, config.gesture, key=jax.random.PRNGKey(1),
                           iterations=3)
    b, hb = gesture.fit_em(demos, scenario, config.gesture, key=jax.random.PRNGKey(1),
                           iterations=3)
    np.testing.assert_array_equal(np.asarray(a.mean), np.asarray(b.mean))
    np.testing.assert_array_equal(np.asarray(ha), np.asarray(hb))
    with pytest.raises(ValueError, match="num_components must lie in"):
        gesture.fit_em(demos, scenario, config.gesture, key=jax.random.PRNGKey(1),
                       num_components=0)
    with pytest.raises(ValueError, match="init must be"):
        gesture.fit_em(demos, scenario, config.gesture, key=jax.random.PRNGKey(1), init="x")
