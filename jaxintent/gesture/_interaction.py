"""Mixture of Interaction Primitives (Ewerton et al., Humanoids 2015), in JAX.

Each paired demonstration (human wrist [T, 3], robot joints [T', 7]) is brought to one
phase grid and turned into one joint weight vector ``w = [w_human (3·B); w_robot (7·B)]``
(:mod:`jaxintent.gesture.promp`, dof-major). One Gaussian ``N(μ_k, Σ_k)`` per intention is
fitted by maximum likelihood on the labelled demonstrations (:func:`fit`, the variant of
Trick et al. 2019); :func:`~jaxintent.gesture.fit_em` fits the mixture by EM on
unlabelled ones, as the original method does.

* **Classification** (:func:`end_point_log_proba`) uses the last observed wrist point y:
  under component k, ``y ~ N(H μ_k, H Σ_k Hᵀ + R)`` with ``H = [I_3 ⊗ φ(1)ᵀ, 0]`` (the
  human end point at phase 1) and R the observation noise, so
  ``log p(k | y) = log π_k + log N(y; ·) − logsumexp_j(...)``.
* **Robot response** (:func:`condition_on_end_point`): ``w | y, k`` by Gaussian
  conditioning (:func:`~jaxintent.gesture.conditioning_gain`, the observation-independent
  half of :func:`~jaxintent.gesture.condition_gaussian`), read out as the robot's joint
  trajectory over phase.
"""

from __future__ import annotations

from pathlib import Path
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from jaxintent import checkpoint
from jaxintent.data.types import Episodes, Reaches
from jaxintent.gaussian import conditioning_gain, mvn_log_prob
from jaxintent.gesture import _promp as promp
from jaxintent.gesture._config import _check_config
from jaxintent.modality import UNAVAILABLE
from jaxintent.scenario import Scenario, check_covered, uncovered

HUMAN_DOFS = 3   # wrist x, y, z (m, scene frame)
ROBOT_DOFS = 7   # arm joint angles (rad)
CHECKPOINT_FORMAT = "jaxintent.gesture.MoIPParams/2"
_FORMAT_STEM = "jaxintent.gesture.MoIPParams/"  # /2 added the human duration prior
# Floor of the log-duration spread: movement times vary 5-10 % between repetitions, and
# demonstrations all of one length would collapse the prefix model's duration grid.
MIN_LOG_DURATION_STD = 0.05


class MoIPParams(NamedTuple):
    """A fitted mixture of interaction primitives (K intentions, W = 10·B weights)."""

    log_prior: jax.Array       # [K] log π_k
    mean: jax.Array            # [K, W] joint weight means, human dofs then robot dofs
    cov: jax.Array             # [K, W, W] joint weight covariances
    centers: jax.Array         # [B] basis centres over phase
    width: jax.Array           # [] basis width (phase units)
    noise_cov: jax.Array       # [3, 3] observation noise R of the wrist end point (m²)
    phase: jax.Array           # [T_r] phase grid of the conditioned robot trajectories
    robot_duration: jax.Array  # [K] mean duration of the robot demonstrations (s), to time
    #                            the phase of a conditioned trajectory
    human_log_duration_mean: jax.Array  # [K] mean log duration of the human demos (log s)
    human_log_duration_std: jax.Array   # [K] its std (≥ MIN_LOG_DURATION_STD): prefix prior


def _end_point_observation(params: MoIPParams) -> jax.Array:
    """[3, W] H: the human wrist position at phase 1 from a joint weight vector."""
    h = promp.observation_matrix(jnp.ones((), params.centers.dtype), params.centers,
                                 params.width, HUMAN_DOFS)
    robot = jnp.zeros((HUMAN_DOFS, params.mean.shape[-1] - h.shape[1]), h.dtype)
    return jnp.concatenate([h, robot], axis=1)


def fit(reaches: Reaches, scenario: Scenario, config) -> MoIPParams:
    """Fits one interaction primitive per intention on labelled paired demonstrations.

    Maximum likelihood, in closed form: nothing random, so no key.

    Args:
      reaches: human wrist trajectories [T_i, 3] with robot demonstrations [T'_i, 7]
        (``reaches.robot`` must not be None) and labels; at least two demonstrations per
        intention.
      scenario: gives the number of intentions K.
      config: the ``gesture`` config (:func:`default_config`).

    Returns:
      :class:`MoIPParams`.

    Raises:
      ValueError: for missing robot demonstrations, mismatched counts, labels out of
        range, intentions of the scenario without demonstrations (naming them and the
        fix), intentions with one demonstration only, or a malformed recording
        (wrong shape, too short, NaN) -- each naming what is wrong.
    """
    trajectories, labels, durations, human = _prepare(reaches, scenario, config, "gesture.fit")
    k = scenario.num_intentions
    counts = np.bincount(labels, minlength=k)
    check_covered({"gesture demonstrations (reach/ and robot/ files)":
                   uncovered(scenario, counts)}, where="gesture.fit")
    if np.any(counts < 2):
        few = [scenario.intention_names[i] for i in np.flatnonzero(counts < 2)]
        raise ValueError(f"gesture.fit needs at least 2 demonstrations per intention to "
                         f"estimate a covariance; only 1 of {few}: record another of each")
    robot_duration = np.bincount(labels, durations, minlength=k) / counts
    log_prior = (np.full(k, -np.log(k)) if config.prior == "uniform"
                 else np.log(counts / counts.sum()))
    return _fit(trajectories, jnp.asarray(labels), jnp.asarray(log_prior, jnp.float32),
                jnp.asarray(robot_duration, jnp.float32),
                jnp.asarray(human, jnp.float32), num_intentions=k,
                num_basis=int(config.num_basis), width=float(config.basis_width),
                ridge=float(config.ridge),
                regularization=float(config.covariance_regularization),
                noise=float(config.observation_noise))


def _prepare(reaches: Reaches, scenario: Scenario, config, name: str):
    """Checks paired demonstrations and brings them to the phase grid (host side).

    Returns:
      ``(trajectories [N, T, 10] float32, labels [N] int, robot and human durations [N] s)``.
    """
    _check_config(config)
    k = scenario.num_intentions
    if reaches.robot is None:
        raise ValueError(f"{name} needs robot demonstrations (reaches.robot is None); "
                         "test reaches without them can only be classified")
    labels = np.asarray(reaches.labels)
    if not (len(reaches.human) == len(reaches.robot) == len(labels)):
        raise ValueError(f"{name}: {len(reaches.human)} human trajectories, "
                         f"{len(reaches.robot)} robot trajectories and {len(labels)} labels "
                         "must be as many")
    if labels.ndim != 1 or not np.issubdtype(labels.dtype, np.integer):
        raise ValueError(f"reaches.labels must be [N] intention indices, got {labels.dtype} "
                         f"of shape {labels.shape}")
    if len(labels) and (labels.min() < 0 or labels.max() >= k):
        raise ValueError(f"reaches.labels must lie in [0, {k}) (the scenario's intentions), "
                         f"got values in [{labels.min()}, {labels.max()}]")
    n = config.time_samples
    human = promp.time_normalise(reaches.human, n, num_dofs=HUMAN_DOFS,
                                 min_samples=config.min_samples, name="reaches.human")
    robot = promp.time_normalise(reaches.robot, n, num_dofs=ROBOT_DOFS,
                                 min_samples=config.min_samples, name="reaches.robot")
    durations = np.array([(len(r) - 1) / reaches.sample_rate for r in reaches.robot])
    human_durations = np.array([(len(h) - 1) / reaches.sample_rate for h in reaches.human])
    trajectories = jnp.asarray(np.concatenate([human, robot], axis=2), jnp.float32)
    return trajectories, labels, durations, human_durations


def _duration_prior(durations, weights):
    """``(mean [K], std [K])`` of the log of durations [N] (s) under per-intention weights
    [N, K] (one-hot labels or EM responsibilities); the std floored (MIN_LOG_DURATION_STD)."""
    log_duration = jnp.log(durations)
    total = jnp.sum(weights, axis=0)
    mean = log_duration @ weights / total
    var = jnp.sum(weights * jnp.square(log_duration[:, None] - mean[None, :]), axis=0) / total
    return mean, jnp.maximum(jnp.sqrt(var), MIN_LOG_DURATION_STD)


@jax.jit(static_argnames=("num_intentions", "num_basis"))
def _fit(trajectories, labels, log_prior, robot_duration, human_durations, *, num_intentions,
         num_basis, width, ridge, regularization, noise) -> MoIPParams:
    """Jitted core of :func:`fit` on time-normalised [N, T, 10] joint trajectories."""
    dtype = trajectories.dtype
    centers = promp.centers(num_basis).astype(dtype)
    width = jnp.asarray(width, dtype)
    weights = _joint_weights(trajectories, centers, width, ridge)   # [N, W]
    masks = labels[None, :] == jnp.arange(num_intentions)[:, None]  # [K, N]
    mean, cov = jax.vmap(promp.weight_distribution, in_axes=(None, None, 0))(
        weights, regularization, masks)
    return _params(log_prior, mean, cov, centers, width, noise, trajectories.shape[1],
                   robot_duration, *_duration_prior(human_durations, masks.T.astype(dtype)))


def _params(log_prior, mean, cov, centers, width, noise, num_samples, robot_duration,
            log_duration_mean, log_duration_std) -> MoIPParams:
    """Bundles a fitted mixture with its basis, noise, phase grid and duration priors."""
    dtype = mean.dtype
    return MoIPParams(log_prior=log_prior, mean=mean, cov=cov, centers=centers, width=width,
                      noise_cov=noise**2 * jnp.eye(HUMAN_DOFS, dtype=dtype),
                      phase=jnp.linspace(0.0, 1.0, num_samples, dtype=dtype),
                      robot_duration=robot_duration, human_log_duration_mean=log_duration_mean,
                      human_log_duration_std=log_duration_std)


@jax.jit
def _joint_weights(trajectories, centers, width, ridge):
    """[N, W] joint weight vectors of time-normalised [N, T, 10] demonstrations."""
    weights = jax.vmap(promp.fit_weights, in_axes=(0, None, None, None))(
        trajectories, centers, width, ridge)
    return weights.reshape(weights.shape[0], -1)


@jax.jit
def end_point_log_likelihoods(params: MoIPParams, end_point: jax.Array) -> jax.Array:
    """[K] ``log N(y; H μ_k, H Σ_k Hᵀ + R)``: the wrist end point y [3] under each
    intention's primitive, before the prior (vmap over end points as for
    :func:`end_point_log_proba`)."""
    H = _end_point_observation(params)

    def log_likelihood(mean, cov):
        return mvn_log_prob(end_point, H @ mean, H @ cov @ H.T + params.noise_cov)

    return jax.vmap(log_likelihood)(params.mean, params.cov)


@jax.jit
def end_point_log_proba(params: MoIPParams, end_point: jax.Array) -> jax.Array:
    """[K] intention log-probabilities given the wrist's last observed position [3].

    The jit-able core of :func:`predict_log_proba`; vmap it over many end points (the
    per-intention predictive covariances are then factorised once).
    """
    return jax.nn.log_softmax(params.log_prior + end_point_log_likelihoods(params, end_point))


def predict_log_proba(params: MoIPParams, human_trajectory, *, min_samples: int = 2
                      ) -> jax.Array:
    """[K] intention log-probabilities from a wrist trajectory [T, 3] (its last point).

    Args:
      params: a fitted mixture.
      human_trajectory: [T, 3] wrist positions (m, scene frame), in time order.
      min_samples: the fewest samples accepted.

    Raises:
      ValueError: for a wrong shape, too few samples or NaN/infinite values.
    """
    x = promp.check_trajectory(human_trajectory, HUMAN_DOFS, "human_trajectory", min_samples)
    return end_point_log_proba(params, jnp.asarray(x[-1], params.mean.dtype))


def predict_episodes(params: MoIPParams, episodes: Episodes, scenario: Scenario, config
                     ) -> tuple[jax.Array, jax.Array]:
    """Gesture log-probabilities for every episode of a multimodal test set.

    An episode whose trajectory is too short (``config.min_samples``) or holds NaN
    (tracking lost) has no usable gesture: it is marked unavailable and, by the project's
    one rule (:mod:`jaxintent.modality`), its row holds ``UNAVAILABLE`` (0.0) in every
    entry -- finite, and not a distribution; fusion leaves it out through the mask.

    Args:
      params: a fitted mixture.
      episodes: the test set; ``episodes.gesture.human`` holds one [T, 3] per episode.
      scenario: must have the K intentions the mixture was fitted on.
      config: the ``gesture`` config.

    Returns:
      ``(log_probs [E, K], available [E] bool)``; rows with ``available`` False are all
      ``UNAVAILABLE``.

    Raises:
      ValueError: if the scenario's K differs from the mixture's, the number of
        trajectories differs from the number of episodes, or a trajectory is not [T, 3].
    """
    ends, available = episode_end_points(params, episodes, scenario, config)
    log_probs = jax.vmap(end_point_log_proba, in_axes=(None, 0))(
        params, jnp.asarray(ends, params.mean.dtype))
    mask = jnp.asarray(available)
    return jnp.where(mask[:, None], log_probs, UNAVAILABLE), mask


def episode_end_points(params: MoIPParams, episodes: Episodes, scenario: Scenario, config
                       ) -> tuple[np.ndarray, np.ndarray]:
    """``(ends [E, 3], available [E] bool)``: each episode's last wrist point, zero where
    its trajectory is unusable (too short, NaN), as :func:`predict_episodes` reads them.

    Raises:
      ValueError: as :func:`predict_episodes` does.
    """
    trajectories = episode_trajectories(params, episodes, scenario)
    ends = np.zeros((len(trajectories), HUMAN_DOFS))
    available = np.zeros(len(trajectories), bool)
    for i, x in enumerate(trajectories):
        x = np.asarray(x)
        if x.ndim != 2 or x.shape[1] != HUMAN_DOFS:
            raise ValueError(f"episodes.gesture.human[{i}]: expected an array "
                             f"[T, {HUMAN_DOFS}], got shape {x.shape}")
        if promp.trajectory_problem(x, HUMAN_DOFS, config.min_samples) is None:
            ends[i], available[i] = x[-1], True
    return ends, available


def episode_trajectories(params: MoIPParams, episodes: Episodes, scenario: Scenario):
    """``episodes.gesture.human``, checked against the mixture and the episodes.

    Raises:
      ValueError: if the scenario's K differs from the mixture's, or the number of
        trajectories from the number of episodes.
    """
    k = params.log_prior.shape[0]
    if scenario.num_intentions != k:
        raise ValueError(f"the gesture model knows {k} intentions, the scenario "
                         f"{scenario.num_intentions}")
    trajectories = episodes.gesture.human
    if len(trajectories) != len(episodes.labels):
        raise ValueError(f"episodes.gesture holds {len(trajectories)} trajectories for "
                         f"{len(episodes.labels)} episodes")
    return trajectories


@jax.jit
def condition_on_end_point(params: MoIPParams, intention: jax.Array, end_point: jax.Array
                           ) -> tuple[jax.Array, jax.Array]:
    """The robot's joint trajectory given intention k and the human's wrist end point.

    ``w | y ~ N(μ', Σ')`` by Gaussian conditioning of component k on ``y = H w + ε``
    (H the wrist at phase 1, ε ~ N(0, R)); the robot part of w is read out on
    ``params.phase``. The posterior mean is affine in y, ``μ' = μ − G H μ + G y``, and
    ``Σ'`` does not depend on y, so the gains G of all K components
    (:func:`~jaxintent.gesture.conditioning_gain`) are projected to trajectory space
    first, and the intention's row is picked with a one-hot contraction (no gather).

    Written for one (intention, end point); ``jax.vmap`` over both for batches: the gain
    algebra does not depend on the batched inputs, so it runs once per call and each
    element costs one small matrix product, ``[4K] @ [4K, T_r·7]``. ``cov`` depends on
    the intention only: when batching over many end points, drop it (``jit`` then removes
    its computation) or compute it once per intention.

    Args:
      params: a fitted mixture.
      intention: [] int intention index k.
      end_point: [3] observed wrist end point (m, scene frame).

    Returns:
      ``mean [T_r, 7]`` joint angles (rad) at ``params.phase`` and ``cov [T_r, 7, 7]`` the
      joint covariance at each phase (the block diagonal of the trajectory covariance).
    """
    # Full float32 products: GPUs would otherwise round the gains to TF32 (~1e-3 rad).
    with jax.default_matmul_precision("highest"):
        return _condition_on_end_point(params, intention, end_point)


def _condition_on_end_point(params, intention, end_point):
    k, b = params.mean.shape[0], params.centers.shape[0]
    t = params.phase.shape[0]
    robot = slice(HUMAN_DOFS * b, None)
    H = _end_point_observation(params)
    gain, cov_post = jax.vmap(conditioning_gain, in_axes=(0, None, None))(
        params.cov, H, params.noise_cov)                          # [K, W, 3], [K, W, W]
    offset = params.mean - jnp.einsum("kwc,kc->kw", gain, params.mean @ H.T)  # [K, W]
    phi = promp.basis_functions(params.phase, params.centers, params.width)   # [T_r, B]
    offset = jnp.einsum("tb,kdb->ktd", phi, offset[:, robot].reshape(k, ROBOT_DOFS, b))
    gain = jnp.einsum("tb,kdbc->kctd", phi, gain[:, robot].reshape(k, ROBOT_DOFS, b, 3))
    select = jax.nn.one_hot(intention, k, dtype=params.mean.dtype)
    # One product writes the output once: [select, select ⊗ y] @ [offsets; gains].
    features = jnp.concatenate([select, jnp.kron(select, end_point)])         # [4K]
    table = jnp.concatenate([offset.reshape(k, -1), gain.reshape(k * HUMAN_DOFS, -1)])
    mean = features @ table
    cov = jnp.einsum("tb,kdbec,tc->ktde", phi,
                     cov_post[:, robot, robot].reshape(k, ROBOT_DOFS, b, ROBOT_DOFS, b), phi)
    cov = jnp.einsum("k,ktde->tde", select, cov)
    return mean.reshape(t, ROBOT_DOFS), cov


def human_primitive(params: MoIPParams, intention: int) -> promp.ProMP:
    """The human part of component ``intention`` as a :class:`~jaxintent.gesture.promp.ProMP`."""
    w = HUMAN_DOFS * params.centers.shape[0]
    return promp.ProMP(mean=params.mean[intention, :w], cov=params.cov[intention, :w, :w],
                       centers=params.centers, width=params.width)


def robot_primitive(params: MoIPParams, intention: int | jax.Array) -> promp.ProMP:
    """The robot part of component ``intention`` (an int, or a traced [] int) unconditioned,
    as a ProMP."""
    w = HUMAN_DOFS * params.centers.shape[0]
    return promp.ProMP(mean=params.mean[intention, w:], cov=params.cov[intention, w:, w:],
                       centers=params.centers, width=params.width)


def save(params: MoIPParams, path: str | Path) -> Path:
    """Writes a fitted mixture to ``path`` (one ``.npz``, :mod:`jaxintent.checkpoint`).

    Returns:
      The path written.
    """
    return checkpoint.save(params, path, format=CHECKPOINT_FORMAT)


def load(path: str | Path) -> MoIPParams:
    """Reads a mixture written by :func:`save`.

    Raises:
      ValueError: naming the file, if it is not a current gesture checkpoint (old: refit).
    """
    try:
        return checkpoint.load(MoIPParams, path, format=CHECKPOINT_FORMAT)
    except ValueError as error:
        if f"(format '{_FORMAT_STEM}" not in str(error):  # not an older gesture checkpoint
            raise
        raise ValueError(f"{error}: it predates the human duration prior; refit the gesture "
                         "model (jaxintent.gesture.fit) and save it again") from None
