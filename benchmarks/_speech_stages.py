"""Where a keyword-spotter training step spends its time, JAX and PyTorch side by side.

Each stage is timed alone, on the same inputs, compiled (JAX) or eager (PyTorch):
``augment`` (JAX only: shifts, neighbouring words and noise mixing inside the step),
``mfcc`` (the front end on a batch of waveforms), and ``network`` (forward, backward and
the optimiser update on fixed MFCC features: what remains of the step). The JAX
``network`` stage is the flax model with optax SGD exactly as ``_train._train_step``
builds it; the PyTorch one is the twin of ``benchmarks/speech.py`` with ``torch.optim.SGD``.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import optax
import torch
from _common import median_time

from jaxintent import speech
from jaxintent.speech import _train
from jaxintent.speech._augment import Augmentation, augment


def jax_stages(name, variables, inputs, num_labels: int, repeat: int) -> dict:
    """Seconds of each JAX stage; ``inputs`` = (audio, noise, index, labels) arrays."""
    audio, noise, index, labels = map(jnp.asarray, inputs)
    batch = index.shape[0]
    augmentation = Augmentation(1600, 0.8, 0.1, 0.5, (4800, 9600))
    silent = jnp.zeros(batch, bool)
    context = jnp.arange(audio.shape[0])

    @jax.jit
    def augmented(key):
        k_augment, k_context = jax.random.split(key)
        neighbours = jax.random.choice(k_context, context, (2, batch))
        return jax.vmap(augment, in_axes=(0, 0, 0, 0, None, 0, None))(
            audio[index] / 32768.0, silent, audio[neighbours[0]] / 32768.0,
            audio[neighbours[1]] / 32768.0, noise, jax.random.split(k_augment, batch),
            augmentation)

    waves = augmented(jax.random.key(0))
    features = jax.jit(jax.vmap(speech.mfcc))(waves)
    model = speech.make_model(name, num_labels)
    tx = _train._optimizer(_train.Optimizer("sgd", 0.1, (), 0.9, 1e-5))
    state = [_train._new_state(model, jax.tree.map(jnp.copy, variables), tx)]

    @jax.jit
    def network(state, features):
        def loss_fn(params):
            logits, updates = state.apply_fn(
                _train._variables(params, state.batch_stats), features, train=True,
                rngs={"dropout": jax.random.key(1)}, mutable=["batch_stats"])
            loss = optax.softmax_cross_entropy_with_integer_labels(logits, labels).mean()
            return loss, updates.get("batch_stats", {})

        (loss, stats), grads = jax.value_and_grad(loss_fn, has_aux=True)(state.params)
        return state.apply_gradients(grads=grads, batch_stats=stats), loss

    def run_network():
        state[0], loss = network(state[0], features)
        loss.block_until_ready()

    mfcc = jax.jit(jax.vmap(speech.mfcc))
    return {"augment_s": median_time(lambda: augmented(jax.random.key(2)).block_until_ready(),
                                     repeat=repeat),
            "mfcc_s": median_time(lambda: mfcc(waves).block_until_ready(), repeat=repeat),
            "network_s": median_time(run_network, repeat=repeat)}


def torch_stages(pipeline, inputs, device, repeat: int) -> dict:
    """Seconds of each eager PyTorch stage of ``pipeline`` (a ``TorchPipeline`` in
    training mode, whose parameters SGD updates)."""
    audio, _, index, labels = inputs
    waves = torch.tensor(audio[index] / 32768.0, dtype=torch.float32, device=device)
    target = torch.tensor(labels, dtype=torch.long, device=device)
    with torch.no_grad():
        features = pipeline.front(waves)
    opt = torch.optim.SGD(pipeline.net.parameters(), lr=0.1, momentum=0.9, weight_decay=1e-5)

    def sync(x):
        if device.type == "cuda":
            torch.cuda.synchronize()
        return x

    def mfcc():
        with torch.no_grad():
            return sync(pipeline.front(waves))

    def network():
        opt.zero_grad(set_to_none=True)
        loss = torch.nn.functional.cross_entropy(pipeline.net(features), target)
        loss.backward()
        opt.step()
        return sync(loss)

    return {"mfcc_s": median_time(mfcc, repeat=repeat),
            "network_s": median_time(network, repeat=repeat)}


def stage_ratios(jax_s: dict, torch_s: dict) -> dict:
    """PyTorch's seconds over JAX's, per shared stage (> 1: JAX is faster)."""
    return {k: torch_s[k] / jax_s[k] for k in ("mfcc_s", "network_s")
            if jax_s.get(k) and torch_s.get(k)}

