"""Quality signals of a sentence: a blind SNR estimate and the spotter's keyword margin.

Both are read from the sentence alone (never from the noise that was mixed in), for
fusion weights that follow the context (:mod:`jaxintent.reliability`).
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
from ml_collections import config_dict

from jaxintent.data.types import SAMPLE_RATE, Episodes
from jaxintent.modality import UNAVAILABLE
from jaxintent.scenario import Scenario
from jaxintent.speech._spotting import (
    _bucketed,
    _check_intentions,
    _check_temperature,
    _check_waveform,
    _pooled,
    _usable,
    _windows,
)
from jaxintent.speech._types import SpeechModel, samples

QUALITY_NAMES = ("snr_db", "keyword_margin")
# Speech is near stationary over 20-30 ms; 10 ms hops give 100 powers per second.
FRAME_MS, FRAME_HOP_MS = 25.0, 10.0
SNR_RANGE_DB = (-20.0, 60.0)
# -100 dB re full scale, about int16's quantisation noise: digital silence is no division
# by zero (pauses of it read as the top of SNR_RANGE_DB, an all-zero sentence as 0 dB).
_TINY_POWER = 1e-10


def estimate_snr_db(waveform, *, sample_rate: int = SAMPLE_RATE) -> float:
    """A blind estimate of a sentence's signal-to-noise ratio from its frame powers (dB).

    Frames of 25 ms every 10 ms; with ``P10`` and ``P90`` the 10th and 90th percentiles of
    their mean powers, ``snr = 10 log10(max(P90 - P10, tiny) / max(P10, tiny))``, clipped
    to ``[-20, 60]`` dB. Speech pauses (between words, before and after the sentence)
    give the quietest frames the noise floor alone, so ``P10`` estimates the noise power
    without knowing where the speech is; ``P90`` is the power of loud speech frames plus
    noise. Percentiles rather than the minimum and maximum keep a click or a dropout from
    deciding it.

    It is an estimate, with biases: it measures the SNR of the loud speech frames, above
    the whole-sentence SNR of :func:`jaxintent.world.degrade.mix_noise` (which counts the
    pauses as signal-free time) by roughly the speech's peak-to-average ratio and the
    share of pauses; the 10th percentile of a fluctuating noise lies below its mean (for
    white noise, by about 0.4 dB in 400-sample frames), which raises the estimate a
    little; pure noise still reads about -7 dB (its frame powers spread), not ``-inf``;
    and a sentence with speech in more than 90 % of its frames hears speech in ``P10``,
    which lowers the estimate. It orders sentences by how noisy they are, which is what a
    fusion weight needs, rather than measuring a calibrated SNR.

    Args:
      waveform: [T] mono samples, int16 PCM or float in [-1, 1]; a sentence shorter than
        one frame is one frame.
      sample_rate: the waveform's rate (Hz).

    Returns:
      The estimate in dB, in ``[-20, 60]``.
    """
    x = np.asarray(waveform)
    x = x / 32768.0 if np.issubdtype(x.dtype, np.integer) else x.astype(np.float64)
    frame = int(round(FRAME_MS * sample_rate / 1000))
    hop = int(round(FRAME_HOP_MS * sample_rate / 1000))
    frames = (x[None] if len(x) <= frame
              else np.lib.stride_tricks.sliding_window_view(x, frame)[::hop])
    power = np.mean(np.square(frames, dtype=np.float64), axis=-1)
    p10, p90 = np.percentile(power, [10, 90])
    snr = 10 * np.log10(max(p90 - p10, _TINY_POWER) / max(p10, _TINY_POWER))
    return float(np.clip(snr, *SNR_RANGE_DB))


def keyword_scores(model: SpeechModel, waveform, *, window_hop: int | None = None,
                   pool_temperature: float | None = None) -> np.ndarray:
    """[K] each keyword's pooled sentence score ``s_k`` (a probability, not renormalised).

    ``s_k = exp(pool_w log p(keyword_k | window w))`` over the windows of
    :func:`jaxintent.speech.predict_log_proba`, with its pooling rule (the best window,
    or the soft maximum at ``pool_temperature`` τ > 0, which may exceed the best window's
    probability a little); ``predict_log_proba`` is ``log(s_k / sum_j s_j)``.
    """
    x = _check_waveform(waveform, SAMPLE_RATE)
    tau = _check_temperature(model.pool_temperature if pool_temperature is None
                             else pool_temperature)
    padded, valid = _bucketed(_windows(x, window_hop or model.window_hop))
    return np.exp(np.asarray(_pooled(model.module, model.variables, jnp.asarray(padded),
                                     jnp.asarray(valid), temperature=tau), np.float64))


def quality(model: SpeechModel, episodes: Episodes, scenario: Scenario,
            config: config_dict.ConfigDict) -> np.ndarray:
    """``snr_db`` and ``keyword_margin`` of every episode's sentence.

    * ``snr_db``: :func:`estimate_snr_db`, in ``[-20, 60]`` dB.
    * ``keyword_margin``: ``s_(1) - s_(2)``, the best keyword's pooled score minus the
      second best's (:func:`keyword_scores`, the classifier's windows and pooling). Unlike
      the top-1 minus top-2 of the renormalised distribution it keeps "no keyword was
      heard at all": two small scores give a small margin, however their ratio falls.
      In ``[0, 1]`` at τ = 0.

    Args:
      model, episodes, scenario, config: as for :func:`jaxintent.speech.predict_episodes`
        (uses ``window_hop_ms`` and ``pool_temperature``).

    Returns:
      [E, 2] float32; an unusable sentence (empty, not mono or non-finite, which
      ``predict_episodes`` marks unavailable) has a row of ``UNAVAILABLE``.
    """
    _check_intentions(model, scenario)
    hop = samples(config.window_hop_ms)
    tau = _check_temperature(config.pool_temperature)
    rows = np.full((len(episodes.speech.audio), len(QUALITY_NAMES)), UNAVAILABLE, np.float32)
    for i, waveform in enumerate(episodes.speech.audio):
        x = np.asarray(waveform)
        if not _usable(x):
            continue
        s = np.sort(keyword_scores(model, x, window_hop=hop, pool_temperature=tau))[::-1]
        rows[i] = estimate_snr_db(x), s[0] - (s[1] if len(s) > 1 else 0.0)
    return rows
