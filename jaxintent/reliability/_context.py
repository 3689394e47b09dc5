"""The context-conditioned opinion pool: each modality's weight follows its quality signals.

A static weight says how far to trust a modality on average; a microphone is trustworthy in
a quiet kitchen and not beside a running tap. Stream weights that follow a per-frame
reliability measure (SNR, the classifier's entropy or dispersion) are the standard remedy
in audio-visual speech recognition (Gurban, Thiran, Drugman & Dutoit 2008). Here the weight
is a generalised linear function of standardised quality signals, fitted with the pool by
``fit_context``, and the fusion is ``jaxintent.fuse`` with those weights.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from ml_collections import config_dict

from jaxintent import metrics
from jaxintent.data.outputs import ClassifierOutputs, OutputNames
from jaxintent.fusion import fuse
from jaxintent.reliability import _select as _select_lib
from jaxintent.reliability._config import _check_config
from jaxintent.reliability._fit import _check_calibration, _minimise
from jaxintent.reliability._interface import FusionModel
from jaxintent.reliability._params import ContextPoolParams, positive
from jaxintent.reliability._select import Selection
from jaxintent.reliability._tables import table


@jax.jit
def context_weights(params: ContextPoolParams, quality: jax.Array) -> jax.Array:
    """Each modality's weight given its quality signals.

    ``w[..., m] = positive(b_m + Σ_q a[m, q] · (quality[..., m, q] − c[m, q]) / s[m, q])``
    with ``positive(0) = 1``: zero ``raw_bias`` and ``kernel`` give weight 1 everywhere.

    Args:
      params: the pool's parameters (M modalities, Q signal columns).
      quality: [..., M, Q] quality signals, zero where a modality has fewer than Q.

    Returns:
      [..., M] weights > 0.

    >>> import jax.numpy as jnp
    >>> params = ContextPoolParams(jnp.zeros(2), jnp.array([[1.0], [0.0]]),
    ...                            jnp.zeros((2, 1)), jnp.ones((2, 1)))
    >>> context_weights(params, jnp.array([[0.0], [5.0]])).round(3)
    Array([1., 1.], dtype=float32)
    >>> context_weights(params, jnp.array([[2.0], [5.0]])).round(2)
    Array([3.07, 1.  ], dtype=float32)
    """
    return jnp.vectorize(functools.partial(_weights_one, params),
                         signature="(m,q)->(m)")(quality)


def _weights_one(params: ContextPoolParams, quality: jax.Array) -> jax.Array:
    z = (quality - params.center) / params.scale
    # HIGHEST: a TF32 product on GPUs would round the logit to ~3 digits.
    logit = params.raw_bias + jnp.einsum("mq,mq->m", params.kernel, z,
                                         precision=jax.lax.Precision.HIGHEST)
    return positive(logit)


@jax.jit
def fuse_context(params: ContextPoolParams, log_probs: jax.Array, quality: jax.Array,
                 mask: jax.Array | None = None) -> jax.Array:
    """Fuses by the context-conditioned opinion pool, built on ``jaxintent.fuse``.

    ``log p(y | x, q) = log_softmax_y(Σ_m mask_m · w_m(q_m) · max(log p_m(y), log 1e-7))``
    with ``w = context_weights(params, q)``. With zero ``raw_bias`` and ``kernel`` this
    is ``fuse(log_probs, mask)`` exactly.

    Args:
      params: the pool's parameters.
      log_probs: [..., M, K] per-modality log-probabilities.
      quality: [..., M, Q] quality signals; where ``mask`` is False they are ignored and
        may hold anything, NaN included (it changes neither the value nor a gradient).
      mask: [..., M] bool availability; ``None`` = all available.

    Returns:
      [..., K] fused log-probabilities.
    """
    if mask is None:
        mask = jnp.ones(log_probs.shape[:-1], bool)

    def one(log_probs, quality, mask):
        # The signals of a missing modality are replaced by the center before the weight
        # is computed, not after: a huge garbage value would overflow the weight to inf
        # (or a NaN make it NaN), and fuse's masked contribution 0 times that is NaN.
        safe = jnp.where(mask[:, None], quality, params.center)
        return fuse(log_probs, mask, _weights_one(params, safe))

    return jnp.vectorize(one, signature="(m,k),(m,q),(m)->(k)")(log_probs, quality, mask)


def fit_context(log_probs, mask, labels, quality, config: config_dict.ConfigDict, *,
                slope_prior_scale: float | None = None) -> ContextPoolParams:
    """Fits the context-conditioned opinion pool by MAP on a calibration split.

    Each signal column is standardised by its mean and standard deviation over the
    examples where its modality is available (``center``, ``scale``: fixed, not trained;
    a column that is constant there, e.g. padding, gets scale 1 and so contributes
    nothing, and one never available gets center 0 and scale 1). Then ``raw_bias`` and
    ``kernel`` minimise ``(1/N) [Σ_n −log p(y_n | x_n, q_n) + Σ b² / (2 s_b²) + Σ a² /
    (2 s_a²)]`` (s_b = ``config.context_prior_scale``, s_a the slopes' prior scale), from
    the IOP (b = a = 0), with gradients through ``fuse_context``. Both Gaussian priors are
    centred on the IOP: with few examples the weights stay near 1, and a modality never
    available keeps weight 1. With the slopes held at 0 the pool is a static weighted
    pool, so a strong slope prior falls back to one weight per modality.

    The slopes' prior scale is ``slope_prior_scale`` if given, else the candidate of
    ``config.context_slope_prior_scales`` (or the IOP: no departure at all) of least
    held-out NLL in ``config.folds``-fold cross-validation on this split
    (:func:`select_slope_prior`), so that how far the weights may follow the signals is
    decided by the calibration data, not tuned on test data; when the IOP wins, the IOP's
    parameters (on this split's standardisation) are returned.

    Args:
      log_probs: [N, M, K] per-modality log-probabilities of the calibration examples.
      mask: [N, M] bool availability, or ``None`` for all available.
      labels: [N] true intention indices.
      quality: [N, M, Q] quality signals, zero-padded where a modality has fewer than Q;
        finite everywhere (where a modality is unavailable any finite value will do).
      config: the ``reliability`` section (see ``default_config``).
      slope_prior_scale: the slopes' prior scale, chosen already (e.g. by
        :func:`select_slope_prior`); ``None``: as above.

    Returns:
      The fitted ``ContextPoolParams``.
    """
    prepared = _prepare(log_probs, mask, labels, quality, config)
    if slope_prior_scale is None:
        slope_prior_scale = _select(prepared, config).chosen
        if slope_prior_scale is None:
            return ContextPoolParams.iop(prepared.center, prepared.scale)
    return _fit_prepared(prepared, config, slope_prior_scale)


def select_slope_prior(log_probs, mask, labels, quality, config: config_dict.ConfigDict
                       ) -> Selection:
    """The slopes' prior scale of :func:`fit_context`, chosen by cross-validation on the
    calibration split with the IOP as the tightest candidate (see
    :mod:`jaxintent.reliability._select`): each candidate is fitted F times with one fold
    left out (a zero example weight, so one compilation serves every fold) and scored on
    it.
    """
    return _select(_prepare(log_probs, mask, labels, quality, config), config)


def _select(prepared: _Prepared, config) -> Selection:
    """:func:`select_slope_prior` on checked arrays (``_prepare``'s)."""
    candidates = _select_lib.check_candidates(config.context_slope_prior_scales,
                                              "context_slope_prior_scales")
    lp, mask, labels, quality = prepared[:4]
    labels_j = jnp.asarray(labels)
    held_out = _select_lib.held_out(
        lambda slope_prior, weights: _fit_prepared(prepared, config, slope_prior, weights),
        lambda params: metrics.nll_per_example(fuse_context(params, lp, quality, mask),
                                               labels_j),
        candidates, len(labels), config.folds)
    iop = metrics.nll_per_example(fuse(jnp.asarray(lp), jnp.asarray(mask)), labels_j)
    return _select_lib.choose("context_slope_prior_scale", candidates, held_out,
                              np.asarray(iop))


class _Prepared(NamedTuple):
    """Checked calibration arrays and the quality signals' standardisation."""

    lp: np.ndarray
    mask: np.ndarray
    labels: np.ndarray
    quality: np.ndarray
    center: np.ndarray
    scale: np.ndarray


def _prepare(log_probs, mask, labels, quality, config) -> _Prepared:
    """Checked arrays and the standardisation."""
    _check_config(config)
    lp, mask, labels = _check_calibration(log_probs, mask, labels, "fit_context",
                                          every_intention=False)
    quality = _check_quality(quality, lp.shape, "fit_context")
    center, scale = _standardisation(quality, mask)
    return _Prepared(lp, mask, labels, quality, center, scale)


def _fit_prepared(prepared: _Prepared, config, slope_prior, example_weights=None):
    lp, mask, labels, quality, center, scale = prepared
    if not slope_prior > 0:
        raise ValueError(f"reliability config: context_slope_prior_scales must be > 0, got "
                         f"{slope_prior}")
    weights = (jnp.ones(len(labels), jnp.float32) if example_weights is None
               else example_weights)
    return _fit_context(lp, mask, labels, quality, center, scale, weights,
                        config.context_prior_scale, slope_prior, config.max_steps,
                        config.tolerance)


@jax.jit
def _fit_context(log_probs, mask, labels, quality, center, scale, example_weights,
                 bias_prior, slope_prior, max_steps, tolerance):
    init = ContextPoolParams.iop(center, scale)

    def loss(theta):
        return _context_objective(init._replace(**theta), log_probs, mask, labels, quality,
                                  bias_prior, slope_prior, example_weights)

    theta = _minimise(loss, {"raw_bias": init.raw_bias, "kernel": init.kernel}, max_steps,
                      tolerance)
    return init._replace(**theta)


def _context_objective(params, log_probs, mask, labels, quality, bias_prior, slope_prior,
                       example_weights):
    """The MAP objective of ``fit_context``: the weighted mean NLL plus the priors, over
    the examples' total weight (1 each, 0 for a fold held out)."""
    fused = fuse_context(params, log_probs, quality, mask)
    nll = metrics.nll_per_example(fused, labels)
    total = jnp.sum(example_weights)
    penalty = (jnp.sum(params.raw_bias**2) / (2 * bias_prior**2)
               + jnp.sum(params.kernel**2) / (2 * slope_prior**2))
    return (jnp.sum(example_weights * nll) + penalty) / total


def _check_quality(quality, shape, name: str) -> np.ndarray:
    """Boundary checks of quality signals [N, M, Q] for outputs of ``shape`` [N, M, K];
    returns them as float32."""
    q = np.asarray(quality)
    if q.ndim != 3 or q.shape[:2] != tuple(shape[:2]) or q.dtype.kind not in "biuf":
        raise ValueError(f"{name}: field 'quality' must be a real array [N, M, Q] with "
                         f"[N, M] = {list(shape[:2])} as log_probs, got dtype {q.dtype} and "
                         f"shape {q.shape}")
    with np.errstate(over="ignore"):
        q32 = q.astype(np.float32)
    bad = np.argwhere(~np.isfinite(q32))
    if bad.size:
        index = tuple(int(i) for i in bad[0])
        raise ValueError(f"{name}: field 'quality' must be finite in float32 everywhere "
                         f"(where a modality is unavailable any finite value will do, e.g. "
                         f"0), got {q[index]!r} at index {list(index)}")
    return q32


def _standardisation(quality: np.ndarray, mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """[M, Q] mean and standard deviation of each signal over the rows where its modality
    is available (computed in float64); scale 1 where that is below 1e-6 or there is no
    such row, center 0 where there is no such row."""
    available = mask[..., None]  # [N, M, 1]
    count = np.maximum(available.sum(axis=0), 1)  # [M, 1]
    # where, not a product with the mask: a huge value in a masked row squares to inf.
    q = np.where(available, quality.astype(np.float64), 0.0)
    center = q.sum(axis=0) / count
    spread = np.where(available, quality - center, 0.0)
    std = np.sqrt(np.sum(spread**2, axis=0) / count)
    seen = np.broadcast_to(np.asarray(mask.any(axis=0))[:, None], std.shape)
    center = np.where(seen, center, 0.0)
    scale = np.where(seen & (std >= 1e-6), std, 1.0)
    return center.astype(np.float32), scale.astype(np.float32)


# --- the FusionModel ---------------------------------------------------------------------


def _fit_model(outputs: ClassifierOutputs, *, config, key):
    del key  # deterministic
    if outputs.quality is None or not any(outputs.quality_names):
        raise ValueError("the context-conditioned pool learns from quality signals; the "
                         "calibration outputs hold none")
    prepared = _prepare(outputs.log_probs, outputs.mask, outputs.labels, outputs.quality,
                        config)
    selection = _select(prepared, config)
    params = (ContextPoolParams.iop(prepared.center, prepared.scale)
              if selection.chosen is None
              else _fit_prepared(prepared, config, selection.chosen))
    lp, mask, labels, quality = prepared[:4]
    nll = float(metrics.nll(fuse_context(params, lp, quality, mask), jnp.asarray(labels)))
    return params, selection._replace(calibration_nll=nll).to_json()


def _to_dict(params: ContextPoolParams, names: OutputNames) -> dict:
    kernel, center, scale = (np.asarray(x, np.float64)
                             for x in (params.kernel, params.center, params.scale))
    m, q = kernel.shape
    modalities = list(names.modalities)
    signals = [[str(n) for n in row] for row in names.quality]
    if len(signals) != m:
        raise ValueError("context-conditioned parameters need the quality signals' names, "
                         f"one list per modality ({m}), got {list(names.quality)!r}")
    if any(len(row) > q or len(set(row)) != len(row) for row in signals):
        raise ValueError(f"quality names must name at most Q = {q} distinct signals per "
                         f"modality, got {signals}")
    for i, row in enumerate(signals):
        # Columns past a modality's names are padding, left out of the file: only a zero
        # slope (what a fit gives a column that is always 0) makes that lossless.
        if np.any(kernel[i, len(row):] != 0):
            raise ValueError(f"modality {modalities[i]!r} has a non-zero slope in a column "
                             f"past its {len(row)} signal names {row}")

    def by_signal(values):
        return {mod: dict(zip(row, values[i, :len(row)].tolist(), strict=True))
                for i, (mod, row) in enumerate(zip(modalities, signals, strict=True))}

    return {"bias": dict(zip(modalities, np.asarray(params.raw_bias, np.float64).tolist(),
                             strict=True)),
            "kernel": by_signal(kernel), "center": by_signal(center), "scale": by_signal(scale)}


def _from_dict(record: dict, names: OutputNames) -> ContextPoolParams:
    modalities = list(names.modalities)
    signals = [list(row) for row in names.quality]  # the registry resolved them
    q = max((len(row) for row in signals), default=0)
    bias = table(record["bias"], [modalities], '"bias"')
    # Padded columns weigh nothing: kernel 0, and center 0 / scale 1 keep them so.
    fields = {"kernel": np.zeros((len(modalities), q)), "center": np.zeros((len(modalities), q)),
              "scale": np.ones((len(modalities), q))}
    for field, values in fields.items():
        entries = record[field]
        if not isinstance(entries, dict) or set(entries) != set(modalities):
            raise ValueError(f"\"{field}\": expected an object with keys {modalities}, got "
                             f"{entries!r}")
        for i, (m, row) in enumerate(zip(modalities, signals, strict=True)):
            if row:
                values[i, :len(row)] = table(entries[m], [row], f'"{field}"[{m!r}]')
    for field, values in {"bias": bias[:, None], **fields}.items():
        bad = ~np.isfinite(values) | ((values <= 0) if field == "scale" else False)
        if bad.any():
            i, j = np.argwhere(bad)[0]
            where = f"[{modalities[i]!r}]" + (f"[{signals[i][j]!r}]" if field != "bias" else "")
            raise ValueError(f"\"{field}\"{where} must be finite"
                             f"{' and > 0' if field == 'scale' else ''}, got {values[i, j]}")
    return ContextPoolParams(*(jnp.asarray(x, jnp.float32)
                               for x in (bias, fields["kernel"], fields["center"],
                                         fields["scale"])))


def _weights(params: ContextPoolParams, quality=None):
    # At the calibration split's mean signals every standardised signal is 0.
    return positive(params.raw_bias) if quality is None else context_weights(params, quality)


def _describe(params: ContextPoolParams, names: OutputNames) -> list[str]:
    """Each modality's weight at its mean signals, and the weight's logit slope per unit
    of each signal."""
    bias, kernel = np.asarray(params.raw_bias), np.asarray(params.kernel)
    scale = np.asarray(params.scale)
    lines = []
    for i, name in enumerate(names.modalities):
        row = names.quality[i] if i < len(names.quality) else ()
        slopes = ", ".join(f"{s} {kernel[i, c] / scale[i, c]:+.3g}/unit"
                           for c, s in enumerate(row))
        lines.append(f"  {name:<10} weight {float(positive(bias[i])):.4f} at its mean signals"
                     + (f"; logit slope {slopes}" if slopes else ""))
    return lines


MODEL = FusionModel(
    name="context", description="log opinion pool, weights from each observation's quality "
    "signals", init=lambda m, k, q=0: ContextPoolParams.iop(np.zeros((m, q)), np.ones((m, q))),
    fit=_fit_model,
    fuse=lambda params, log_probs, mask=None, quality=None: fuse_context(
        params, log_probs, _require_quality(quality), mask),
    to_dict=_to_dict, from_dict=_from_dict, needs_quality=True,
    repeat=lambda params, times: ContextPoolParams(
        *(jnp.tile(x, (times,) + (1,) * (x.ndim - 1)) for x in params)),
    weights=_weights, describe=_describe)


def _require_quality(quality):
    if quality is None:
        raise ValueError("the context-conditioned pool weighs each modality by its quality "
                         "signals; pass quality [..., M, Q]")
    return quality
