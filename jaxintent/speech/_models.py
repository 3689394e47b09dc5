"""Honk's keyword-spotting networks in flax: ``cnn-trad-pool2`` and ``res8-narrow``.

Both take a batch of MFCC images ``[B, frames, 40]`` (time x coefficient) and return
logits ``[B, num_labels]``. They work on batches rather than one example because
res8's batch normalisation needs the batch statistics while training.
"""

from __future__ import annotations

import functools

import flax.linen as nn
import jax
import jax.numpy as jnp
from jax import lax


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
        x = _max_pool(x, (2, 2))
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
        def conv(x, **kw):
            return nn.relu(nn.Conv(self.maps, (3, 3), padding="SAME", use_bias=False, **kw)(x))

        x = _mean_pool(conv(features[..., None], conv_general_dilated=_one_channel_conv),
                       self.pool)
        residual = x
        for i in range(1, self.layers + 1):
            x = conv(x)
            if i % 2 == 0:
                x = residual = x + residual
            # PyTorch's BatchNorm momentum 0.1 is flax's 0.9 (weight of the old average).
            x = nn.BatchNorm(use_running_average=not train, use_bias=False, use_scale=False,
                             momentum=0.9, epsilon=1e-5)(x)
        return nn.Dense(self.num_labels)(x.mean(axis=(1, 2)))


_NHWC = ("NHWC", "HWIO", "NHWC")


def _one_channel_conv(lhs, rhs, window_strides, padding, lhs_dilation=None,
                      rhs_dilation=None, dimension_numbers=None, feature_group_count=1,
                      precision=None) -> jnp.ndarray:
    """``nn.Conv``'s ``conv_general_dilated`` for a one-channel input (SAME, unit strides).

    The forward pass sums the input's shifted copies weighted by the kernel's taps, which
    XLA fuses with the ReLU and pooling that follow instead of writing the [B, 101, 40,
    19] activations of a convolution; the backward pass is ``lax.conv_general_dilated``'s.
    On a 2-core AMD EPYC (jax 0.10.2) res8's training step (network only, batch 64) takes
    77 ms with it against 135 ms with ``lax.conv_general_dilated``, with the same numbers
    to float32 rounding (``tests/speech/test_fast_layers.py``).
    """
    del precision  # products and sums in full float32, as with precision HIGHEST
    ones = (1,) * (lhs.ndim - 2)
    if (lhs.shape[-1] != 1 or padding != "SAME" or tuple(window_strides) != ones
            or tuple(lhs_dilation or ones) != ones or tuple(rhs_dilation or ones) != ones
            or feature_group_count != 1
            or dimension_numbers != lax.conv_dimension_numbers(lhs.shape, rhs.shape, _NHWC)):
        raise ValueError("_one_channel_conv: one-channel NHWC input, SAME padding, unit "
                         "strides and dilations only")
    return _shifted_conv(lhs, rhs)


@jax.custom_vjp
def _shifted_conv(x: jnp.ndarray, kernel: jnp.ndarray) -> jnp.ndarray:
    """SAME convolution of ``x`` [B, H, W, 1] with ``kernel`` [kh, kw, 1, O]: [B, H, W, O]."""
    kh, kw = kernel.shape[:2]
    _, h, w, _ = x.shape
    x = jnp.pad(x, ((0, 0), ((kh - 1) // 2, kh // 2), ((kw - 1) // 2, kw // 2), (0, 0)))
    out = jnp.zeros((), x.dtype)
    for i in range(kh):
        for j in range(kw):
            out = out + x[:, i:i + h, j:j + w] * kernel[i:i + 1, j:j + 1]
    return out


def _shifted_conv_fwd(x, kernel):
    return _shifted_conv(x, kernel), (x, kernel)


def _shifted_conv_bwd(residuals, g):
    # The summed form's own gradient is nine full-size reductions: far slower.
    _, vjp = jax.vjp(functools.partial(lax.conv_general_dilated, window_strides=(1, 1),
                                       padding="SAME", dimension_numbers=_NHWC), *residuals)
    return vjp(g)


_shifted_conv.defvjp(_shifted_conv_fwd, _shifted_conv_bwd)


def _mean_pool(x: jnp.ndarray, window: tuple[int, int]) -> jnp.ndarray:
    """``nn.avg_pool(x, window, strides=window)`` (VALID) as a crop, reshape and mean.

    The same numbers; XLA:CPU differentiates the reshape far faster than the
    ``reduce_window`` that ``avg_pool`` lowers to (about a tenth of a res8 training step).
    """
    b, t, f, c = x.shape
    pt, pf = window
    x = x[:, :t // pt * pt, :f // pf * pf]
    return x.reshape(b, t // pt, pt, f // pf, pf, c).mean(axis=(2, 4))


def _max_pool(x: jnp.ndarray, window: tuple[int, int]) -> jnp.ndarray:
    """``nn.max_pool(x, window, strides=window)`` (VALID) as a crop, reshape and maximum.

    The same forward numbers. The gradient is shared among a window's tied maxima instead
    of going to one of them; after ReLU and dropout ties are zeros, whose gradient is zero
    either way (cut off by the ReLU or the dropout mask), so the training step is the
    same. XLA:CPU differentiates ``max_pool``'s ``reduce_window`` with an argmax and a
    scatter: cnn-trad-pool2's training step (network only, batch 64, 2-core AMD EPYC, jax
    0.10.2) takes 600 ms with this against 920 ms with ``max_pool``.
    """
    b, t, f, c = x.shape
    pt, pf = window
    x = x[:, :t // pt * pt, :f // pf * pf]
    return x.reshape(b, t // pt, pt, f // pf, pf, c).max(axis=(2, 4))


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
