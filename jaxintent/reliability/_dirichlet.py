"""The Dirichlet independent fusion model (Trick & Rothkopf 2022):
``p(y | x_1..M) ∝ p(y) Π_m Dir(x_m; α_{m,y})``."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from jax.scipy.special import gammaln
from ml_collections import config_dict

from jaxintent import metrics
from jaxintent.data.outputs import ClassifierOutputs, OutputNames
from jaxintent.fusion import LOG_PROBABILITY_FLOOR, fuse
from jaxintent.reliability import _select
from jaxintent.reliability._config import _check_config
from jaxintent.reliability._fit import _check_calibration, _minimise
from jaxintent.reliability._interface import FusionModel
from jaxintent.reliability._params import DirichletParams
from jaxintent.reliability._tables import named, table


@jax.jit
def fuse_dirichlet(params: DirichletParams, log_probs: jax.Array,
                   mask: jax.Array | None = None) -> jax.Array:
    """Fuses by the Dirichlet model: ``p(y | x) ∝ p(y) Π_{m available} Dir(x_m; α_{m,y})``.

    Each output ``x_m`` is floored at 1e-7 and renormalised before its density is taken.
    As in ``fuse``, no modality can make an intention more than 10⁷ times less likely
    than its best one (its likelihood ratios are floored), so one classifier cannot veto
    the others. With ``α = 1 + δ`` and a uniform prior this is ``fuse(log_probs, mask)``.

    Args:
      params: the model's parameters.
      log_probs: [..., M, K] per-modality log-probabilities.
      mask: [..., M] bool availability; ``None`` = all available. With every modality
        masked the result is the prior.

    Returns:
      [..., K] fused log-probabilities.
    """
    if mask is None:
        mask = jnp.ones(log_probs.shape[:-1], bool)

    def one(log_probs, mask):
        log_lik = _log_dirichlet(params.alpha, log_probs)
        # `fuse` is invariant to a constant per modality and floors at log 1e-7: shifting
        # each modality's best intention to 0 turns that floor into one on ratios.
        log_lik = log_lik - jnp.max(log_lik, axis=-1, keepdims=True)
        return fuse(log_lik, mask, log_prior=params.log_prior)

    return jnp.vectorize(one, signature="(m,k),(m)->(k)")(log_probs, mask)


def _log_dirichlet(alpha: jax.Array, log_probs: jax.Array) -> jax.Array:
    """[M, K] log Dir(x_m; α_{m,y}) of one example's outputs, for every m and truth y.

    ``log Dir(x; α) = log Γ(Σ_l α_l) − Σ_l log Γ(α_l) + Σ_l (α_l − 1) log x_l`` with
    ``x_m = normalise(max(p_m, 1e-7))``; alpha [M, K, K], log_probs [M, K].
    """
    log_x = jax.nn.log_softmax(jnp.maximum(log_probs, LOG_PROBABILITY_FLOOR), axis=-1)
    log_norm = gammaln(jnp.sum(alpha, axis=-1)) - jnp.sum(gammaln(alpha), axis=-1)
    # HIGHEST: log x reaches -16 and α hundreds; TF32 rounding on GPUs would show.
    return log_norm + jnp.einsum("ml,myl->my", log_x, alpha - 1.0,
                                 precision=jax.lax.Precision.HIGHEST)


@jax.jit
def dirichlet_log_likelihood(params: DirichletParams, log_probs: jax.Array,
                             mask: jax.Array, labels: jax.Array) -> jax.Array:
    """[...] log-likelihood of each example's available outputs given its true intention,
    ``Σ_m mask_m log Dir(x_m; α_{m,y})``: the data term of ``fit_dirichlet``.

    Args: params; log_probs [..., M, K]; mask [..., M] bool; labels [...] int.
    """
    def one(log_probs, mask, label):
        log_lik = _log_dirichlet(params.alpha, log_probs)[:, label]
        return jnp.sum(jnp.where(mask, log_lik, 0.0))

    return jnp.vectorize(one, signature="(m,k),(m),()->()")(log_probs, mask, labels)


def fit_dirichlet(log_probs, mask, labels, config: config_dict.ConfigDict, *,
                  prior_scale: float | None = None) -> DirichletParams:
    """Fits the Dirichlet fusion model by MAP on a calibration split.

    Maximises ``Σ_n Σ_m mask_nm log Dir(x_nm; α_{m,y_n}) − Σ log(α/α₀)² / (2 s²)
    − r Σ (α − α₀ − α₀ log(α/α₀))`` with α₀ = 1 + δ (s the concentrations' prior scale,
    r = ``config.alpha_rate``) over log α, from the IOP. p(y) is uniform, or with
    ``config.fit_intention_prior`` the intention frequencies of the split.

    The prior scale is ``prior_scale`` if given, else the candidate of
    ``config.alpha_prior_scales`` (or the IOP) of least held-out NLL in
    ``config.folds``-fold cross-validation on this split (:func:`select_alpha_prior`);
    when the IOP wins, the IOP's parameters are returned (α = 1 + δ, uniform p(y)).

    Every intention needs at least one calibration example, and a modality available for
    some intentions must be available for every intention (otherwise ``ValueError``): its
    α would be left at the prior for some truths and fitted for others, which biases the
    posterior. A modality never available keeps the IOP's α = 1 + δ.

    Args:
      log_probs: [N, M, K]; mask: [N, M] bool or ``None``; labels: [N].
      config: the ``reliability`` section (see ``default_config``).
      prior_scale: the concentrations' prior scale, chosen already.

    Returns:
      The fitted ``DirichletParams``.
    """
    prepared = _prepare(log_probs, mask, labels, config)
    if prior_scale is None:
        prior_scale = _selection(prepared, config).chosen
        if prior_scale is None:
            return _iop(*prepared[0].shape[1:])
    return _fit_prepared(prepared, config, prior_scale)


def select_alpha_prior(log_probs, mask, labels, config: config_dict.ConfigDict
                       ) -> _select.Selection:
    """The concentrations' prior scale of :func:`fit_dirichlet`, chosen by
    cross-validation on the calibration split, the IOP the tightest candidate."""
    return _selection(_prepare(log_probs, mask, labels, config), config)


def _iop(m: int, k: int, q: int = 0) -> DirichletParams:
    del q
    return DirichletParams(jnp.zeros((m, k, k)), jnp.zeros(k))


def _prepare(log_probs, mask, labels, config):
    _check_config(config)
    lp, mask, labels = _check_calibration(log_probs, mask, labels, "fit_dirichlet",
                                          every_intention=True)
    # [M, K] available rows per modality and true intention
    counts = mask.T.astype(np.int64) @ np.eye(lp.shape[-1], dtype=np.int64)[labels]
    partial = (counts == 0).any(axis=1) & counts.any(axis=1)
    if partial.any():
        m, y = np.argwhere((counts == 0) & partial[:, None])[0]
        raise ValueError(f"fit_dirichlet: modality {m} is available for some intentions but "
                         f"never for intention {y}; its α for that truth cannot be fitted")
    return lp, mask, labels


def _fit_prepared(prepared, config, prior_scale, example_weights=None) -> DirichletParams:
    lp, mask, labels = prepared
    weights = (jnp.ones(len(labels), jnp.float32) if example_weights is None
               else example_weights)
    raw_alpha = _fit_dirichlet(lp, mask, labels, prior_scale, config.alpha_rate,
                               config.max_steps, config.tolerance, weights)
    k = lp.shape[-1]
    if config.fit_intention_prior:
        prior_logits = jnp.log(jnp.asarray(np.bincount(labels, minlength=k) / len(labels),
                                           raw_alpha.dtype))
    else:
        prior_logits = jnp.zeros(k, raw_alpha.dtype)
    return DirichletParams(raw_alpha, prior_logits)


def _selection(prepared, config) -> _select.Selection:
    lp, mask, labels = prepared
    candidates = _select.check_candidates(config.alpha_prior_scales, "alpha_prior_scales")
    labels_j = jnp.asarray(labels)
    held_out = _select.held_out(
        lambda scale, weights: _fit_prepared(prepared, config, scale, weights),
        lambda params: metrics.nll_per_example(fuse_dirichlet(params, lp, mask), labels_j),
        candidates, len(labels), config.folds)
    iop = metrics.nll_per_example(fuse(jnp.asarray(lp), jnp.asarray(mask)), labels_j)
    return _select.choose("alpha_prior_scale", candidates, held_out, np.asarray(iop))


@jax.jit
def _fit_dirichlet(log_probs, mask, labels, prior_scale, rate, max_steps, tolerance,
                   example_weights):
    m, k = log_probs.shape[1:]
    uniform = jnp.zeros(k)
    alpha_iop = (1.0 + jnp.eye(k))[None]  # [1, K, K]

    def loss(raw_alpha):
        log_lik = dirichlet_log_likelihood(DirichletParams(raw_alpha, uniform), log_probs,
                                           mask, labels)
        # Gaussian on log(α/α₀) and Gamma with mode α₀ on α: both are flat at the IOP, so a
        # modality without data keeps α₀ exactly.
        gamma = rate * alpha_iop * (jnp.exp(raw_alpha) - 1.0 - raw_alpha)
        log_prior = -jnp.sum(raw_alpha**2) / (2 * prior_scale**2) - jnp.sum(gamma)
        # The examples' total weight is N for the deployed fit, less for a fold's.
        return -(jnp.sum(example_weights * log_lik) + log_prior) / jnp.sum(example_weights)

    return _minimise(loss, jnp.zeros((m, k, k)), max_steps, tolerance)


# --- the FusionModel ---------------------------------------------------------------------


def _fit_model(outputs: ClassifierOutputs, *, config, key):
    del key  # deterministic
    prepared = _prepare(outputs.log_probs, outputs.mask, outputs.labels, config)
    selection = _selection(prepared, config)
    params = (_iop(*prepared[0].shape[1:]) if selection.chosen is None
              else _fit_prepared(prepared, config, selection.chosen))
    fused = fuse_dirichlet(params, jnp.asarray(prepared[0]), jnp.asarray(prepared[1]))
    nll = float(metrics.nll(fused, jnp.asarray(prepared[2])))
    return params, selection._replace(calibration_nll=nll).to_json()


def _to_dict(params: DirichletParams, names: OutputNames) -> dict:
    return {"prior": named(np.exp(params.log_prior), names.intentions),
            "alpha": named(params.alpha, names.modalities, names.intentions,
                           names.intentions)}


def _from_dict(record: dict, names: OutputNames) -> DirichletParams:
    modalities, intentions = list(names.modalities), list(names.intentions)
    alpha = table(record["alpha"], [modalities, intentions, intentions], '"alpha"')
    prior = table(record["prior"], [intentions], '"prior"')
    if not (np.isfinite(alpha).all() and (alpha > 0).all()):
        raise ValueError("\"alpha\" must be finite and > 0")
    if not (np.isfinite(prior).all() and (prior >= 0).all() and abs(prior.sum() - 1) < 1e-3):
        raise ValueError("\"prior\" must be a distribution over the intentions")
    return DirichletParams.from_alpha(alpha, prior)


MODEL = FusionModel(
    name="dirichlet", description="Dirichlet fusion model (MAP)",
    init=_iop, fit=_fit_model,
    fuse=lambda params, log_probs, mask=None, quality=None: fuse_dirichlet(
        params, log_probs, mask),
    to_dict=_to_dict, from_dict=_from_dict,
    repeat=lambda params, times: params._replace(
        raw_alpha=jnp.tile(params.raw_alpha, (times, 1, 1))))
