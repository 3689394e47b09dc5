"""Early intention recognition: how sure the system is before and while the person reaches.

For the test episodes, every modality's prediction is taken from what it had observed
by each cut on the episode's clock (``jaxintent.pipeline.predict_stream``: the gesture
model from the partial reach with its phase estimated, gaze from the samples so far,
speech from the windows completed so far, the scene from the start), at three sets of
cuts: seconds from the reach's onset (from 3 s before the person moves), fractions of the
reach, and seconds before the reach's end. The fused posterior is the streaming one
(:func:`jaxintent.online.replay_batch` over the time-stamped predictions).
:func:`early_curves` measures accuracy, entropy and ECE per cut for each modality and for
the fusion, and the gesture model's phase error against the simulator's true phase;
:func:`save_stream` keeps the streams for ``jaxintent online replay``.
"""

from __future__ import annotations

import functools
from pathlib import Path
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from ml_collections import config_dict

from jaxintent import intervals, metrics, online
from jaxintent.data import clock
from jaxintent.data._npz import read_npz, require, write_npz
from jaxintent.data.outputs import ClassifierOutputs
from jaxintent.data.types import Episodes
from jaxintent.pipeline import (
    FRACTIONS,
    Classifiers,
    Stream,
    cuts_at_fractions,
    cuts_before_end,
    cuts_from_onset,
    predict_stream,
)
from jaxintent.scenario import Scenario

# Seconds from the reach's onset of the curves on the clock: from 3 s before the person
# moves (look-ahead fixations come about 3 s ahead of a reach, Mennie et al. 2007) to 1 s
# after it began (the median reach's end).
FROM_ONSET_S = tuple(round(-3.0 + 0.25 * i, 2) for i in range(17))
# Seconds before the reach's end: from 4 s before it (3 s before a 1 s reach began).
BEFORE_END_S = tuple(round(0.25 * i, 2) for i in range(16, -1, -1))
FUSED = "fused"
STREAM_FORMAT = "jaxintent-stream"
STREAM_FORMAT_VERSION = 2  # 1: cuts as seconds before the reach's end, no clock


class EarlyCurves(NamedTuple):
    """Per cut, per modality and for the fusion: accuracy, entropy, ECE."""

    timeline: str                          # whose episodes: the world's timeline, or
    #                                        "recorded" for a user's own
    fractions: tuple[float, ...]           # [F] of the reach observed
    from_onset_s: tuple[float, ...]        # [O] s from the reach's onset (negative: before)
    before_end_s: tuple[float, ...]        # [T] s before the reach's end
    by_fraction: dict[str, dict[str, list]]  # series (a modality, "fused") -> measure -> [F]
    by_onset: dict[str, dict[str, list]]     # series -> measure -> [O]
    by_time: dict[str, dict[str, list]]      # series -> measure -> [T]
    at_end: dict[str, dict[str, list]]       # series -> measure -> [1]: once every stream
    #                                          has ended (the batch prediction)
    phase: dict[str, list]                 # the gesture model's phase estimate per fraction

    def to_json(self) -> dict[str, Any]:
        return {"timeline": self.timeline, "fractions": list(self.fractions),
                "from_onset_s": list(self.from_onset_s),
                "before_end_s": list(self.before_end_s),
                "by_fraction": self.by_fraction, "by_onset": self.by_onset,
                "by_time": self.by_time, "at_end": self.at_end, "phase": self.phase,
                "note": "a modality's measures are over the episodes where it was available "
                        "at that cut ('available' is their share); the fused posterior is "
                        "over all episodes (with nothing available it is the uniform prior)"}


def fused(stream: Stream, fusion=None) -> np.ndarray:
    """[E, F, K] the streaming fused posterior at each cut (cut times must not fall along
    F), replayed event by event (``fusion``: a ``reliability.Fusion``, or ``None`` for the
    IOP)."""
    return online.replay_grid(stream.times, stream.log_probs, stream.mask, fusion=fusion)


@functools.partial(jax.jit, static_argnames="num_bins")
def _masked_measures(log_probs, available, labels, num_bins: int = 15):
    """Per cut, over the available episodes: accuracy, mean entropy and ECE (equal-width
    bins on the max probability, as :func:`jaxintent.metrics.ece`), with fixed shapes so
    that one compilation serves every cut whatever its availability.

    Args:
      log_probs: [E, F, K]; available: [E, F] bool; labels: [E].

    Returns:
      ``(accuracy [F], mean entropy [F], ece [F], hits [E, F])``.
    """
    w = available.astype(log_probs.dtype)
    n = jnp.maximum(w.sum(axis=0), 1.0)
    conf = metrics.max_probability(log_probs)
    hit = metrics.correct(log_probs, labels[:, None]).astype(log_probs.dtype)
    idx = jnp.clip(jnp.ceil(conf * num_bins).astype(jnp.int32) - 1, 0, num_bins - 1)
    bins = jax.nn.one_hot(idx, num_bins, dtype=log_probs.dtype) * w[..., None]  # [E, F, B]
    # n_b |acc_b - conf_b| = |hits_b - confidences_b| in each bin.
    gap = jnp.abs(jnp.sum(bins * (hit - conf)[..., None], axis=0))            # [F, B]
    return (jnp.sum(w * hit, axis=0) / n, jnp.sum(w * metrics.entropy(log_probs), axis=0) / n,
            jnp.sum(gap, axis=-1) / n, hit)


def _measures(log_probs: np.ndarray, available: np.ndarray, labels: np.ndarray,
              *, interval: bool) -> dict[str, list]:
    """Accuracy, mean entropy, ECE and availability per cut ([E, F, K], [E, F]); None
    where no episode was available."""
    accuracy, entropy, ece, hit = (np.asarray(x) for x in _masked_measures(
        jnp.asarray(log_probs), jnp.asarray(available), jnp.asarray(labels)))
    some = np.asarray(available.any(axis=0))

    def listed(x):
        return [float(v) if ok else None for v, ok in zip(x, some, strict=True)]

    out = {"accuracy": listed(accuracy), "mean_entropy": listed(entropy), "ece": listed(ece),
           "available": [float(v) for v in available.mean(axis=0)]}
    if interval:
        out["accuracy_interval"] = [
            list(intervals.bootstrap(hit[available[:, f], f].astype(np.float64),
                                     seed=f)[1:3]) if some[f] else None
            for f in range(log_probs.shape[1])]
    return out


def _series(stream: Stream, fused_lp: np.ndarray, labels: np.ndarray) -> dict[str, dict]:
    series = {name: _measures(stream.log_probs[:, :, i], stream.mask[:, :, i], labels,
                              interval=True)
              for i, name in enumerate(stream.modalities)}
    series[FUSED] = _measures(fused_lp, np.ones(fused_lp.shape[:2], bool), labels,
                              interval=True)
    return series


def early_curves(classifiers: Classifiers, episodes: Episodes, scenario: Scenario,
                 config: config_dict.ConfigDict, *, final: ClassifierOutputs | None = None,
                 timeline: str = "recorded", fractions=FRACTIONS, from_onset_s=FROM_ONSET_S,
                 before_end_s=BEFORE_END_S) -> tuple[EarlyCurves, Stream]:
    """Early-intention curves of ``episodes`` and their stream.

    Args:
      classifiers, episodes, scenario, config: the trained modalities and the episodes
        they are measured on.
      final: the batch predictions of ``episodes`` (reused where a modality streams none).
      timeline: the name the curves carry (the world's ``world.timeline``, or
        ``"recorded"``).
      fractions, from_onset_s, before_end_s: the three sets of cuts (rising fractions of
        the reach, rising seconds from its onset, falling seconds before its end).

    Returns:
      ``(curves, stream)``: the stream at every cut of the first two sets and at the
      episode's end, in time order per episode (what :func:`save_stream` writes; its last
      posterior is the batch pipeline's).
    """
    from jaxintent.gesture import predict_prefixes

    sets = [cuts_at_fractions(episodes, fractions), cuts_from_onset(episodes, from_onset_s),
            clock.episode_end(episodes)[:, None], cuts_before_end(episodes, before_end_s)]
    sizes = np.cumsum([0, *(c.shape[1] for c in sets)])
    both = predict_stream(classifiers, episodes, scenario, config, np.concatenate(sets, 1),
                          final=final)
    by_fraction, by_onset, at_end, by_time = (
        both.take(slice(a, b)) for a, b in zip(sizes[:-1], sizes[1:], strict=True))
    labels = np.asarray(episodes.labels)
    f = np.asarray(fractions, np.float64)
    duration = both.reach_duration[:, None]
    before = (1.0 - f)[None, :] * duration                                  # [E, F]
    prefix = predict_prefixes(classifiers.params["gesture"], episodes.gesture.human,
                              before, config.gesture, episodes.gesture.sample_rate)
    rate = float(episodes.gesture.sample_rate)
    # The simulator's true phase of the last sample of each prefix.
    true_phase = np.floor((duration - before) * rate + 1e-6) / rate / np.maximum(
        duration, 1e-9)
    ok = np.asarray(prefix.available)
    error = np.abs(np.asarray(prefix.phase) - true_phase)
    n = len(f)
    phase = {"mean_abs_error": [float(error[ok[:, i], i].mean()) if ok[:, i].any() else None
                                for i in range(n)],
             "p90_abs_error": [float(np.quantile(error[ok[:, i], i], 0.9))
                               if ok[:, i].any() else None for i in range(n)],
             "mean_estimate": [float(np.asarray(prefix.phase)[ok[:, i], i].mean())
                               if ok[:, i].any() else None for i in range(n)]}
    curves = EarlyCurves(
        timeline, tuple(float(x) for x in fractions), tuple(float(x) for x in from_onset_s),
        tuple(float(x) for x in before_end_s),
        _series(by_fraction, fused(by_fraction), labels),
        _series(by_onset, fused(by_onset), labels),
        _series(by_time, fused(by_time), labels), _series(at_end, fused(at_end), labels),
        phase)
    return curves, _in_time_order(both.take(slice(0, sizes[3])))


def _in_time_order(stream: Stream) -> Stream:
    """The stream with each episode's cuts sorted by time (stable: ties keep their order)."""
    order = np.argsort(stream.times, axis=1, kind="stable")
    return stream._replace(times=np.take_along_axis(stream.times, order, 1),
                           log_probs=np.take_along_axis(stream.log_probs,
                                                        order[..., None, None], 1),
                           mask=np.take_along_axis(stream.mask, order[..., None], 1))


def save_stream(stream: Stream, labels: np.ndarray, intentions, path: str | Path) -> Path:
    """Writes a stream (and the episodes' labels) as one ``.npz``."""
    path = Path(path)
    write_npz(path, {"format": np.asarray(STREAM_FORMAT),
                     "format_version": np.asarray(STREAM_FORMAT_VERSION, np.int64),
                     "times": stream.times, "log_probs": stream.log_probs,
                     "mask": stream.mask, "reach_onset": stream.reach_onset,
                     "reach_duration": stream.reach_duration,
                     "labels": np.asarray(intentions, dtype=str)[np.asarray(labels)],
                     "modalities": np.asarray(stream.modalities, dtype=str),
                     "intentions": np.asarray(intentions, dtype=str)})
    return path


class SavedStream(NamedTuple):
    stream: Stream
    labels: np.ndarray            # [E] intention index
    intentions: tuple[str, ...]


def load_stream(path: str | Path) -> SavedStream:
    """Reads a stream written by :func:`save_stream` (format version 1, cuts named by
    seconds before the reach's end, reads with the reach's onset at 0).

    Raises:
      ValueError: naming the file and the key at fault.
    """
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"{path}: no such file (jaxintent reproduce writes "
                         "outputs/stream-episodes.npz)")
    arrays = read_npz(path, what="stream file")
    what = str(path)
    if str(require(arrays, "format", what)) != STREAM_FORMAT:
        raise ValueError(f"{path}: key 'format' must be {STREAM_FORMAT!r}")
    version = int(arrays["format_version"]) if "format_version" in arrays else 1
    if version not in (1, STREAM_FORMAT_VERSION):
        raise ValueError(f"{path}: key 'format_version' is {version}; this version of "
                         f"jaxintent reads 1 and {STREAM_FORMAT_VERSION}")
    log_probs = np.asarray(require(arrays, "log_probs", what), np.float32)
    mask = np.asarray(require(arrays, "mask", what), bool)
    duration = np.asarray(require(arrays, "reach_duration", what), np.float64)
    times_key = "before_end" if version == 1 else "times"
    times = np.asarray(require(arrays, times_key, what), np.float64)
    onset = (np.zeros(duration.shape) if version == 1
             else np.asarray(require(arrays, "reach_onset", what), np.float64))
    intentions = tuple(str(x) for x in require(arrays, "intentions", what))
    modalities = tuple(str(x) for x in require(arrays, "modalities", what))
    if (log_probs.ndim != 4 or mask.shape != log_probs.shape[:3]
            or times.shape != log_probs.shape[:2] or duration.shape != log_probs.shape[:1]
            or onset.shape != duration.shape
            or log_probs.shape[2:] != (len(modalities), len(intentions))):
        raise ValueError(f"{path}: keys 'log_probs' {log_probs.shape}, 'mask' {mask.shape}, "
                         f"{times_key!r} {times.shape}, 'reach_duration' "
                         f"{duration.shape} do not agree ([E, F, M, K], [E, F, M], [E, F], "
                         f"[E] with M = {len(modalities)}, K = {len(intentions)})")
    names = [str(x) for x in require(arrays, "labels", what)]
    unknown = sorted(set(names) - set(intentions))
    if unknown or len(names) != log_probs.shape[0]:
        raise ValueError(f"{path}: key 'labels' must name one of {list(intentions)} per "
                         f"episode; got {len(names)} labels, unknown {unknown}")
    labels = np.array([intentions.index(n) for n in names], np.int32)
    if version == 1:  # seconds before the reach's end, the reach starting at 0
        times = duration[:, None] - times
    return SavedStream(Stream(times, log_probs, mask, modalities, onset, duration), labels,
                       intentions)


def replay_episode(saved: SavedStream, episode: int, fusion=None) -> dict[str, Any]:
    """The fused posterior after every event of one episode, with each modality's rows
    (``fusion``: a ``reliability.Fusion``, or ``None`` for the IOP).

    Raises:
      ValueError: for an episode index out of range.
    """
    stream = saved.stream
    count = stream.log_probs.shape[0]
    if not 0 <= episode < count:
        raise ValueError(f"--episode {episode}: the stream holds episodes 0 to {count - 1}")
    one = stream.episodes(slice(episode, episode + 1))
    posterior = fused(one, fusion)[0]                                       # [F, K]
    return {"episode": episode, "label": saved.intentions[int(saved.labels[episode])],
            "fusion": "iop" if fusion is None else fusion.name,
            "reach_duration_s": float(one.reach_duration[0]),
            "times_s": one.since_onset[0].tolist(),
            "fractions": one.fractions[0].tolist(), "intentions": list(saved.intentions),
            "modalities": list(stream.modalities),
            "posterior": np.exp(posterior).tolist(),
            "per_modality": {m: {"available": one.mask[0, :, i].tolist(),
                                 "probs": np.where(one.mask[0, :, i, None],
                                                   np.exp(one.log_probs[0, :, i]),
                                                   np.nan).tolist()}
                             for i, m in enumerate(stream.modalities)}}
