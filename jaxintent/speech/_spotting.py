"""Sentence spotting: a keyword spotter trained on words, applied to whole sentences."""

from __future__ import annotations

import functools

import flax.linen as nn
import jax
import jax.numpy as jnp
import numpy as np
from ml_collections import config_dict

from jaxintent import metrics
from jaxintent.data.types import SAMPLE_RATE, Episodes
from jaxintent.modality import UNAVAILABLE
from jaxintent.scenario import Scenario
from jaxintent.speech._mfcc import mfcc
from jaxintent.speech._types import CLIP, SPECIAL_LABELS, SpeechModel, samples


def predict_log_proba(model: SpeechModel, waveform: np.ndarray, *,
                      sample_rate: int = SAMPLE_RATE, window_hop: int | None = None,
                      ) -> jnp.ndarray:
    """The intention distribution of one command sentence.

    The sentence is cut into one-second windows every ``window_hop`` samples (the last
    window ends with the sentence, so its tail is never skipped); all windows go through
    MFCC and the network in one batched call. For each intention k the score is its
    keyword's best window, ``s_k = max_w p(keyword_k | window w)``, and the result is
    ``log(s_k / sum_j s_j)``. Silence and unknown probability mass is dropped before
    renormalising: a sentence without any keyword still gets a distribution over
    intentions, flat only as far as its keyword scores are equal; the spotter never
    says "no intention". A sentence shorter than one second is zero-padded (centred) to
    one window.

    Args:
      model: a trained ``SpeechModel``.
      waveform: [T] mono samples at 16 kHz, int16 PCM or float in [-1, 1].
      sample_rate: the waveform's rate; anything but 16000 is an error.
      window_hop: samples between windows; ``None`` uses ``model.window_hop``.

    Returns:
      [K] log-probabilities over the model's intentions.
    """
    x = _check_waveform(waveform, sample_rate)
    windows = _windows(x, window_hop or model.window_hop)
    # Pad the window count to a power of two so that sentences of similar length share
    # one compilation; padded windows are masked out of the maximum.
    bucket = 1 << (len(windows) - 1).bit_length()
    valid = np.arange(bucket) < len(windows)
    padded = np.zeros((bucket, CLIP), np.float32)
    padded[:len(windows)] = windows
    return _spot(model.module, model.variables, jnp.asarray(padded), jnp.asarray(valid))


def predict_episodes(model: SpeechModel, episodes: Episodes, scenario: Scenario,
                     config: config_dict.ConfigDict) -> tuple[jnp.ndarray, jnp.ndarray]:
    """Speech log-probabilities for every episode of the multimodal test set.

    Args:
      model: a trained ``SpeechModel`` for this scenario's intentions.
      episodes: the test set; its ``speech`` holds one sentence per episode.
      scenario: must have the intentions the model was trained for.
      config: the speech section (uses ``window_hop_ms``).

    Returns:
      ``(log_probs [E, K], available [E] bool)``. A sentence that is empty, not mono or
      holds non-finite samples is unavailable: ``available`` is False and its row holds
      ``UNAVAILABLE`` (0.0) in every entry, which is no distribution; fusion ignores it
      through ``available`` (``jaxintent.modality``).
    """
    if tuple(model.intentions) != scenario.intention_names:
        raise ValueError(f"speech model was trained for intentions {list(model.intentions)}, "
                         f"but the scenario has {list(scenario.intention_names)}")
    hop = samples(config.window_hop_ms)
    k = len(model.intentions)
    rows, available = [], []
    for waveform in episodes.speech.audio:
        x = np.asarray(waveform)
        usable = x.ndim == 1 and x.size > 0 and bool(np.all(np.isfinite(x)))
        rows.append(predict_log_proba(model, x, window_hop=hop) if usable
                    else jnp.full((k,), UNAVAILABLE, jnp.float32))
        available.append(usable)
    return jnp.stack(rows) if rows else jnp.zeros((0, k)), jnp.asarray(available, bool)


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
    starts = np.arange(0, len(x) - CLIP + 1, hop)
    if starts[-1] != len(x) - CLIP:
        starts = np.append(starts, len(x) - CLIP)
    return np.lib.stride_tricks.sliding_window_view(x, CLIP)[starts]


@functools.partial(jax.jit, static_argnames="model")
def _spot(model: nn.Module, variables, windows, valid):
    """Best window per keyword, renormalised over intentions: [K] log-probabilities."""
    log_p = jax.nn.log_softmax(model.apply(variables, jax.vmap(mfcc)(windows), train=False))
    keyword = jnp.where(valid[:, None], log_p[:, len(SPECIAL_LABELS):], -jnp.inf)
    best = jnp.max(keyword, axis=0)
    return best - jax.nn.logsumexp(best)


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
