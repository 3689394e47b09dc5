"""Honk's keyword-spotting networks in flax: ``cnn-trad-pool2`` and ``res8-narrow``.

Both take a batch of MFCC images ``[B, frames, 40]`` (time x coefficient) and return
logits ``[B, num_labels]``. They work on batches rather than one example because
res8's batch normalisation needs the batch statistics while training.
"""

from __future__ import annotations

import flax.linen as nn
import jax.numpy as jnp


class CnnTradPool2(nn.Module):
    """Sainath & Parada's cnn-trad-fpool3 as Honk's ``cnn-trad-pool2`` (its TF variant).

    conv 64 x (20 time x 8 freq) → ReLU → dropout → max-pool 2x2 → conv 64 x (10 x 4) →
    ReLU → dropout → linear. Valid convolutions: [101, 40] → [82, 33] → [41, 16] →
    [32, 13] x 64 = 26,624 features.

    Reference: T. Sainath, C. Parada, "Convolutional neural networks for small-footprint
    keyword spotting", Interspeech 2015; R. Tang, J. Lin, "Honk", arXiv:1710.06554.
    """

    num_labels: int
    maps: int = 64
    dropout: float = 0.5

    @nn.compact
    def __call__(self, features: jnp.ndarray, train: bool = False) -> jnp.ndarray:
        x = features[..., None]
        x = nn.Conv(self.maps, (20, 8), padding="VALID")(x)
        x = nn.Dropout(self.dropout, deterministic=not train)(nn.relu(x))
        x = nn.max_pool(x, (2, 2), strides=(2, 2))
        x = nn.Conv(self.maps, (10, 4), padding="VALID")(x)
        x = nn.Dropout(self.dropout, deterministic=not train)(nn.relu(x))
        return nn.Dense(self.num_labels)(x.reshape(x.shape[0], -1))


class Res8(nn.Module):
    """Tang & Lin's res8 (``res8-narrow`` with 19 maps), layer for layer as in Honk.

    conv 3x3 → ReLU → average-pool (4, 3), then ``layers`` times conv 3x3 → ReLU, with
    the input of every odd layer added back after every even one, each followed by
    batch norm without scale or shift; global mean pool; linear. No biases in the convs.

    Reference: R. Tang, J. Lin, "Deep residual learning for small-footprint keyword
    spotting", ICASSP 2018.
    """

    num_labels: int
    maps: int = 19
    layers: int = 6
    pool: tuple[int, int] = (4, 3)

    @nn.compact
    def __call__(self, features: jnp.ndarray, train: bool = False) -> jnp.ndarray:
        def conv(x):
            return nn.relu(nn.Conv(self.maps, (3, 3), padding="SAME", use_bias=False)(x))

        x = _mean_pool(conv(features[..., None]), self.pool)
        residual = x
        for i in range(1, self.layers + 1):
            x = conv(x)
            if i % 2 == 0:
                x = residual = x + residual
            # PyTorch's BatchNorm momentum 0.1 is flax's 0.9 (weight of the old average).
            x = nn.BatchNorm(use_running_average=not train, use_bias=False, use_scale=False,
                             momentum=0.9, epsilon=1e-5)(x)
        return nn.Dense(self.num_labels)(x.mean(axis=(1, 2)))


def _mean_pool(x: jnp.ndarray, window: tuple[int, int]) -> jnp.ndarray:
    """``nn.avg_pool(x, window, strides=window)`` (VALID) as a crop, reshape and mean.

    The same numbers; XLA:CPU differentiates the reshape far faster than the
    ``reduce_window`` that ``avg_pool`` lowers to (about a tenth of a res8 training step).
    """
    b, t, f, c = x.shape
    pt, pf = window
    x = x[:, :t // pt * pt, :f // pf * pf]
    return x.reshape(b, t // pt, pt, f // pf, pf, c).mean(axis=(2, 4))


MODELS = {
    "cnn-trad-pool2": CnnTradPool2,
    "res8-narrow": Res8,
}


def make_model(name: str, num_labels: int) -> nn.Module:
    """The flax module called ``name`` (a key of ``MODELS``) with ``num_labels`` outputs."""
    if name not in MODELS:
        raise ValueError(f"unknown speech model {name!r}; choose from {sorted(MODELS)}")
    return MODELS[name](num_labels=num_labels)


def flops_per_example(name: str, num_labels: int, frames: int = 101, coeffs: int = 40) -> int:
    """Multiply-accumulates x 2 of one forward pass (convolutions and the linear layer).

    The physical floor the benchmark compares against: pooling, ReLU and batch norm are
    memory-bound and left out.
    """
    m = make_model(name, num_labels)
    if isinstance(m, CnnTradPool2):
        t1, f1 = frames - 19, coeffs - 7
        t2, f2 = t1 // 2 - 9, f1 // 2 - 3
        macs = (t1 * f1 * 20 * 8 * m.maps + t2 * f2 * 10 * 4 * m.maps**2
                + t2 * f2 * m.maps * num_labels)
    else:
        t, f = frames // m.pool[0], coeffs // m.pool[1]
        macs = frames * coeffs * 9 * m.maps + m.layers * t * f * 9 * m.maps**2 \
            + m.maps * num_labels
    return 2 * macs
