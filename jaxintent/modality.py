"""The Modality interface: the pure functions that train and apply one classifier.

A modality is a NamedTuple of functions, in the spirit of ``optax.GradientTransformation``:
nothing in it holds state, and everything the pipeline needs to train a classifier, apply
it to multimodal episodes and keep it on disk is one field. The pipeline
(``jaxintent.pipeline``), the stress test, the configs and the results iterate a registry
of modalities (``jaxintent.pipeline.registry``) and name none.

The one rule for unavailable observations: ``predict_episodes`` returns an availability
mask beside the log-probabilities, and a row whose ``available`` is False holds
``UNAVAILABLE`` (0.0) in every entry -- finite, so that gradients and XLA stay clean, and
not a distribution, so that it is never mistaken for one. Fusion ignores such rows through
the mask (``jaxintent.fuse``); a uniform distribution is never smuggled in instead.

Beside its distribution a modality may say how far to trust it: ``quality`` gives a few
numbers per observation (a sentence's estimated SNR, the share of missing gaze samples),
read from the modality's raw data alone, from which fusion can learn weights that follow
the context (``jaxintent.reliability``); unavailable rows hold ``UNAVAILABLE`` there too.

Adding a modality (a cue from the direction of the reach, say)::

    def fit(reaches, scenario, config, *, key, progress=False):
        ...                                    # -> params (a pytree)

    def predict_episodes(params, episodes, scenario, config):
        ...                                    # -> (log_probs [E, K], available [E])

    pointing = Modality(
        name="pointing", train_field="gesture", episode_field="gesture",
        default_config=lambda: config_dict.ConfigDict({"scale": 0.1}),
        fit=fit, predict_episodes=predict_episodes,
        save=functools.partial(checkpoint.save, format="pointing/1"),
        load=functools.partial(checkpoint.load, PointingParams, format="pointing/1"))
    registry.register(pointing)                # now in every run, subset and report
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any, NamedTuple, Protocol

import jax
import numpy as np
from ml_collections import config_dict

from jaxintent.data.types import Dataset, Episodes
from jaxintent.scenario import Scenario

UNAVAILABLE = 0.0  # every entry of a log-probability row whose modality is unavailable


# The pipeline passes the leading arguments by position (``/``), so a modality names them
# as it likes (``clips``, ``reaches``, ``model``); the keywords are fixed.
class FitFn(Protocol):
    def __call__(self, data: Any, scenario: Scenario, config: config_dict.ConfigDict, /, *,
                 key: jax.Array, progress: bool = False) -> Any: ...


class PredictFn(Protocol):
    def __call__(self, params: Any, episodes: Episodes, scenario: Scenario,
                 config: config_dict.ConfigDict, /
                 ) -> tuple[jax.Array | np.ndarray, jax.Array | np.ndarray]: ...


class PrefixFn(Protocol):
    def __call__(self, params: Any, episodes: Episodes, scenario: Scenario,
                 config: config_dict.ConfigDict, times: np.ndarray, /
                 ) -> tuple[jax.Array | np.ndarray, jax.Array | np.ndarray]: ...


class QualityFn(Protocol):
    def __call__(self, params: Any, episodes: Episodes, scenario: Scenario,
                 config: config_dict.ConfigDict, /) -> jax.Array | np.ndarray: ...


def _no_summary(params: Any) -> dict[str, Any]:
    del params
    return {}


class Modality(NamedTuple):
    """One modality's classifier, as pure functions.

    Attributes:
      name: the name every result uses (``"speech"``); also the config section that holds
        its settings.
      train_field: the ``Dataset`` field ``fit`` trains on (``"keywords"``, ``"gesture"``,
        ``"gaze"``, ``"objects"``).
      episode_field: the ``Episodes`` field ``predict_episodes`` reads; when a degradation
        leaves that field untouched, the pipeline reuses the clean predictions.
      default_config: ``() -> ConfigDict``, the defaults with their reasons.
      fit: ``fit(data, scenario, config, *, key, progress=False) -> params``; deterministic
        given ``key`` (fits without randomness ignore it); ``progress`` lets a long fit show
        a progress bar.
      predict_episodes: ``(params, episodes, scenario, config) -> (log_probs [E, K],
        available [E] bool)``, log-probabilities over the scenario's intentions; rows with
        ``available`` False hold ``UNAVAILABLE``.
      save: ``(params, path) -> Path``, a checkpoint of the fitted parameters.
      load: ``(path) -> params``; ``ValueError`` naming the file if it is not one.
      summary: ``(params) -> dict``, what the fit recorded about itself (JSON-ready), for
        ``results.json``.
      predict_prefix: for streaming (:mod:`jaxintent.online`), ``(params, episodes,
        scenario, config, times [E, F]) -> (log_probs [E, F, K], available [E, F])``: the
        distribution from what had been observed by ``times[e, f]`` seconds on episode
        e's clock (:mod:`jaxintent.data.clock`: a recording's samples up to that time,
        :func:`jaxintent.data.clock.observed_samples`). Once every stream of the episode
        has ended (:func:`jaxintent.data.clock.episode_end`) it equals
        ``predict_episodes``. A prefix too short to classify (or before the stream's
        start) is unavailable, with ``UNAVAILABLE`` rows; ``times`` may hold ``-inf``
        and ``+inf``. ``None``: the modality has no incremental prediction, and a stream
        sees it only once the episode has ended.
      quality_names: the names of the quality signals, in the columns' order
        (``("snr_db", "keyword_margin")``); ``()`` for a modality without any.
      quality: ``(params, episodes, scenario, config) -> [E, Q]`` float, ``Q =
        len(quality_names)``: how trustworthy each episode's observation looks, computed
        from the modality's own raw data (never from the degradation that made it so),
        for fusion weights that depend on the context (:mod:`jaxintent.reliability`).
        Finite in every row; rows whose ``predict_episodes`` availability is False hold
        ``UNAVAILABLE``. ``None``: the modality offers no signals. :func:`check_quality`
        checks the output.
      checkpoint_suffix: the file suffix of ``save``'s checkpoints (``".npz"``,
        ``".msgpack"``), for the files of a run's saved classifiers.
    """

    name: str
    train_field: str
    episode_field: str
    default_config: Callable[[], config_dict.ConfigDict]
    fit: FitFn
    predict_episodes: PredictFn
    save: Callable[[Any, str | Path], Path]
    load: Callable[[str | Path], Any]
    summary: Callable[[Any], dict[str, Any]] = _no_summary
    predict_prefix: PrefixFn | None = None
    quality_names: tuple[str, ...] = ()
    quality: QualityFn | None = None
    checkpoint_suffix: str = ".npz"


def quick_fit(fit: Callable[..., Any]) -> FitFn:
    """``fit(data, scenario, config, *, key)`` as a :class:`FitFn`: for a fit that uses its
    key (an SVM's cross-validation split, say) and is quick, so it has no progress to show.
    """
    def modality_fit(data, scenario, config, *, key, progress=False):
        del progress
        return fit(data, scenario, config, key=key)

    return modality_fit


def training_data(modality: Modality, dataset: Dataset) -> Any:
    """The part of ``dataset`` that ``modality`` trains on; ``ValueError`` if it is absent."""
    data = getattr(dataset, modality.train_field, None)
    if data is None:
        raise ValueError(f"dataset has no {modality.train_field!r} data, which the "
                         f"{modality.name} modality trains on")
    return data


def check_prefix_predictions(modality: Modality, log_probs, available, shape: tuple[int, int],
                             num_intentions: int) -> tuple[np.ndarray, np.ndarray]:
    """:func:`check_predictions` for ``predict_prefix``: ``(log_probs [E, F, K] float32,
    available [E, F] bool)`` for ``times`` of ``shape`` ``(E, F)``."""
    return _checked(modality, "predict_prefix", log_probs, available, tuple(shape),
                    num_intentions, lambda e, f: f"episode {e}, cut {f} is available")


def check_predictions(modality: Modality, log_probs, available, num_episodes: int,
                      num_intentions: int) -> tuple[np.ndarray, np.ndarray]:
    """Boundary check of a modality's ``predict_episodes`` output, as numpy arrays.

    Returns ``(log_probs [E, K] float32, available [E] bool)`` with unavailable rows set to
    ``UNAVAILABLE``. Raises ``ValueError`` naming the modality for a wrong shape or a
    non-finite entry in an available row.
    """
    return _checked(modality, "predict_episodes", log_probs, available, (num_episodes,),
                    num_intentions, lambda e: f"episode {e} is available")


def check_quality(modality: Modality, quality, num_episodes: int) -> np.ndarray:
    """Boundary check of a modality's ``quality`` output, as float32 [E, Q] numpy.

    ``Q = len(modality.quality_names)``; a modality without signals (Q = 0) gives
    ``zeros((E, 0))`` whatever ``quality`` is.

    Raises:
      ValueError: naming the modality, for a shape other than [E, Q] (the expected one
        named) or for the first non-finite entry (its episode and signal named).
    """
    names = tuple(modality.quality_names)
    if not names:
        return np.zeros((num_episodes, 0), np.float32)
    try:
        q = np.asarray(quality, np.float32)
    except (TypeError, ValueError) as error:
        raise ValueError(f"{modality.name}.quality must return an [E, Q] array of numbers, "
                         f"got {type(quality).__name__}") from error
    if q.shape != (num_episodes, len(names)):
        raise ValueError(f"{modality.name}.quality returned shape {q.shape}; expected "
                         f"{(num_episodes, len(names))} (E = {num_episodes} episodes, one "
                         f"column per signal {list(names)})")
    bad = ~np.isfinite(q)
    if bad.any():
        e, j = (int(i) for i in np.argwhere(bad)[0])
        raise ValueError(f"{modality.name}.quality: signal {names[j]!r} of episode {e} is "
                         f"not finite: {q[e, j]}")
    return q


def _checked(modality: Modality, function: str, log_probs, available, shape: tuple[int, ...],
             num_intentions: int, where) -> tuple[np.ndarray, np.ndarray]:
    """The check of both: shapes ``shape + (K,)`` and ``shape``, bool availability, finite
    available rows (the first bad one named by ``where(*index)``)."""
    lp = np.asarray(log_probs, np.float32)
    ok = np.asarray(available)
    if lp.shape != (*shape, num_intentions) or ok.shape != shape:
        raise ValueError(f"{modality.name}.{function} returned log_probs {lp.shape} and "
                         f"available {ok.shape}; expected {(*shape, num_intentions)} and "
                         f"{shape}")
    if ok.dtype != bool:
        raise ValueError(f"{modality.name}.{function}: available must be bool, got "
                         f"{ok.dtype}")
    bad = ok & ~np.isfinite(lp).all(axis=-1)
    if bad.any():
        index = tuple(int(i) for i in np.argwhere(bad)[0])
        raise ValueError(f"{modality.name}.{function}: {where(*index)} but its "
                         f"log-probabilities are not finite: {lp[index].tolist()}")
    return np.where(ok[..., None], lp, np.float32(UNAVAILABLE)), ok
