"""Where a keyword-spotter training step spends its time, JAX and PyTorch side by side.

Each stage is timed alone, on the same inputs, compiled (JAX) or eager (PyTorch):
``augment`` (JAX only: shifts, neighbouring words and noise mixing inside the step),
``mfcc`` (the front end on a batch of waveforms), and ``network`` (forward, backward and
the optimiser update on fixed MFCC features: what remains of the step). The JAX stages
are ``_train._augmented``, the MFCC and ``_train._update``, the pieces of the real
training step; the PyTorch one is the twin of ``benchmarks/speech.py`` with
``torch.optim.SGD``.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import torch
from _common import median_time

from jaxintent import speech
from jaxintent.speech import _train
from jaxintent.speech._augment import Augmentation


def jax_stages(name, variables, inputs, num_labels: int, repeat: int) -> dict:
    """Seconds of each JAX stage; ``inputs`` = (audio, noise, index, labels) arrays. The
    stages are the pieces ``_train._train_step`` is made of, each jitted alone."""
    audio, noise, index, labels = map(jnp.asarray, inputs)
    augmentation = Augmentation(1600, 0.8, 0.1, 0.5, (4800, 9600))
    silent = jnp.zeros(index.shape[0], bool)
    context = jnp.arange(audio.shape[0])
    augmented = jax.jit(functools.partial(_train._augmented, augmentation=augmentation))
    keys = jax.random.split(jax.random.key(0), 3)
    waves = augmented(audio, noise, context, index, silent, keys[0], keys[1])
    mfcc = jax.jit(jax.vmap(speech.mfcc))
    features = mfcc(waves)
    model = speech.make_model(name, num_labels)
    tx = _train._optimizer(_train.Optimizer("sgd", 0.1, (), 0.9, 1e-5))
    state = [_train._new_state(model, jax.tree.map(jnp.copy, variables), tx)]
    # Compiled as the real step compiles it.
    network = jax.jit(_train._update, donate_argnums=0,
                      compiler_options=_train.COMPILER_OPTIONS)

    def run_network():
        state[0], loss = network(state[0], features, labels, keys[2])
        loss.block_until_ready()

    return {"augment_s": median_time(lambda: augmented(audio, noise, context, index, silent,
                                                       keys[0], keys[1]).block_until_ready(),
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

