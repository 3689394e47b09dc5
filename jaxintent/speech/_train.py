"""Training the keyword spotter with optax, after Honk's recipe."""

from __future__ import annotations

import functools
import hashlib
from collections.abc import Sequence
from typing import Any, NamedTuple

import flax.linen as nn
import jax
import jax.numpy as jnp
import numpy as np
import optax
from flax.training import train_state
from ml_collections import config_dict

from jaxintent import progress as progress_lib
from jaxintent.data.types import SAMPLE_RATE, KeywordClips
from jaxintent.scenario import Scenario, check_covered
from jaxintent.speech._augment import Augmentation, augment
from jaxintent.speech._examples import (
    _accuracy,
    _compose,
    _eval_set,
    _features,
    _Pool,
    _restricted,
)
from jaxintent.speech._mfcc import N_MFCC, mfcc, num_frames
from jaxintent.speech._models import make_model
from jaxintent.speech._types import (
    CLIP,
    SPECIAL_LABELS,
    UNKNOWN,
    SpeechModel,
    TrainingRecord,
    samples,
)


def default_config() -> config_dict.ConfigDict:
    """Hyper-parameters of the speech modality, each with the reason for its value."""
    c = config_dict.ConfigDict()
    c.model = "res8-narrow"       # Honk's smallest accurate model: trains in minutes on a CPU
    # 20, with the recipe re-selected on the exchangeable validation voices (the speech
    # study, results/diagnosis/speech/study/: largest mean validation sentence accuracy
    # over 3 seeds, the rule fixed before the test columns were looked at).
    c.epochs = 20
    c.batch_size = 64             # Honk
    # SGD with momentum and L2, lr / 10 twice: Honk's res8 recipe (0.1, 0.01, 0.001). Honk
    # decays at 1/3 and 2/3 of ~9000 steps; with ~600 steps here the loss is still falling
    # fast at 1/3, so the decays come at 1/2 and 4/5 of training.
    c.learning_rate = 0.1
    c.lr_decay_at = (0.5, 0.8)
    c.momentum = 0.9
    c.optimizer = "sgd"           # Honk; "adam" (tried: no faster on the default set)
    c.weight_decay = 1e-5
    c.time_shift_ms = 100.0       # Honk: random shift up to ±100 ms, zero-filled
    c.noise_prob = 0.8            # Honk: background noise mixed into 80 % of clips
    c.noise_max_gain = 0.1        # Honk: noise gain uniform in [0, 0.1]
    # Not in Honk: sentences put words either side of the keyword, which isolated training
    # words never show. Each side gets another (unknown-word) clip with this probability,
    # shifted so that its word lies at the window's edge; 0 gives Honk's recipe.
    c.context_prob = 0.5
    c.context_shift_ms = (300.0, 600.0)
    # Not in Honk: vocal-tract length perturbation (Jaitly & Hinton 2013), each training
    # clip's MFCCs taken on a frequency axis scaled by a factor uniform in this range;
    # (1, 1) is off. ±10 % is part of the re-selected recipe (the speech study).
    c.vtlp_warp = (0.9, 1.1)
    c.silence_fraction = 0.15     # the paper: silence and unknown 15 % of the data each
    c.unknown_fraction = 0.15
    c.split = (0.8, 0.1, 0.1)     # train/dev/test speakers, by hash of the speaker id
    c.eval_batch_size = 256       # windows/clips per inference call (fixed: one compile)
    c.window_hop_ms = 100.0       # sentence spotting: 1 s windows every 100 ms
    # How a keyword's window scores become its sentence score: 0 takes the best window
    # (the paper's rule); τ > 0 the soft maximum τ·log Σ_w p^(1/τ). 0 was chosen over 0.5
    # and 1 on the validation sentences with the re-selected recipe (the speech study).
    c.pool_temperature = 0.0
    return c


class Optimizer(NamedTuple):
    """The optimiser's hyper-parameters (hashable, so that equal ones share a compile)."""

    name: str                      # "sgd" (with momentum) or "adam"
    learning_rate: float
    decay_steps: tuple[int, ...]   # steps at which the learning rate drops tenfold
    momentum: float
    weight_decay: float            # L2, added to the gradient as PyTorch's SGD does


@functools.cache
def _optimizer(spec: Optimizer) -> optax.GradientTransformation:
    if spec.name not in ("sgd", "adam"):
        raise ValueError(f"speech.optimizer must be 'sgd' or 'adam', got {spec.name!r}")
    schedule = optax.piecewise_constant_schedule(spec.learning_rate,
                                                 dict.fromkeys(spec.decay_steps, 0.1))
    step = (optax.sgd(schedule, momentum=spec.momentum) if spec.name == "sgd"
            else optax.adam(schedule))
    return optax.chain(optax.add_decayed_weights(spec.weight_decay), step)


class TrainState(train_state.TrainState):
    """flax's train state with the batch-norm statistics, as in flax's ImageNet example.

    ``apply_fn`` (the module's ``apply``) and ``tx`` are static fields: equal ones share
    one compilation of the training step.
    """

    batch_stats: Any      # {} for models without batch norm


@functools.cache
def _apply_fn(model: nn.Module):
    """``model.apply``, the same object for equal modules.

    Bound methods compare their ``__self__`` by identity, and the state's ``apply_fn`` is
    static: without this, every ``fit`` (a new module) would compile the step anew.
    """
    return model.apply


def _variables(params, batch_stats) -> dict:
    """flax variables from their parts (no ``batch_stats`` collection when empty)."""
    return {"params": params, **({"batch_stats": batch_stats} if batch_stats else {})}


def split_by_speaker(speakers: Sequence[str] | np.ndarray,
                     fractions: Sequence[float] = (0.8, 0.1, 0.1)) -> np.ndarray:
    """Assigns each example to train (0), dev (1) or test (2) by its speaker.

    Speakers are ordered by the SHA-1 of their id; the first ``fractions[0]`` of them
    train, the next ``fractions[1]`` are dev, the rest test (dev and test get at least
    one speaker each). The order depends only on the ids, so a speaker never spans
    splits and the split does not change with the order of the data.

    Args:
      speakers: [N] speaker id per example (at least 3 distinct ones).
      fractions: (train, dev, test), summing to 1.

    Returns:
      [N] int split index.
    """
    if len(fractions) != 3 or abs(sum(fractions) - 1) > 1e-6 or min(fractions) < 0:
        raise ValueError(f"speech split must be 3 fractions summing to 1, got {fractions}")
    ids = sorted(set(map(str, speakers)), key=lambda s: hashlib.sha1(s.encode()).hexdigest())
    if len(ids) < 3:
        raise ValueError(f"keyword clips need at least 3 speakers to split into train/dev/"
                         f"test by speaker, got {len(ids)}: {ids}")
    n_dev = max(1, round(fractions[1] * len(ids)))
    n_test = max(1, round(fractions[2] * len(ids)))
    n_train = len(ids) - n_dev - n_test
    split_of = {s: 0 if i < n_train else 1 if i < n_train + n_dev else 2
                for i, s in enumerate(ids)}
    return np.asarray([split_of[str(s)] for s in speakers], dtype=np.int32)


def fit(clips: KeywordClips, scenario: Scenario, config: config_dict.ConfigDict, *,
        key: jax.Array, progress: bool = False) -> SpeechModel:
    """Trains a keyword spotter on words alone and in sentences, keeping the best dev one.

    Labels are silence, unknown (any word that is no keyword, carrier words of a
    sentence included) and one per keyword. Speakers are split 80/10/10 with
    ``split_by_speaker``. Each epoch uses every training keyword clip (isolated or cut
    from a sentence), plus unknown clips and silence examples drawn afresh so that
    each makes up ``unknown_fraction`` / ``silence_fraction`` of the epoch. A training
    clip is shifted by up to ±``time_shift_ms`` and, with probability ``noise_prob``
    (always for silence), gets a random second of a noise recording at a gain uniform in
    [0, ``noise_max_gain``]; neighbouring words (``context_prob``) come from isolated
    unknown clips. Dev and test clips are clean; their silence examples are noise at a
    random gain, drawn once. The dev set (model selection) holds the dev speakers'
    isolated and sentence clips; the record keeps test accuracy on isolated clips and on
    sentence windows apart.

    Args:
      clips: keyword clips and noise recordings.
      scenario: gives the keywords and the intention order.
      config: the speech section (``default_config()``).
      key: PRNG key; the same key gives the same model (on the same backend).
      progress: show a progress bar with loss and dev accuracy on stderr.

    Returns:
      The trained ``SpeechModel`` with its ``TrainingRecord``.
    """
    audio, noise, label, split, isolated = _check_clips(clips, scenario, config)
    if not 0 <= config.silence_fraction + config.unknown_fraction < 1:
        raise ValueError("speech: silence_fraction + unknown_fraction must lie in [0, 1), got "
                         f"{config.silence_fraction} + {config.unknown_fraction}")
    labels = SPECIAL_LABELS + scenario.keywords
    model = make_model(config.model, len(labels))
    k_init, k_dev, k_test, k_train = jax.random.split(key, 4)
    unknown = SPECIAL_LABELS.index(UNKNOWN)
    pools = [_Pool(np.flatnonzero((split == s) & (label > unknown)),
                   np.flatnonzero((split == s) & (label == unknown)), label) for s in range(3)]
    dev = _eval_set(k_dev, audio, noise, pools[1], config)
    test = _eval_set(k_test, audio, noise, _restricted(pools[2], isolated), config)
    in_sentence = np.flatnonzero((split == 2) & ~isolated)
    test_windows = (_features(audio[in_sentence] / np.float32(32768.0), config.eval_batch_size),
                    label[in_sentence])
    steps_per_epoch = len(_compose(k_train, *pools[0], config)[0]) // config.batch_size
    if steps_per_epoch == 0:
        raise ValueError(f"speech: fewer training examples than one batch "
                         f"({config.batch_size}); lower speech.batch_size")
    state = _init_state(model, k_init, steps_per_epoch * config.epochs, config)
    data, augmentation = _training_data(audio, noise,
                                        pools[0].unknown[isolated[pools[0].unknown]], config)

    losses, dev_acc, best, best_acc, best_epoch = [], [], None, -1.0, 0
    bar = progress_lib.bar(total=steps_per_epoch * config.epochs, desc=f"speech {config.model}",
                           unit="step", disable=not progress, leave=False)
    for epoch in range(config.epochs):
        state, loss = _epoch(state, data, pools[0], jax.random.fold_in(k_train, epoch),
                             steps_per_epoch, augmentation, config, bar)
        current = _variables(state.params, state.batch_stats)
        losses.append(loss)
        dev_acc.append(_accuracy(model, current, *dev, config.eval_batch_size))
        if dev_acc[-1] > best_acc:
            best, best_acc, best_epoch = jax.device_get(current), dev_acc[-1], epoch
        bar.set_postfix(loss=f"{losses[-1]:.3f}", dev_acc=f"{dev_acc[-1]:.3f}")
    bar.close()
    speakers = tuple(tuple(sorted(set(clips.speakers[split == s].tolist()))) for s in range(3))
    record = TrainingRecord(
        tuple(losses), tuple(dev_acc), best_epoch,
        _accuracy(model, best, *test, config.eval_batch_size), speakers,
        _accuracy(model, best, *test_windows, config.eval_batch_size)
        if len(in_sentence) else None)
    return SpeechModel(variables=best, name=config.model, labels=labels,
                       intentions=scenario.intention_names,
                       window_hop=samples(config.window_hop_ms), record=record,
                       pool_temperature=float(config.pool_temperature))


def _init_state(model: nn.Module, key, total_steps: int, config) -> TrainState:
    """The initial variables and the optimiser, whose decays fall within ``total_steps``."""
    variables = jax.jit(model.init)(key, jnp.zeros((1, num_frames(CLIP), N_MFCC)))
    tx = _optimizer(Optimizer(config.optimizer, float(config.learning_rate),
                              tuple(int(f * total_steps) for f in config.lr_decay_at),
                              float(config.momentum), float(config.weight_decay)))
    return _new_state(model, variables, tx)


def _new_state(model: nn.Module, variables, tx: optax.GradientTransformation) -> TrainState:
    """A train state at step 0 for the flax ``variables`` of ``model``."""
    state = TrainState.create(apply_fn=_apply_fn(model), params=variables["params"], tx=tx,
                              batch_stats=variables.get("batch_stats", {}))
    # An array step from the start: the Python 0 that ``create`` puts there would give the
    # jitted step a second call signature (one compile still, but two cache entries).
    return state.replace(step=jnp.zeros((), jnp.int32))


def _training_data(audio, noise, unknown: np.ndarray, config):
    """The clips on the device, as the step takes them, and the augmentation settings.

    Neighbouring words for the context augmentation are the unknown words of training
    speakers (none: no context, since a keyword neighbour would contradict the label).

    Returns:
      ``((audio [N, T], noise [B, L], context [C]), Augmentation)``.
    """
    context_shift = tuple(config.context_shift_ms)
    if len(context_shift) != 2:
        raise ValueError(f"speech.context_shift_ms: expected (shortest, longest) in ms, got "
                         f"{context_shift}")
    augmentation = Augmentation(
        samples(config.time_shift_ms), float(config.noise_prob), float(config.noise_max_gain),
        float(config.context_prob) if len(unknown) else 0.0,
        (samples(context_shift[0]), samples(context_shift[1])),
        _check_warp(config.vtlp_warp))
    context = jnp.asarray(unknown if len(unknown) else np.zeros(1, np.int64))
    return (jnp.asarray(audio), jnp.asarray(noise), context), augmentation


def _check_warp(warp) -> tuple[float, float]:
    low, high = map(float, warp)
    if not 0.5 <= low <= high <= 2.0:
        raise ValueError(f"speech.vtlp_warp must be (low, high) with 0.5 ≤ low ≤ high ≤ 2, "
                         f"got {tuple(warp)}")
    return low, high


def _epoch(state: TrainState, data, pool: _Pool, key, steps: int,
           augmentation: Augmentation, config, bar) -> tuple[TrainState, float]:
    """One epoch on freshly composed training examples; returns the state and mean loss."""
    k_compose, k_order, k_steps = jax.random.split(key, 3)
    index, silent, y = _compose(k_compose, *pool, config)
    order = np.asarray(jax.random.permutation(k_order, len(index)))
    losses = []
    for step in range(steps):
        b = order[step * config.batch_size:(step + 1) * config.batch_size]
        state, loss = _train_step(state, *data, index[b], silent[b], y[b],
                                  jax.random.fold_in(k_steps, step), augmentation=augmentation)
        losses.append(loss)
        bar.update()
    return state, float(jnp.mean(jnp.stack(losses)))


def _check_clips(clips: KeywordClips, scenario: Scenario, config):
    """Validates the clips; returns int16 audio and noise, labels [N], splits [N] and
    which clips are isolated words [N]."""
    audio = np.asarray(clips.audio)
    if audio.ndim != 2 or audio.shape[1] != CLIP:
        raise ValueError(f"keyword clips: audio must be [N, {CLIP}] (one second at "
                         f"{SAMPLE_RATE} Hz), got shape {audio.shape}")
    if audio.dtype != np.int16:
        raise ValueError(f"keyword clips: audio must be int16 PCM, got {audio.dtype}")
    words, speakers = np.asarray(clips.words), np.asarray(clips.speakers)
    if words.shape != (len(audio),) or speakers.shape != (len(audio),):
        raise ValueError(f"keyword clips: words {words.shape} and speakers "
                         f"{speakers.shape} must both be [{len(audio)}]")
    noise = np.asarray(clips.noise)
    if noise.size == 0:
        noise = np.zeros((1, CLIP), np.int16)  # no recordings: silence is digital silence
    if noise.ndim != 2 or noise.shape[1] < CLIP or noise.dtype != np.int16:
        raise ValueError(f"keyword clips: noise must be int16 [B, L] with L ≥ {CLIP}, got "
                         f"{noise.dtype} {noise.shape}")
    keyword_index = {w: i for i, w in enumerate(scenario.keywords)}
    label = np.asarray([len(SPECIAL_LABELS) + keyword_index[w] if w in keyword_index
                        else SPECIAL_LABELS.index(UNKNOWN)
                        for w in words.tolist()], dtype=np.int32)
    said = set(words.tolist())
    check_covered({"keyword clips (keywords/<speaker>/<keyword>_<n>.wav)": [
        _keyword_of(i) for i in scenario.intentions if i.keyword not in said]},
        where="keyword clips")
    split = split_by_speaker(speakers, config.split)
    missing = sorted(set(scenario.keywords) - set(words[split == 0].tolist()))
    if missing:
        raise ValueError(f"keyword clips: the training speakers never say {missing}")
    if clips.in_sentence is not None and (np.asarray(clips.in_sentence).dtype != bool or np.shape(
            clips.in_sentence) != (len(audio),)):
        raise ValueError(f"keyword clips: in_sentence must be [{len(audio)}] bool, got "
                         f"{np.asarray(clips.in_sentence).dtype} {np.shape(clips.in_sentence)}")
    return audio, noise, label, split, clips.isolated()


def _keyword_of(intention) -> str:
    """``potato``, or ``stand_up (said 'stand')`` where the keyword is another word."""
    if intention.keyword == intention.name:
        return intention.name
    return f"{intention.name} (said {intention.keyword!r})"


# The training step is compiled without XLA:CPU's YNNPACK convolutions, which are 1.5-5x
# slower than its Eigen ones on these layers, backward passes most: the step's network
# part (batch 64, 2-core AMD EPYC, jax 0.10.2) takes 135 ms instead of 250 ms for
# res8-narrow and 920 ms instead of 2.6 s for cnn-trad-pool2. An option of this executable
# alone, so no other computation changes; only XLA:CPU reads it.
COMPILER_OPTIONS = {"xla_cpu_experimental_ynn_fusion_type": ""}


@functools.partial(jax.jit, static_argnames=("augmentation",), donate_argnames=("state",),
                   compiler_options=COMPILER_OPTIONS)
def _train_step(state: TrainState, audio, noise, context, index, silent, label, key, *,
                augmentation: Augmentation) -> tuple[TrainState, jax.Array]:
    """One optimiser step on a batch: augment, MFCC, cross-entropy, update.

    Args:
      state: the train state (donated: do not use it after the call).
      audio: [N, T] int16 clips; noise: [B, L] int16 recordings.
      context: [C] indices of clips that may be a keyword's neighbours.
      index, silent, label: [b] the batch's clip indices, silence flags and labels.
      key: PRNG key for the augmentation and dropout.
      augmentation: the settings (static).

    Returns:
      ``(state, loss)``: the updated state and the batch's mean cross-entropy.
    """
    k_augment, k_context, k_dropout = jax.random.split(key, 3)
    clips = _augmented(audio, noise, context, index, silent, k_augment, k_context,
                       augmentation)
    low, high = augmentation.warp
    if (low, high) == (1.0, 1.0):
        features = jax.vmap(mfcc)(clips)
    else:  # vocal-tract length perturbation: one frequency warp per clip
        warps = jax.random.uniform(jax.random.fold_in(key, 7), (index.shape[0],),
                                   minval=low, maxval=high)
        features = jax.vmap(lambda x, w: mfcc(x, warp=w))(clips, warps)
    return _update(state, features, label, k_dropout)


def _augmented(audio, noise, context, index, silent, k_augment, k_context,
               augmentation: Augmentation):
    """The batch's clips [b, T] as the step trains on them (before MFCC): two candidate
    neighbours drawn from ``context`` per clip, then :func:`augment`."""
    neighbours = jax.random.choice(k_context, context, (2, index.shape[0]))
    keys = jax.random.split(k_augment, index.shape[0])
    return jax.vmap(augment, in_axes=(0, 0, 0, 0, None, 0, None))(
        audio[index] / 32768.0, silent, audio[neighbours[0]] / 32768.0,
        audio[neighbours[1]] / 32768.0, noise, keys, augmentation)


def _update(state: TrainState, features, label, k_dropout) -> tuple[TrainState, jax.Array]:
    """Cross-entropy on MFCC ``features`` [b, frames, 40], its gradient and the optimiser
    update (batch-norm statistics included): ``(state, loss)``."""
    def loss_fn(params):
        logits, updates = state.apply_fn(
            _variables(params, state.batch_stats), features, train=True,
            rngs={"dropout": k_dropout}, mutable=["batch_stats"])
        loss = optax.softmax_cross_entropy_with_integer_labels(logits, label).mean()
        return loss, updates.get("batch_stats", {})

    (loss, batch_stats), grads = jax.value_and_grad(loss_fn, has_aux=True)(state.params)
    return state.apply_gradients(grads=grads, batch_stats=batch_stats), loss
