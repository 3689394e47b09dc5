"""Utterances and noise of the simulated kitchen, as float signals at 16 kHz.

:mod:`jaxintent.world.speech` composes them into keyword clips, sentences and noise
recordings; eSpeak NG itself is called in :mod:`jaxintent.world._espeak`. Each step comes
in two halves so that the waveforms can be made elsewhere without changing a draw: the
draws from ``rng`` (:func:`_prosody`, :func:`_noise_draws`) and the pure rest
(:func:`jaxintent.world._espeak.utter`, :func:`_noise_from`).
"""

from __future__ import annotations

from concurrent.futures import Future

import numpy as np

from jaxintent.data.types import SAMPLE_RATE
from jaxintent.world import _espeak, _pool
from jaxintent.world._espeak import _FULL_SCALE, Utterance, _rms_db
from jaxintent.world._voices import _Voice

CLIP_SAMPLES = SAMPLE_RATE  # one second
NOISE_KINDS = ("white", "pink", "hum", "babble")
if _espeak.SAMPLE_RATE != SAMPLE_RATE:
    raise ImportError("jaxintent.world._espeak.SAMPLE_RATE must equal "
                      "jaxintent.data.types.SAMPLE_RATE")


def _prosody(text: str, v: _Voice, config, rng, *, studio: bool = False) -> Utterance:
    """The draws of one utterance of ``v``: its pitch, rate and level jitter and seed;
    :func:`jaxintent.world._espeak.utter` speaks it (16 kHz float, trimmed, with eSpeak's
    word boundaries).

    ``studio``: recorded for training, with the gain kept below clipping (peak ≤ -1 dBFS);
    otherwise a loud talker may clip, as in the kitchen.
    """
    pitch = v.pitch + rng.uniform(-1, 1) * config.pitch_jitter
    rate = v.rate + rng.uniform(-1, 1) * config.rate_jitter_wpm
    level = v.level_dbfs + rng.uniform(-1, 1) * config.level_jitter_db
    return Utterance(text=text, voice=v.voice, pitch=pitch, pitch_range=v.pitch_range,
                     rate=rate, seed=int(rng.integers(2**31 - 1)), level_dbfs=level,
                     studio=studio)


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


def _noise_recordings(config, rng, synth=_pool.INLINE) -> tuple[np.ndarray, np.ndarray]:
    """[B, L] int16 background-noise recordings and their [B] kinds."""
    kinds = [k for k in config.noise_kinds for _ in range(config.noise_per_kind)]
    length = int(round(config.noise_seconds * SAMPLE_RATE))
    noise = np.stack([_scaled_noise(k, length, config.noise_level_dbfs, config, rng, synth)
                      for k in kinds]) if kinds else np.zeros((0, length))
    return _to_pcm(noise), np.asarray(kinds, dtype=str)


def _scaled_noise(kind: str, n: int, level_dbfs: float, config, rng,
                  synth=_pool.INLINE) -> np.ndarray:
    """``n`` samples of noise ``kind`` with RMS ``level_dbfs``."""
    return _scaled(_noise(kind, n, config, rng, synth), level_dbfs)


def _scaled(x: np.ndarray, level_dbfs: float) -> np.ndarray:
    return x * 10 ** ((level_dbfs - _rms_db(x)) / 20)


def _noise(kind: str, n: int, config, rng, synth=_pool.INLINE) -> np.ndarray:
    """``n`` samples of one noise kind, at an arbitrary level.

    white: Gaussian. pink: white shaped to a 1/f power spectrum in the frequency domain.
    hum: mains hum, the fundamental and 7 harmonics with 1/h amplitudes (jittered) and
    random phases, over a white floor 30 dB down. babble: ``babble_talkers`` streams of
    ``babble_texts`` by ``babble_voices`` with random pauses, summed (spoken by ``synth``).
    """
    return _noise_from(kind, n, config, _noise_draws(kind, n, config, rng, synth))


def _noise_draws(kind: str, n: int, config, rng, synth=_pool.INLINE):
    """Everything :func:`_noise` draws from ``rng``, in its order; :func:`_noise_from`
    makes the samples from it (babble: the samples themselves)."""
    if kind in ("white", "pink"):
        return rng.standard_normal(n)
    if kind == "hum":
        amp = rng.uniform(0.5, 1.0, size=(8, 1))
        phase = rng.uniform(0, 2 * np.pi, size=(8, 1))
        return amp, phase, rng.standard_normal(n)
    if kind == "babble":
        return _babble(n, config, rng, synth)
    raise ValueError(f"unknown noise kind {kind!r}; choose from {list(NOISE_KINDS)}")


def _noise_from(kind: str, n: int, config, draws) -> np.ndarray:
    if kind == "pink":
        spectrum = np.fft.rfft(draws)
        freqs = np.fft.rfftfreq(n)
        freqs[0] = freqs[1] if n > 1 else 1.0
        return np.fft.irfft(spectrum / np.sqrt(freqs), n)
    if kind == "hum":
        amp, phase, white = draws
        t = np.arange(n) / SAMPLE_RATE
        h = np.arange(1, 9)[:, None]
        hum = np.sum(amp / h * np.sin(2 * np.pi * config.hum_hz * h * t + phase), axis=0)
        return hum + 10 ** (-30 / 20) * np.std(hum) * white
    return draws  # white, babble


def _babble(n: int, config, rng, synth) -> np.ndarray:
    """``babble_talkers`` streams of utterances and pauses, each until it is ``n`` long.

    A talker's next utterance is drawn only while the stream is short, which only its
    waveforms tell. In parallel the draws run ahead by the utterances the talker will
    probably need (from their words and rates), all spoken at once; those it turns out
    not to need are undrawn (``rng`` rewound to before the first of them), so ``rng``
    ends where the serial loop leaves it.
    """
    out = np.zeros(n)
    for _ in range(config.babble_talkers):
        stream = [np.zeros(rng.integers(SAMPLE_RATE))]
        filled = len(stream[0])
        while filled < n:
            ahead: list[tuple[dict, Future, int]] = []  # (rng state, its speech, pause)
            guess = filled
            while not ahead or (synth.parallel and guess < n):
                state = rng.bit_generator.state
                v = _Voice(speaker="babble",
                           voice=config.babble_voices[rng.integers(len(config.babble_voices))],
                           pitch=rng.uniform(*config.pitch),
                           pitch_range=rng.uniform(*config.pitch_range),
                           rate=rng.uniform(*config.rate_wpm), level_dbfs=-20.0)
                text = config.babble_texts[rng.integers(len(config.babble_texts))]
                said = synth.submit(_prosody(text, v, config, rng))
                pause = rng.integers(SAMPLE_RATE // 2)
                ahead.append((state, said, pause))
                guess += len(text.split()) * 60 / v.rate * SAMPLE_RATE + pause
            for i, (state, said, pause) in enumerate(ahead):
                if filled >= n:
                    rng.bit_generator.state = state
                    for _, unneeded, _ in ahead[i:]:
                        unneeded.cancel()
                    break
                speech = said.result()[0]
                stream += [speech, np.zeros(pause)]
                filled += len(speech) + pause
        out += np.concatenate(stream)[:n]
    return out
