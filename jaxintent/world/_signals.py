"""Utterances and noise of the simulated kitchen, as float signals at 16 kHz.

:mod:`jaxintent.world.speech` composes them into keyword clips, sentences and noise
recordings; eSpeak NG itself is called in :mod:`jaxintent.world._espeak`.
"""

from __future__ import annotations

import numpy as np
from scipy import signal

from jaxintent.data.types import SAMPLE_RATE
from jaxintent.world._espeak import _ESPEAK_RATE, speak_words
from jaxintent.world._voices import _Voice

CLIP_SAMPLES = SAMPLE_RATE  # one second
NOISE_KINDS = ("white", "pink", "hum", "babble")
_FULL_SCALE = 32_768.0
_STUDIO_PEAK = 10 ** (-1 / 20)  # training recordings' peak at most -1 dBFS


def _speak_jittered(text: str, v: _Voice, config, rng, *, studio: bool = False) -> np.ndarray:
    """One utterance of ``v`` at 16 kHz (float, trimmed), with prosody and level jitter.

    ``studio``: recorded for training, with the gain kept below clipping (peak ≤ -1 dBFS);
    otherwise a loud talker may clip, as in the kitchen.
    """
    return _speak_aligned(text, v, config, rng, studio=studio)[0]


def _speak_aligned(text: str, v: _Voice, config, rng, *, studio: bool = False
                   ) -> tuple[np.ndarray, np.ndarray]:
    """:func:`_speak_jittered` with eSpeak's word boundaries: ``(speech, spans [W, 2])``,
    each word's ``[start, end)`` in the trimmed 16 kHz samples."""
    pitch = v.pitch + rng.uniform(-1, 1) * config.pitch_jitter
    rate = v.rate + rng.uniform(-1, 1) * config.rate_jitter_wpm
    level = v.level_dbfs + rng.uniform(-1, 1) * config.level_jitter_db
    raw, spans = speak_words(text, v.voice, pitch=pitch, pitch_range=v.pitch_range,
                             rate=rate, seed=int(rng.integers(2**31 - 1)))
    x = signal.resample_poly(raw / _FULL_SCALE, SAMPLE_RATE // 50, _ESPEAK_RATE // 50)
    first, last = _loud_span(x)
    speech = x[first:last]
    spans = np.clip(np.round(spans * SAMPLE_RATE / _ESPEAK_RATE).astype(np.int64) - first,
                    0, len(speech))
    speech = speech * 10 ** ((level - _rms_db(speech)) / 20)
    if studio and len(speech):
        speech = speech * min(1.0, _STUDIO_PEAK / np.abs(speech).max())
    return speech, spans


def _rms_db(x: np.ndarray) -> float:
    return 10 * np.log10(np.mean(np.square(x)) + 1e-20)


def _loud_span(x: np.ndarray, below_peak_db: float = 40.0) -> tuple[int, int]:
    """``[first, last)`` of the samples louder than ``below_peak_db`` under the peak."""
    loud = np.flatnonzero(np.abs(x) > np.abs(x).max() * 10 ** (-below_peak_db / 20)) \
        if len(x) else np.zeros(0, np.int64)
    return (int(loud[0]), int(loud[-1]) + 1) if loud.size else (0, len(x))


def _fit_to_clip(x: np.ndarray) -> np.ndarray:
    """Centres ``x`` in exactly one second (zero padding, or its central second)."""
    if len(x) >= CLIP_SAMPLES:
        start = (len(x) - CLIP_SAMPLES) // 2
        return x[start:start + CLIP_SAMPLES].copy()
    out = np.zeros(CLIP_SAMPLES)
    start = (CLIP_SAMPLES - len(x)) // 2
    out[start:start + len(x)] = x
    return out


def _to_pcm(x: np.ndarray) -> np.ndarray:
    return np.clip(np.round(x * _FULL_SCALE), -32768, 32767).astype(np.int16)


def _noise_recordings(config, rng) -> tuple[np.ndarray, np.ndarray]:
    """[B, L] int16 background-noise recordings and their [B] kinds."""
    kinds = [k for k in config.noise_kinds for _ in range(config.noise_per_kind)]
    length = int(round(config.noise_seconds * SAMPLE_RATE))
    noise = np.stack([_scaled_noise(k, length, config.noise_level_dbfs, config, rng)
                      for k in kinds]) if kinds else np.zeros((0, length))
    return _to_pcm(noise), np.asarray(kinds, dtype=str)


def _scaled_noise(kind: str, n: int, level_dbfs: float, config, rng) -> np.ndarray:
    """``n`` samples of noise ``kind`` with RMS ``level_dbfs``."""
    x = _noise(kind, n, config, rng)
    return x * 10 ** ((level_dbfs - _rms_db(x)) / 20)


def _noise(kind: str, n: int, config, rng) -> np.ndarray:
    """``n`` samples of one noise kind, at an arbitrary level.

    white: Gaussian. pink: white shaped to a 1/f power spectrum in the frequency domain.
    hum: mains hum, the fundamental and 7 harmonics with 1/h amplitudes (jittered) and
    random phases, over a white floor 30 dB down. babble: ``babble_talkers`` streams of
    ``babble_texts`` by ``babble_voices`` with random pauses, summed.
    """
    if kind == "white":
        return rng.standard_normal(n)
    if kind == "pink":
        spectrum = np.fft.rfft(rng.standard_normal(n))
        freqs = np.fft.rfftfreq(n)
        freqs[0] = freqs[1] if n > 1 else 1.0
        return np.fft.irfft(spectrum / np.sqrt(freqs), n)
    if kind == "hum":
        t = np.arange(n) / SAMPLE_RATE
        h = np.arange(1, 9)[:, None]
        amp = rng.uniform(0.5, 1.0, size=(8, 1)) / h
        phase = rng.uniform(0, 2 * np.pi, size=(8, 1))
        hum = np.sum(amp * np.sin(2 * np.pi * config.hum_hz * h * t + phase), axis=0)
        return hum + 10 ** (-30 / 20) * np.std(hum) * rng.standard_normal(n)
    if kind == "babble":
        out = np.zeros(n)
        for _ in range(config.babble_talkers):
            stream = [np.zeros(rng.integers(SAMPLE_RATE))]
            while sum(map(len, stream)) < n:
                v = _Voice(speaker="babble",
                           voice=config.babble_voices[rng.integers(len(config.babble_voices))],
                           pitch=rng.uniform(*config.pitch),
                           pitch_range=rng.uniform(*config.pitch_range),
                           rate=rng.uniform(*config.rate_wpm), level_dbfs=-20.0)
                text = config.babble_texts[rng.integers(len(config.babble_texts))]
                stream += [_speak_jittered(text, v, config, rng),
                           np.zeros(rng.integers(SAMPLE_RATE // 2))]
            out += np.concatenate(stream)[:n]
        return out
    raise ValueError(f"unknown noise kind {kind!r}; choose from {list(NOISE_KINDS)}")
