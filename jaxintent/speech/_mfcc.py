"""MFCC front end with Honk's settings, in pure JAX."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from jaxintent.data.types import SAMPLE_RATE

N_FFT = 480        # 30 ms window
HOP = 160          # 10 ms hop
N_MELS = 40
N_MFCC = 40
FMIN, FMAX = 20.0, 4000.0


def mel_filterbank(sample_rate: int = SAMPLE_RATE, n_fft: int = N_FFT, n_mels: int = N_MELS,
                   fmin: float = FMIN, fmax: float = FMAX) -> np.ndarray:
    """Slaney-style mel filterbank, the one ``librosa.filters.mel`` builds by default.

    Triangles on the Slaney mel scale (linear below 1 kHz, logarithmic above), each
    scaled to unit area (``norm="slaney"``).

    Returns:
      [n_mels, n_fft // 2 + 1] float64 weights on the ``rfft`` bins.
    """
    edges = _mel_edges(n_mels, fmin, fmax)
    return _triangles(edges, np.fft.rfftfreq(n_fft, 1.0 / sample_rate), np)


def _mel_edges(n_mels: int, fmin: float, fmax: float) -> np.ndarray:
    """[n_mels + 2] band edges in Hz, equally spaced on Slaney's mel scale."""
    def hz_to_mel(f):
        f = np.asarray(f, dtype=np.float64)
        return np.where(f >= 1000.0, 15.0 + np.log(np.maximum(f, 1e-10) / 1000.0)
                        / (np.log(6.4) / 27.0), 3.0 * f / 200.0)

    m = np.linspace(hz_to_mel(fmin), hz_to_mel(fmax), n_mels + 2)
    return np.where(m >= 15.0, 1000.0 * np.exp(np.log(6.4) / 27.0 * (m - 15.0)),
                    200.0 * m / 3.0)


def _triangles(edges: np.ndarray, bins, xp):
    """[n_mels, bins] unit-area triangles between ``edges`` at frequencies ``bins``."""
    ramps = edges[:, None] - bins[None, :]
    lower = -ramps[:-2] / np.diff(edges)[:-1, None]
    upper = ramps[2:] / np.diff(edges)[1:, None]
    weights = xp.maximum(0.0, xp.minimum(lower, upper))
    return weights * (2.0 / (edges[2:] - edges[:-2]))[:, None]


def dct_matrix(n: int = N_MELS, n_out: int = N_MFCC) -> np.ndarray:
    """Orthonormal DCT-II as a matrix: ``dct_matrix() @ x == scipy.fft.dct(x, norm="ortho")``.

    Returns:
      [n_out, n] float64.
    """
    k = np.arange(n_out)[:, None]
    basis = np.cos(np.pi * k * (2 * np.arange(n)[None, :] + 1) / (2 * n)) * np.sqrt(2.0 / n)
    basis[0] /= np.sqrt(2.0)
    return basis


_MEL = mel_filterbank().T.astype(np.float32)                     # [241, 40]
_DCT = dct_matrix().T.astype(np.float32)                         # [40, 40]
_WINDOW = (0.5 - 0.5 * np.cos(2 * np.pi * np.arange(N_FFT) / N_FFT)).astype(np.float32)


def num_frames(num_samples: int) -> int:
    """Frames that ``mfcc`` returns for ``num_samples`` samples (101 for one second)."""
    return 1 + num_samples // HOP


def warped_filterbank(warp) -> jnp.ndarray:
    """:func:`mel_filterbank` on a frequency axis scaled by ``warp`` (vocal-tract length
    perturbation, Jaitly & Hinton 2013): bin frequency f is read as ``warp · f``, so
    ``warp > 1`` moves formants down the mel bands as a longer vocal tract would.
    ``warp = 1`` is ``mel_filterbank().T``. Traceable in ``warp``.

    Returns:
      [n_fft // 2 + 1, 40] float32 weights.
    """
    edges = _mel_edges(N_MELS, FMIN, FMAX).astype(np.float32)
    bins = jnp.asarray(np.fft.rfftfreq(N_FFT, 1.0 / SAMPLE_RATE), jnp.float32) * warp
    return _triangles(edges, bins, jnp).T


def mfcc(waveform: jnp.ndarray, sample_rate: int = SAMPLE_RATE, *, warp=None) -> jnp.ndarray:
    """MFCCs of one mono waveform, with Honk's settings.

    Power spectrogram of periodic-Hann frames (n_fft 480, hop 160, centred: the signal is
    zero-padded by 240 samples each side, as ``librosa.stft(center=True)``), a 40-band
    Slaney mel filterbank from 20 Hz to 4 kHz, the natural log of the positive entries
    (zero stays zero, as in Honk), and an orthonormal DCT-II keeping 40 coefficients:
    ``c = D · log(M · |STFT(x)|²)``.

    Jit- and vmap-able: ``jax.vmap(mfcc)(clips)`` for a batch ``[B, T]``.

    Args:
      waveform: [T] samples; integer PCM is scaled by 1/32768, floats are taken as
        already in [-1, 1] (as ``librosa.load`` returns them).
      sample_rate: must be 16000 (the filterbank and frame sizes are Honk's for 16 kHz).
      warp: ``None`` for Honk's filterbank, or a (traced) frequency-warp factor for
        training-time vocal-tract length perturbation (``_mfcc.warped_filterbank``).

    Returns:
      [1 + T // 160, 40] float32 coefficients (101 frames for one second).

    >>> mfcc(jnp.zeros(16000)).shape
    (101, 40)
    """
    if sample_rate != SAMPLE_RATE:
        raise ValueError(f"mfcc: sample rate must be {SAMPLE_RATE} Hz, got {sample_rate}; "
                         "resample first (scipy.signal.resample_poly)")
    if waveform.ndim != 1:
        raise ValueError(f"mfcc takes one mono waveform [T], got shape {waveform.shape}; "
                         "use jax.vmap(mfcc) for a batch of clips")
    if waveform.shape[0] == 0:
        raise ValueError("mfcc: the waveform is empty")
    if jnp.issubdtype(waveform.dtype, jnp.integer):
        x = waveform.astype(jnp.float32) / 32768.0
    else:
        x = waveform.astype(jnp.promote_types(waveform.dtype, jnp.float32))
    frames = num_frames(x.shape[0])
    # Frame i is hop-blocks i, i+1, i+2 (480 = 3 x 160): three shifted slices of the
    # padded signal cut into blocks, which avoids a gather.
    blocks_needed = frames + N_FFT // HOP - 1
    pad_end = blocks_needed * HOP - x.shape[0] - N_FFT // 2
    blocks = jnp.pad(x, (N_FFT // 2, max(pad_end, N_FFT // 2)))[:blocks_needed * HOP]
    blocks = blocks.reshape(blocks_needed, HOP)
    framed = jnp.concatenate([blocks[j:j + frames] for j in range(N_FFT // HOP)], axis=-1)
    spectrum = jnp.fft.rfft(framed * _WINDOW[None, :], axis=-1)
    power = jnp.square(spectrum.real) + jnp.square(spectrum.imag)
    mel = power @ (_MEL if warp is None else warped_filterbank(warp))
    positive = mel > 0
    log_mel = jnp.where(positive, jnp.log(jnp.where(positive, mel, 1.0)), 0.0)
    return log_mel @ _DCT
