"""Training-time augmentation of one clip, after Honk, plus neighbouring words."""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp


class Augmentation(NamedTuple):
    """Training-time augmentation (static: part of the compiled step)."""

    max_shift: int        # samples
    noise_prob: float
    noise_max_gain: float
    context_prob: float
    context_shift: tuple[int, int]  # samples
    warp: tuple[float, float] = (1.0, 1.0)  # VTLP factor range (see ``mfcc``'s ``warp``)


def augment(clip, silent, left, right, noise, key, augmentation: Augmentation):
    """Augments one training clip [T] (float in [-1, 1]); ``left``/``right``: other clips.

    With probability ``context_prob`` each, a neighbouring word (another clip, shifted
    by ``context_shift`` samples) is added either side, as words surround a keyword in a
    sentence; then Honk's recipe: a zero-filled time shift and background noise.

    Args:
      clip: [T] the clip, float in [-1, 1].
      silent: scalar bool; a silence example keeps only the noise.
      left, right: [T] the candidate neighbouring words.
      noise: [B, L] int16 noise recordings, L ≥ T.
      key: PRNG key.
      augmentation: the settings.

    Returns:
      [T] the augmented clip, clipped to [-1, 1].
    """
    k_left, k_right, k_lshift, k_rshift, k_shift, k_noise = jax.random.split(key, 6)
    low, high = augmentation.context_shift
    for k_use, k_at, other, sign in ((k_left, k_lshift, left, -1), (k_right, k_rshift, right, 1)):
        at = sign * jax.random.randint(k_at, (), low, high + 1)
        clip = clip + (jax.random.uniform(k_use) < augmentation.context_prob) * _shift(other, at)
    clip = jnp.where(silent, 0.0, clip)
    clip = _shift(clip, jax.random.randint(k_shift, (), -augmentation.max_shift,
                                           augmentation.max_shift + 1))
    k_which, k_start, k_gain, k_use = jax.random.split(k_noise, 4)
    segment = _noise_segment(noise, k_which, k_start, clip.shape[0])
    gain = jax.random.uniform(k_gain) * augmentation.noise_max_gain
    mix = silent | (jax.random.uniform(k_use) < augmentation.noise_prob)
    return jnp.clip(clip + jnp.where(mix, gain, 0.0) * segment, -1.0, 1.0)


def _shift(x, shift):
    """``x`` delayed by ``shift`` samples (advanced if negative), zero-filled."""
    source = jnp.arange(x.shape[0]) - shift
    inside = (source >= 0) & (source < x.shape[0])
    return jnp.where(inside, x[jnp.clip(source, 0, x.shape[0] - 1)], 0.0)


def _noise_segment(noise, k_which, k_start, length):
    which = jax.random.randint(k_which, (), 0, noise.shape[0])
    start = jax.random.randint(k_start, (), 0, noise.shape[1] - length + 1)
    return jax.lax.dynamic_slice(noise, (which, start), (1, length))[0] / 32768.0
