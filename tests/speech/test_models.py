"""Honk's two networks: output shapes, parameter counts, FLOPs against XLA's, train mode."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxintent import speech

# Hand-counted for 11 labels (silence, unknown, 9 keywords):
#   res8-narrow: conv0 3*3*19 + 6 convs 3*3*19*19 (no biases) + linear 19*11 + 11.
#   cnn-trad-pool2: conv 20*8*64 + 64, conv 10*4*64*64 + 64, linear (32*13*64)*11 + 11.
PARAMETERS = {"res8-narrow": 171 + 6 * 3249 + 220, "cnn-trad-pool2": 10_304 + 163_904 + 292_875}


@pytest.fixture(scope="module", params=sorted(speech.MODELS))
def built(request):
    model = speech.make_model(request.param, 11)
    x = jax.random.normal(jax.random.key(1), (2, 101, 40))
    return request.param, model, jax.jit(model.init)(jax.random.key(0), x), x


def test_shapes_parameters_and_flops(built):
    name, model, variables, x = built
    assert sum(np.size(p) for p in jax.tree.leaves(variables["params"])) == PARAMETERS[name]
    forward = jax.jit(lambda v, x: model.apply(v, x, train=False))
    logits = forward(variables, x)
    assert logits.shape == (2, 11) and logits.dtype == jnp.float32
    # Our analytic count against XLA's own: convolutions and matmuls dominate.
    xla = forward.lower(variables, x[:1]).compile().cost_analysis()["flops"]
    assert speech.flops_per_example(name, 11) == pytest.approx(xla, rel=0.1)


def test_train_mode_is_stochastic_or_updates_statistics(built):
    name, model, variables, x = built
    train = jax.jit(lambda v, x, k: model.apply(v, x, train=True, rngs={"dropout": k},
                                                mutable=["batch_stats"]))
    (a, updates), (b, _) = train(variables, x, jax.random.key(2)), train(variables, x,
                                                                          jax.random.key(3))
    if name == "cnn-trad-pool2":   # dropout after each conv
        assert not np.allclose(a, b)
    else:                          # batch norm: running statistics move
        moved = jax.tree.map(lambda new, old: np.abs(new - old).max(),
                             updates["batch_stats"], variables["batch_stats"])
        assert max(jax.tree.leaves(moved)) > 0


def test_unknown_model_is_an_error():
    with pytest.raises(ValueError, match="res8-narrow"):
        speech.make_model("res26", 11)


def test_res8_mean_pool_is_flax_average_pooling():
    import flax.linen as nn

    from jaxintent.speech._models import _mean_pool

    x = jax.random.normal(jax.random.key(0), (2, 101, 40, 3))
    np.testing.assert_allclose(_mean_pool(x, (4, 3)), nn.avg_pool(x, (4, 3), strides=(4, 3)),
                               rtol=1e-6, atol=1e-6)
    assert _mean_pool(x, (4, 3)).shape == (2, 25, 13, 3)
