"""The MFCC front end against librosa (Honk's settings) and scipy's DCT."""

import jax
import jax.numpy as jnp
import librosa
import numpy as np
import pytest
import scipy.fft

from jaxintent import speech
from jaxintent.world import speech as world_speech
from jaxintent.world.speech import SAMPLE_RATE


def _librosa_mfcc(x: np.ndarray) -> np.ndarray:
    """Honk's audio_preprocess in float64: mel power spectrogram, log of positives, DCT."""
    y = x.astype(np.float64) / 32768 if x.dtype == np.int16 else x.astype(np.float64)
    mel = librosa.feature.melspectrogram(y=y, sr=16000, n_fft=480, hop_length=160,
                                         n_mels=40, fmin=20, fmax=4000)
    log_mel = np.where(mel > 0, np.log(np.where(mel > 0, mel, 1.0)), 0.0)
    return scipy.fft.dct(log_mel, type=2, axis=0, norm="ortho").T


def _words() -> np.ndarray:
    out = np.zeros((2, SAMPLE_RATE), np.int16)
    for i, (word, voice) in enumerate((("tomato", "en-us+f2"), ("dressing", "en+m2"))):
        raw = world_speech.speak(word, voice)
        x = np.asarray(scipy.signal.resample_poly(raw.astype(float), 320, 441), np.float64)
        out[i, 2000:2000 + len(x)] = np.round(x[:SAMPLE_RATE - 2000])
    return out


def _noise() -> np.ndarray:
    rng = np.random.default_rng(0)
    white = 0.1 * rng.standard_normal(SAMPLE_RATE)
    pink = np.fft.irfft(np.fft.rfft(white) / np.sqrt(np.arange(SAMPLE_RATE // 2 + 1) + 1.0))
    return np.stack([white, 3 * pink]).astype(np.float32)


@pytest.mark.parametrize("make", [_words, _noise], ids=["words", "noise"])
def test_mfcc_matches_librosa(make):
    clips = make()
    ours = np.asarray(jax.jit(jax.vmap(speech.mfcc))(jnp.asarray(clips)))
    assert ours.shape == (2, 101, 40) and ours.dtype == np.float32
    for got, x in zip(ours, clips, strict=True):
        want = _librosa_mfcc(x)
        # Relative to the clip's largest coefficient: single coefficients near zero carry
        # float32 rounding of the larger ones.
        assert np.max(np.abs(got - want)) / np.max(np.abs(want)) <= 1e-4


def test_mfcc_of_any_length_and_dtype():
    x = _words()[0]
    short = np.asarray(speech.mfcc(jnp.asarray(x[:12345])))
    assert short.shape == (speech.num_frames(12345), 40) == (78, 40)
    np.testing.assert_allclose(short, _librosa_mfcc(x[:12345]), atol=1e-4 * np.abs(short).max())
    # int16 PCM and the same samples as floats in [-1, 1] give the same coefficients.
    np.testing.assert_allclose(speech.mfcc(jnp.asarray(x)),
                               speech.mfcc(jnp.asarray(x / 32768.0, jnp.float32)), atol=1e-5)


def test_filterbank_and_dct_are_the_references():
    fb = librosa.filters.mel(sr=16000, n_fft=480, n_mels=40, fmin=20, fmax=4000)
    np.testing.assert_allclose(speech.mel_filterbank(), fb, rtol=1e-5, atol=1e-9)
    x = np.random.default_rng(1).standard_normal(40)
    np.testing.assert_allclose(speech.dct_matrix() @ x, scipy.fft.dct(x, norm="ortho"),
                               rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize(("waveform", "rate", "match"), [
    (np.zeros(16000, np.float32), 8000, "16000 Hz"),
    (np.zeros((16000, 2), np.float32), 16000, "mono"),
    (np.zeros(0, np.float32), 16000, "empty"),
])
def test_mfcc_rejects_bad_input(waveform, rate, match):
    with pytest.raises(ValueError, match=match):
        speech.mfcc(jnp.asarray(waveform), sample_rate=rate)


def test_warped_filterbank_is_the_filterbank_at_one_and_moves_bands_with_the_warp():
    from jaxintent.speech._mfcc import warped_filterbank

    np.testing.assert_allclose(np.asarray(warped_filterbank(jnp.float32(1.0))),
                               speech.mel_filterbank().T, atol=1e-6)
    # A pure tone's strongest band: a warp above 1 reads it as higher (a longer vocal
    # tract moves formants down), so the same tone lands in a higher band.
    tone = jnp.asarray(0.1 * np.sin(2 * np.pi * 1000 * np.arange(16000) / 16000), jnp.float32)
    peak = {w: int(np.argmax(np.asarray(speech.mfcc(tone, warp=jnp.float32(w))
                                        @ np.linalg.inv(speech.dct_matrix().T)).mean(0)))
            for w in (0.9, 1.0, 1.1)}
    assert peak[0.9] < peak[1.0] < peak[1.1], peak
