"""Sentence spotting: a keyword spotter trained on words, applied to whole sentences."""

from __future__ import annotations

import functools

import flax.linen as nn
import jax
import jax.numpy as jnp
import numpy as np
from ml_collections import config_dict

from jaxintent import metrics
from jaxintent.data import clock
from jaxintent.data.types import SAMPLE_RATE, Episodes
from jaxintent.modality import UNAVAILABLE
from jaxintent.scenario import Scenario
from jaxintent.speech._mfcc import mfcc
from jaxintent.speech._types import CLIP, SPECIAL_LABELS, SpeechModel, samples


def predict_log_proba(model: SpeechModel, waveform: np.ndarray, *,
                      sample_rate: int = SAMPLE_RATE, window_hop: int | None = None,
                      pool_temperature: float | None = None) -> jnp.ndarray:
    """The intention distribution of one command sentence.

    The sentence is cut into one-second windows every ``window_hop`` samples (the last
    window ends with the sentence, so its tail is never skipped); all windows go through
    MFCC and the network in one batched call. For each intention k the score is its
    keyword's best window, ``s_k = max_w p(keyword_k | window w)`` (the paper's rule;
    with a pool temperature τ > 0 the soft maximum ``τ log Σ_w p(keyword_k | w)^(1/τ)``),
    and the result is ``log(s_k / sum_j s_j)``. Silence and unknown probability mass is
    dropped before renormalising: a sentence without any keyword still gets a
    distribution over intentions, flat only as far as its keyword scores are equal; the
    spotter never says "no intention". A sentence shorter than one second is zero-padded
    (centred) to one window. :func:`predict_prefix` spots the same windows as audio
    arrives.

    Args:
      model: a trained ``SpeechModel``.
      waveform: [T] mono samples at 16 kHz, int16 PCM or float in [-1, 1].
      sample_rate: the waveform's rate; anything but 16000 is an error.
      window_hop: samples between windows; ``None`` uses ``model.window_hop``.
      pool_temperature: τ ≥ 0 (0: the best window); ``None`` uses the model's.

    Returns:
      [K] log-probabilities over the model's intentions.
    """
    x = _check_waveform(waveform, sample_rate)
    tau = _check_temperature(model.pool_temperature if pool_temperature is None
                             else pool_temperature)
    padded, valid = _bucketed(_windows(x, window_hop or model.window_hop))
    return _spot(model.module, model.variables, jnp.asarray(padded), jnp.asarray(valid),
                 temperature=tau)


def predict_episodes(model: SpeechModel, episodes: Episodes, scenario: Scenario,
                     config: config_dict.ConfigDict) -> tuple[jnp.ndarray, jnp.ndarray]:
    """Speech log-probabilities for every episode of the multimodal test set.

    Args:
      model: a trained ``SpeechModel`` for this scenario's intentions.
      episodes: the test set; its ``speech`` holds one sentence per episode.
      scenario: must have the intentions the model was trained for.
      config: the speech section (uses ``window_hop_ms`` and ``pool_temperature``).

    Returns:
      ``(log_probs [E, K], available [E] bool)``. A sentence that is empty, not mono or
      holds non-finite samples is unavailable: ``available`` is False and its row holds
      ``UNAVAILABLE`` (0.0) in every entry, which is no distribution; fusion ignores it
      through ``available`` (``jaxintent.modality``).
    """
    _check_intentions(model, scenario)
    hop = samples(config.window_hop_ms)
    k = len(model.intentions)
    rows, available = [], []
    for waveform in episodes.speech.audio:
        x = np.asarray(waveform)
        usable = _usable(x)
        rows.append(predict_log_proba(model, x, window_hop=hop,
                                      pool_temperature=config.pool_temperature) if usable
                    else jnp.full((k,), UNAVAILABLE, jnp.float32))
        available.append(usable)
    return jnp.stack(rows) if rows else jnp.zeros((0, k)), jnp.asarray(available, bool)


def prefix_keyword_scores(model: SpeechModel, episodes: Episodes, scenario: Scenario,
                          config: config_dict.ConfigDict, times
                          ) -> tuple[jnp.ndarray, jnp.ndarray]:
    """Each intention's keyword score over the windows completed so far, for streaming.

    The windows are those of :func:`predict_log_proba` (one second every ``window_hop``
    samples, the last ending with the sentence); each is scored once and completes at its
    last sample. Cut f of episode e hears the sentence's samples taken by ``times[e, f]``
    on the episode's clock (:func:`jaxintent.data.clock.observed_samples`), and ``s_k``
    pools ``log p(keyword_k | window)`` over the windows complete by then as
    :func:`predict_log_proba` does (the maximum, or the soft maximum at
    ``pool_temperature`` τ > 0), so it never decreases as audio arrives. A sentence of at
    most one second is one zero-padded window, complete when the sentence ends.

    Args:
      model: a trained ``SpeechModel`` for this scenario's intentions.
      episodes: the test set; its ``speech`` holds one sentence per episode.
      scenario: must have the intentions the model was trained for.
      config: the speech section (uses ``window_hop_ms`` and ``pool_temperature``).
      times: [E, F] seconds on each episode's clock (``-inf``: before any audio).

    Returns:
      ``(scores [E, F, K], available [E, F] bool)``: ``available`` is False before the
      first window completes and at every cut of an unusable sentence (empty, not mono,
      non-finite), whose rows hold ``UNAVAILABLE``.

    Raises:
      ValueError: for ``times`` that are not [E, F] or hold NaN (naming it), or a model
        trained for other intentions.
    """
    _check_intentions(model, scenario)
    audio = episodes.speech.audio
    b = clock.check_times(times, len(audio), name="speech: times")
    starts = clock.of(episodes).speech
    hop = samples(config.window_hop_ms)
    k = len(model.intentions)
    scores, ends, lengths = [], [], []
    for waveform in audio:
        x = np.asarray(waveform)
        if _usable(x):
            windows = _windows(_check_waveform(x, SAMPLE_RATE), hop)
            padded, _ = _bucketed(windows)
            # The buckets of predict_log_proba: the same compilations, the same numbers.
            scores.append(np.asarray(_window_scores(model.module, model.variables,
                                                    jnp.asarray(padded)))[:len(windows)])
            ends.append(_window_ends(x.size, hop))
        else:
            scores.append(np.zeros((0, k), np.float32))
            ends.append(np.zeros(0, np.int64))
        lengths.append(x.size if x.ndim == 1 else 0)
    # Ragged windows padded to one [E, W] array; a padded window never completes.
    width = max((len(w) for w in ends), default=0)
    score = np.zeros((len(audio), width, k), np.float32)
    end = np.full((len(audio), width), np.iinfo(np.int32).max, np.int32)
    for i, (s, w) in enumerate(zip(scores, ends, strict=True)):
        score[i, :len(w)], end[i, :len(w)] = s, w
    observed = np.stack([clock.observed_samples(n, start, row, SAMPLE_RATE)
                         for n, start, row in zip(lengths, starts, b, strict=True)]
                        ) if len(audio) else np.zeros(b.shape, np.int32)
    best, available = _completed_best(jnp.asarray(score), jnp.asarray(end),
                                      jnp.asarray(observed, np.int32),
                                      _check_temperature(config.pool_temperature))
    return jnp.where(available[..., None], best, UNAVAILABLE), available


def predict_prefix(model: SpeechModel, episodes: Episodes, scenario: Scenario,
                   config: config_dict.ConfigDict, times
                   ) -> tuple[jnp.ndarray, jnp.ndarray]:
    """Speech log-probabilities from the audio heard so far, for streaming.

    :func:`prefix_keyword_scores` renormalised over intentions as
    :func:`predict_log_proba` does, ``log(s_k / sum_j s_j)``; once the sentence has ended every
    window is complete and this is :func:`predict_episodes`.

    Args:
      model, episodes, scenario, config, times: as for :func:`prefix_keyword_scores`.

    Returns:
      ``(log_probs [E, F, K], available [E, F] bool)``; unavailable rows (no window
      complete yet, or an unusable sentence) hold ``UNAVAILABLE``.
    """
    scores, available = prefix_keyword_scores(model, episodes, scenario, config, times)
    return _renormalised(scores, available), available


def _check_intentions(model: SpeechModel, scenario: Scenario) -> None:
    if tuple(model.intentions) != scenario.intention_names:
        raise ValueError(f"speech model was trained for intentions {list(model.intentions)}, "
                         f"but the scenario has {list(scenario.intention_names)}")


def _check_temperature(tau) -> float:
    tau = float(tau)
    if not (np.isfinite(tau) and tau >= 0):
        raise ValueError(f"speech: pool_temperature must be a finite number ≥ 0 (0: the best "
                         f"window), got {tau}")
    return tau


def _pool(scores, temperature: float, axis: int):
    """Each keyword's sentence score from its window scores (``-inf``: no window)."""
    if temperature == 0:
        return jnp.max(scores, axis=axis, initial=-jnp.inf)
    return temperature * jax.nn.logsumexp(scores / temperature, axis=axis)


def _usable(x: np.ndarray) -> bool:
    """Whether a sentence can be spotted at all; others are unavailable, never an error."""
    return x.ndim == 1 and x.size > 0 and bool(np.all(np.isfinite(x)))


def _check_waveform(waveform, sample_rate: int) -> np.ndarray:
    """Validates one sentence; returns it as float32 in [-1, 1]."""
    if sample_rate != SAMPLE_RATE:
        raise ValueError(f"speech: sample rate must be {SAMPLE_RATE} Hz, got {sample_rate}; "
                         "resample first (scipy.signal.resample_poly)")
    x = np.asarray(waveform)
    if x.ndim != 1:
        raise ValueError(f"speech: expected one mono waveform [T], got shape {x.shape}"
                         + ("; mix the channels down first" if x.ndim == 2 else ""))
    if x.size == 0:
        raise ValueError("speech: the waveform is empty")
    if np.issubdtype(x.dtype, np.integer):
        return (x / 32768.0).astype(np.float32)
    if not np.issubdtype(x.dtype, np.floating):
        raise ValueError(f"speech: samples must be integer PCM or float, got {x.dtype}")
    if not np.all(np.isfinite(x)):
        raise ValueError(f"speech: the waveform holds {np.sum(~np.isfinite(x))} NaN or "
                         "infinite samples")
    return x.astype(np.float32)


def _windows(x: np.ndarray, hop: int) -> np.ndarray:
    """[W, 16000] one-second windows every ``hop`` samples, the last ending with ``x``."""
    if hop < 1:
        raise ValueError(f"speech: window hop must be ≥ 1 sample, got {hop}")
    if len(x) <= CLIP:
        out = np.zeros((1, CLIP), np.float32)
        start = (CLIP - len(x)) // 2
        out[0, start:start + len(x)] = x
        return out
    return np.lib.stride_tricks.sliding_window_view(x, CLIP)[_window_starts(len(x), hop)]


def _window_starts(n: int, hop: int) -> np.ndarray:
    """[W] first samples of the windows of an ``n``-sample sentence, ``n > CLIP``."""
    starts = np.arange(0, n - CLIP + 1, hop)
    if starts[-1] != n - CLIP:
        starts = np.append(starts, n - CLIP)
    return starts


def _window_ends(n: int, hop: int) -> np.ndarray:
    """[W] samples heard when each of :func:`_windows`' windows is complete: its end, or,
    for a sentence of at most one window (zero-padded), the sentence's end."""
    return np.array([n]) if n <= CLIP else _window_starts(n, hop) + CLIP


def _bucketed(windows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(padded [B, CLIP], valid [B])``: the window count padded to a power of two, so
    that sentences of similar length share one compilation; padded windows are masked
    out of every maximum."""
    bucket = 1 << (len(windows) - 1).bit_length()
    padded = np.zeros((bucket, CLIP), np.float32)
    padded[:len(windows)] = windows
    return padded, np.arange(bucket) < len(windows)


def _label_log_probs(model: nn.Module, variables, windows):
    """[W, 2 + K] ``log p(label | window)`` of [W, CLIP] windows: silence, unknown, then
    the keywords."""
    logits = model.apply(variables, jax.vmap(mfcc)(windows), train=False)
    return jax.nn.log_softmax(jnp.asarray(logits))  # apply without mutable: the logits


def _keyword_log_probs(model: nn.Module, variables, windows):
    """[W, K] ``log p(keyword_k | window)`` of [W, CLIP] windows."""
    return _label_log_probs(model, variables, windows)[:, len(SPECIAL_LABELS):]


_window_scores = jax.jit(_keyword_log_probs, static_argnames="model")
_window_labels = jax.jit(_label_log_probs, static_argnames="model")


def window_log_probs(model: SpeechModel, waveform: np.ndarray, *,
                     sample_rate: int = SAMPLE_RATE, window_hop: int | None = None,
                     ) -> tuple[np.ndarray, np.ndarray]:
    """Every label's log-probability in each window :func:`predict_log_proba` scores.

    For inspecting the spotter: which windows of a sentence fire for which word.

    Args:
      model: a trained ``SpeechModel``.
      waveform: [T] mono samples at 16 kHz, int16 PCM or float in [-1, 1].
      sample_rate: the waveform's rate; anything but 16000 is an error.
      window_hop: samples between windows; ``None`` uses ``model.window_hop``.

    Returns:
      ``(ends [W], log_probs [W, 2 + K])``: the samples heard when each window is
      complete, and ``log p(label | window)`` over ``SILENCE``, ``UNKNOWN`` and then the
      model's keywords.
    """
    x = _check_waveform(waveform, sample_rate)
    hop = window_hop or model.window_hop
    windows = _windows(x, hop)
    padded, _ = _bucketed(windows)  # predict_log_proba's buckets: the same compilations
    log_probs = _window_labels(model.module, model.variables, jnp.asarray(padded))
    return _window_ends(len(x), hop), np.asarray(log_probs)[:len(windows)]


@functools.partial(jax.jit, static_argnames=("model", "temperature"))
def _pooled(model: nn.Module, variables, windows, valid, *, temperature: float):
    """[K] each keyword's sentence score ``log s_k``: its window log-probabilities pooled
    (``_pool``) over the ``valid`` windows, not renormalised."""
    keyword = jnp.where(valid[:, None], _keyword_log_probs(model, variables, windows), -jnp.inf)
    return _pool(keyword, temperature, axis=0)


@functools.partial(jax.jit, static_argnames=("model", "temperature"))
def _spot(model: nn.Module, variables, windows, valid, *, temperature: float):
    """Pooled windows per keyword, renormalised over intentions: [K] log-probabilities."""
    best = _pooled(model, variables, windows, valid, temperature=temperature)
    return best - jax.nn.logsumexp(best)


@functools.partial(jax.jit, static_argnames="temperature")
def _completed_best(scores, ends, observed, temperature: float):
    """Pooled score per keyword over the windows complete at each cut (``_pool``).

    Args:
      scores: [E, W, K] keyword log-probabilities of each window.
      ends: [E, W] samples heard when each window is complete (padding: never).
      observed: [E, F] samples heard at each cut.

    Returns:
      ``(best [E, F, K], available [E, F])``; ``best`` is ``-inf`` where no window is
      complete.
    """
    complete = ends[:, None, :] <= observed[:, :, None]                 # [E, F, W]
    best = _pool(jnp.where(complete[..., None], scores[:, None], -jnp.inf), temperature, axis=2)
    return best, jnp.any(complete, axis=-1)


@jax.jit
def _renormalised(scores, available):
    """``s_k - logsumexp_j s_j`` where available, ``UNAVAILABLE`` elsewhere."""
    safe = jnp.where(available[..., None], scores, 0.0)
    log_p = safe - jax.nn.logsumexp(safe, axis=-1, keepdims=True)
    return jnp.where(available[..., None], log_p, UNAVAILABLE)


def evaluate(model: SpeechModel, episodes: Episodes, scenario: Scenario,
             config: config_dict.ConfigDict) -> dict[str, float]:
    """The speech modality's figures: keyword and sentence level.

    Args:
      model: a trained ``SpeechModel`` (its record holds the test-speaker accuracy).
      episodes: the multimodal test set.
      scenario, config: as for ``predict_episodes``.

    Returns:
      ``keyword_accuracy`` (isolated words of the test speakers, all labels),
      ``sentence_accuracy``, ``mean_entropy_nats`` and ``mean_score_difference``
      (``jaxintent.metrics``: top-1 minus top-2 probability) over the available
      sentences, and ``available`` (their fraction).
    """
    log_probs, available = predict_episodes(model, episodes, scenario, config)
    log_p = jnp.asarray(log_probs)[np.asarray(available)]
    labels = jnp.asarray(np.asarray(episodes.labels)[np.asarray(available)])
    return {
        "keyword_accuracy": float(model.record.test_accuracy),
        "sentence_accuracy": float(metrics.accuracy(log_p, labels)),
        "mean_entropy_nats": float(jnp.mean(metrics.entropy(log_p))),
        "mean_score_difference": float(jnp.mean(metrics.score_difference(log_p))),
        "available": float(jnp.mean(available)),
    }
