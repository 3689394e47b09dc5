"""The networks' fast layers against the flax/lax layers they stand for.

``_one_channel_conv`` (res8's first convolution) and ``_max_pool`` (cnn-trad-pool2's
pooling) are reformulations for XLA:CPU's sake; the networks built on them must compute
what ``nn.Conv`` with ``lax.conv_general_dilated`` and ``nn.max_pool`` compute: outputs,
gradients and a whole training step, from the same parameters and key.

Tolerance: the reformulations add the same products in another order, so they differ by
float32 rounding of sums of up to ~10^3 terms here (relative ~1e-6); rtol 1e-5 with atol
1e-5 (for values near zero) allows that, and a wrong tap, padding or pooling window is
off by O(1).
"""

import contextlib

import flax.linen as nn
import jax
import jax.numpy as jnp
import numpy as np
import optax
import pytest
from jax import lax

from jaxintent import speech
from jaxintent.speech import _models, _train
from jaxintent.speech._augment import Augmentation
from tests.helpers import assert_close

TOL = {"rtol": 1e-5, "atol": 1e-5}
NHWC = ("NHWC", "HWIO", "NHWC")


class ReferenceRes8(_models.Res8):
    """res8 as it was written with flax's layers (a class of its own: its jitted
    functions never share a cache entry with the fast model's)."""


class ReferenceCnnTradPool2(_models.CnnTradPool2):
    """cnn-trad-pool2 as it was written with flax's layers."""


REFERENCES = {"res8-narrow": ReferenceRes8, "cnn-trad-pool2": ReferenceCnnTradPool2}


@contextlib.contextmanager
def flax_layers():
    """Within, the models trace with ``nn.Conv``'s own convolution and ``nn.max_pool``."""
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(_models, "_one_channel_conv", lax.conv_general_dilated)
        patch.setattr(_models, "_max_pool",
                      lambda x, window: nn.max_pool(x, window, strides=window))
        yield


def test_one_channel_conv_is_lax_convolution():
    x = jax.random.normal(jax.random.key(0), (2, 11, 7, 1))
    kernel = jax.random.normal(jax.random.key(1), (3, 3, 1, 5))
    g = jax.random.normal(jax.random.key(2), (2, 11, 7, 5))

    def lax_conv(x, k):
        return lax.conv_general_dilated(x, k, (1, 1), "SAME", dimension_numbers=NHWC)

    def fast_conv(x, k):
        return _models._one_channel_conv(x, k, (1, 1), "SAME", (1, 1), (1, 1),
                                         lax.conv_dimension_numbers(x.shape, k.shape, NHWC))

    out, vjp = jax.vjp(jax.jit(fast_conv), x, kernel)
    ref, ref_vjp = jax.vjp(lax_conv, x, kernel)
    assert out.shape == ref.shape
    assert_close(out, ref, **TOL)
    for d, d_ref in zip(vjp(g), ref_vjp(g), strict=True):
        assert_close(d, d_ref, **TOL)
    with pytest.raises(ValueError, match="one-channel"):
        fast_conv(jnp.ones((2, 11, 7, 2)), jnp.ones((3, 3, 2, 5)))


def test_max_pool_is_flax_max_pool():
    x = jax.random.normal(jax.random.key(0), (2, 11, 9, 3))  # odd sizes: a crop
    g = jax.random.normal(jax.random.key(1), (2, 5, 4, 3))
    out, vjp = jax.vjp(lambda x: _models._max_pool(x, (2, 2)), x)
    ref, ref_vjp = jax.vjp(lambda x: nn.max_pool(x, (2, 2), strides=(2, 2)), x)
    np.testing.assert_array_equal(out, ref)
    # No ties in normal draws: the gradients are the same numbers.
    np.testing.assert_array_equal(vjp(g)[0], ref_vjp(g)[0])


def _loss(model, variables, params, x, label, key):
    logits, _ = model.apply({**variables, "params": params}, x, train=True,
                            rngs={"dropout": key}, mutable=["batch_stats"])
    return optax.softmax_cross_entropy_with_integer_labels(logits, label).mean(), logits


@pytest.mark.parametrize("name", sorted(speech.MODELS))
def test_models_match_flax_layers_forward_and_gradients(name):
    fast, ref = speech.make_model(name, 11), REFERENCES[name](num_labels=11)
    x = jax.random.normal(jax.random.key(1), (2, 101, 40)) * 5
    label = jnp.asarray([1, 7])
    variables = jax.jit(fast.init)(jax.random.key(0), x)
    forward_backward = jax.jit(jax.value_and_grad(_loss, argnums=2, has_aux=True),
                               static_argnums=0)
    with flax_layers():
        assert jax.tree.structure(jax.eval_shape(ref.init, jax.random.key(0), x)) \
            == jax.tree.structure(variables)  # the same parameter tree
        ref_out = forward_backward(ref, variables, variables["params"], x, label,
                                   jax.random.key(2))
    out = forward_backward(fast, variables, variables["params"], x, label,
                           jax.random.key(2))
    # (loss, logits in training mode), gradients
    jax.tree.map(lambda a, b: assert_close(a, b, **TOL), out, ref_out)


def test_train_step_matches_flax_layers(name="res8-narrow"):
    """The default model's whole step (cnn-trad-pool2's one change, its pooling, is
    compared with its gradients above; its step compiles for as long again)."""
    rng = np.random.default_rng(0)
    audio = jnp.asarray(rng.integers(-3000, 3000, (8, 16000), dtype=np.int16))
    noise = jnp.asarray(rng.integers(-3000, 3000, (2, 20000), dtype=np.int16))
    index, label, silent = jnp.arange(2), jnp.asarray([3, 10]), jnp.asarray([False, True])
    augmentation = Augmentation(1600, 0.8, 0.1, 0.5, (4800, 9600))
    tx = _train._optimizer(_train.Optimizer("sgd", 0.1, (), 0.9, 1e-5))
    fast, ref = speech.make_model(name, 11), REFERENCES[name](num_labels=11)
    variables = jax.jit(fast.init)(jax.random.key(0), jnp.zeros((1, 101, 40)))

    def step(model):
        state = _train._new_state(model, jax.tree.map(jnp.copy, variables), tx)
        return _train._train_step(state, audio, noise, jnp.arange(8), index, silent, label,
                                  jax.random.key(3), augmentation=augmentation)

    with flax_layers():
        ref_state, ref_loss = step(ref)
    state, loss = step(fast)
    assert_close(loss, ref_loss, **TOL)
    moved = jax.tree.map(lambda a, b: float(jnp.abs(a - b).max()), ref_state.params,
                         variables["params"])
    assert min(jax.tree.leaves(moved)) > 0  # every parameter moved: a real update
    jax.tree.map(lambda a, b: assert_close(a, b, **TOL),
                 (state.params, state.opt_state, state.batch_stats),
                 (ref_state.params, ref_state.opt_state, ref_state.batch_stats))
