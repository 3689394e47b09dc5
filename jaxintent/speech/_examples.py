"""The spotter's examples: epochs and evaluation sets composed from the clips, and
batched feature and accuracy computation."""

from __future__ import annotations

import functools
from typing import NamedTuple

import flax.linen as nn
import jax
import jax.numpy as jnp
import numpy as np

from jaxintent.speech._mfcc import mfcc
from jaxintent.speech._types import CLIP


class _Pool(NamedTuple):
    """One split's examples, by kind (indices into the clips)."""

    keywords: np.ndarray  # [n_k] clips of a keyword
    unknown: np.ndarray   # [n_u] clips of another word
    label: np.ndarray     # [N] every clip's label


def _restricted(pool: _Pool, keep: np.ndarray) -> _Pool:
    """``pool`` with only the clips where ``keep`` [N] holds."""
    return _Pool(pool.keywords[keep[pool.keywords]], pool.unknown[keep[pool.unknown]],
                 pool.label)


def _eval_set(key, audio, noise, pool: _Pool, config) -> tuple[np.ndarray, np.ndarray]:
    """A dev or test set, drawn once: MFCC features [n, frames, 40] and labels [n]."""
    index, silent, y = _compose(key, *pool, config)
    return _features(_clean_examples(audio, noise, index, silent, key, config),
                     config.eval_batch_size), y


def _host_rng(key: jax.Array) -> np.random.Generator:
    return np.random.default_rng(np.asarray(jax.random.key_data(key)).tolist())


def _compose(key, keyword_idx: np.ndarray, unknown_idx: np.ndarray, label: np.ndarray,
             config):
    """One epoch's (or eval set's) examples: clip index, is-silence flag, label.

    All keyword clips, plus unknown clips (drawn without replacement while there are
    enough) and silence examples, each ``*_fraction`` of the total.
    """
    rng = _host_rng(key)
    keyword_share = 1.0 - config.silence_fraction - config.unknown_fraction
    n_unknown = round(len(keyword_idx) * config.unknown_fraction / keyword_share)
    n_silence = round(len(keyword_idx) * config.silence_fraction / keyword_share)
    unknown = rng.choice(unknown_idx, n_unknown, replace=len(unknown_idx) < n_unknown) \
        if len(unknown_idx) else np.zeros(0, np.int64)
    index = np.concatenate([keyword_idx, unknown, np.zeros(n_silence, np.int64)])
    silent = np.arange(len(index)) >= len(keyword_idx) + len(unknown)
    return index, silent, np.where(silent, 0, label[index]).astype(np.int32)


def _clean_examples(audio, noise, index, silent, key, config) -> np.ndarray:
    """Dev/test waveforms [n, T]: clean clips, and silence as noise at a random gain."""
    rng = _host_rng(jax.random.fold_in(key, 1))
    waves = audio[index] / 32768.0
    for i in np.flatnonzero(silent):
        which, start = rng.integers(len(noise)), rng.integers(noise.shape[1] - CLIP + 1)
        waves[i] = rng.uniform(0, config.noise_max_gain) * noise[which, start:start + CLIP] \
            / 32768.0
    return waves.astype(np.float32)


@functools.partial(jax.jit, static_argnames="model")
def _logits(model: nn.Module, variables, features):
    return model.apply(variables, features, train=False)


@jax.jit
def _mfcc_batch(waves):
    return jax.vmap(mfcc)(waves)


def _batched(fn, x: np.ndarray, batch: int) -> np.ndarray:
    """``fn`` over ``x`` in fixed-size batches (the last one zero-padded): one compile."""
    out = []
    for start in range(0, len(x), batch):
        chunk = x[start:start + batch]
        padded = np.concatenate([chunk, np.zeros((batch - len(chunk),) + chunk.shape[1:],
                                                 chunk.dtype)])
        out.append(np.asarray(fn(jnp.asarray(padded)))[:len(chunk)])
    return np.concatenate(out) if out else np.zeros((0,))


def _features(waves: np.ndarray, batch: int) -> np.ndarray:
    return _batched(_mfcc_batch, waves, batch)


def _accuracy(model, variables, features, labels, batch: int) -> float:
    logits = _batched(functools.partial(_logits, model, variables), features, batch)
    return float(np.mean(np.argmax(logits, axis=-1) == labels))
