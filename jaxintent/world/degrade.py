"""Degraded sensing conditions, applied to raw recordings after they were generated.

A fixed Independent Opinion Pool trusts every classifier's own confidence; these
degradations make one modality worse than its classifier believes (a noisy microphone, a
miscalibrated eye tracker), the case learned reliability weights exist for.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from jaxintent.data.types import Episodes, GazeRecordings, Sentences


def mix_noise(sentences: Sentences, noise: np.ndarray, snr_db: float,
              rng: np.random.Generator) -> Sentences:
    """Mixes background noise into every sentence at a fixed signal-to-noise ratio.

    Args:
      sentences: the clean sentences.
      noise: [B, L] int16 noise recordings of the split being degraded
        (``jaxintent.world.evaluation_noise(config, split)``; not ``KeywordClips.noise``,
        which the keyword spotter trained on); each sentence takes a random recording at
        a random offset, tiled if the sentence is longer.
      snr_db: 10 log10(P_signal / P_noise), powers over the whole sentence.
      rng: the random stream.

    Returns:
      Sentences with the same texts and speakers; samples clipped to int16.
    """
    noise = np.asarray(noise, np.float64)
    if noise.ndim != 2 or len(noise) == 0:
        raise ValueError(f"noise: expected [B, L] recordings with B ≥ 1, got {noise.shape}")
    mixed = []
    for audio in sentences.audio:
        x = np.asarray(audio, np.float64)
        n = noise[rng.integers(len(noise))]
        n = np.roll(np.tile(n, -(-len(x) // len(n))), -rng.integers(len(n)))[: len(x)]
        p_signal, p_noise = np.mean(x**2), np.mean(n**2)
        gain = np.sqrt(p_signal / (p_noise * 10 ** (snr_db / 10))) if p_noise > 0 else 0.0
        mixed.append(np.clip(np.round(x + gain * n), -32768, 32767).astype(np.int16))
    return dataclasses.replace(sentences, audio=tuple(mixed))


def offset_gaze(recordings: GazeRecordings, offset_deg: float,
                rng: np.random.Generator) -> GazeRecordings:
    """Rotates every recording's gaze directions by ``offset_deg`` about a random axis.

    A calibration error of an eye tracker is a fixed rotation of all its gaze directions;
    each recording gets its own axis (perpendicular to its mean direction, so the whole
    angle shows), as if the tracker had been re-fitted badly before each session.
    """
    d = np.asarray(recordings.directions, np.float64)
    out = np.empty_like(d)
    angle = np.deg2rad(offset_deg)
    for i, rec in enumerate(d):
        mean = np.nanmean(rec, axis=0)
        mean /= np.linalg.norm(mean)
        axis = np.cross(mean, rng.normal(size=3))
        axis /= np.linalg.norm(axis)
        out[i] = _rotate(rec, axis, angle)
    return dataclasses.replace(recordings, directions=out.astype(recordings.directions.dtype))


def _rotate(v: np.ndarray, axis: np.ndarray, angle: float) -> np.ndarray:
    """Rodrigues' rotation of the rows of ``v`` (NaN rows stay NaN)."""
    cos, sin = np.cos(angle), np.sin(angle)
    return (v * cos + np.cross(axis, v) * sin
            + np.outer(v @ axis, axis) * (1 - cos))


def degrade_episodes(episodes: Episodes, *, noise: np.ndarray | None = None,
                     speech_snr_db: float | None = None, gaze_offset_deg: float | None = None,
                     rng: np.random.Generator) -> Episodes:
    """Applies the chosen degradations to a set of episodes (``None`` = leave clean).

    ``noise`` is mixed into the speech as in :func:`mix_noise`: pass the evaluation noise
    of the episodes' own split (:func:`jaxintent.world.evaluation_noise`).
    """
    speech, gaze = episodes.speech, episodes.gaze
    if speech_snr_db is not None:
        if noise is None:
            raise ValueError("speech_snr_db needs noise recordings to mix in")
        speech = mix_noise(speech, noise, speech_snr_db, rng)
    if gaze_offset_deg is not None:
        gaze = offset_gaze(gaze, gaze_offset_deg, rng)
    return dataclasses.replace(episodes, speech=speech, gaze=gaze)
