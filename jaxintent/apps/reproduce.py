"""The main job: the paper's evaluation, end to end, on the simulated kitchen (or your data).

``run(config, out)`` generates (or loads) a dataset, trains every registered modality,
predicts log-probabilities for the multimodal test episodes, fuses all 2^M − 1 modality
subsets in one jitted call, computes the paper's measures (accuracy, entropy, score
difference) and calibration measures per subset, compares fixed and learned fusion under
clean and degraded sensing, measures early-intention curves (:mod:`jaxintent.apps.early`:
the streaming posterior while the person is still reaching), and writes ``results.json``,
figures and ``report.md`` to ``out``.
"""

from __future__ import annotations

import importlib.metadata
import json
import logging
import platform
from pathlib import Path
from typing import Any, NamedTuple

import jax
import numpy as np
from ml_collections import config_dict

from jaxintent import reliability, seeds
from jaxintent.apps import early, paper
from jaxintent.data.outputs import ClassifierOutputs, save_outputs
from jaxintent.data.types import Dataset
from jaxintent.pipeline import (
    CLASSIFIERS,
    Classifiers,
    SubsetMetrics,
    classifiers_folder,
    compare_to_reference,
    evaluate_all_subsets,
    predict,
    train,
    trained,
)
from jaxintent.timing import Timings
from jaxintent.world.cache import WorldCache
from jaxintent.world.timeline import TIMELINES

__all__ = ["Results", "predict", "run", "train", "versions"]

log = logging.getLogger("jaxintent")
VERSIONED = ("jaxintent", "jax", "jaxlib", "flax", "optax", "numpy", "mujoco", "mujoco-mjx")
SPLITS = ("episodes", "calibration")  # test episodes, calibration episodes
NOISE_SPLIT = {"episodes": "test", "calibration": "calibration"}


class Results(NamedTuple):
    """Everything the main job measured; ``to_json()`` is ``results.json``."""

    config: dict[str, Any]
    modalities: tuple[str, ...]
    intentions: tuple[str, ...]
    labels: np.ndarray                         # [N] true intention of each test episode
    subsets: tuple[SubsetMetrics, ...]         # 2^M − 1, by size then modality order
    claims: paper.Claims
    fusion_methods: dict[str, dict[str, Any]]  # condition -> method -> scores
    # condition -> learned method -> paired intervals against the IOP
    fusion_comparisons: dict[str, dict[str, dict[str, Any]]]
    classifiers: dict[str, dict[str, Any]]     # modality -> what its fit recorded
    timing_s: dict[str, float]
    versions: dict[str, str]
    machine: dict[str, str]
    # timeline -> early.EarlyCurves of the test episodes: the run's own timeline first,
    # then (for the simulated world) the other one, the same episodes re-timed
    early_intention: dict[str, Any] | None = None
    # where the episodes came from: {"source": "simulated kitchen" | "recorded", "path": the
    # dataset directory or None, "provenance": a recorded dataset's own notes or None}
    data: dict[str, Any] | None = None
    # the classifiers folder they were reused from (``run(classifiers=...)``); None:
    # trained in this run
    classifiers_from: str | None = None

    @property
    def all_fused(self) -> SubsetMetrics:
        """The subset of every modality."""
        return self.subsets[-1]

    def to_json(self) -> dict[str, Any]:
        d = self._asdict()
        d.update(modalities=list(self.modalities), intentions=list(self.intentions),
                 labels=np.asarray(self.labels).tolist(),
                 subsets=[s.to_json() for s in self.subsets], claims=self.claims.to_json(),
                 fusion_comparisons={c: {m: {k: v.to_json() for k, v in d.items()}
                                         for m, d in methods.items()}
                                     for c, methods in self.fusion_comparisons.items()},
                 early_intention=None if self.early_intention is None
                 else {name: c.to_json() for name, c in self.early_intention.items()})
        return d


def run(config: config_dict.ConfigDict, out: str | Path, *, data: str | Path | None = None,
        progress: bool = True, classifiers: str | Path | None = None,
        cache: WorldCache | None = None) -> Results:
    """Runs the main job and writes its results to ``out``.

    Args:
      config: a full experiment config (see ``configs/default.py``).
      out: output directory (created; existing files in it are replaced).
      data: a dataset directory to load instead of generating the simulated kitchen.
      progress: progress bars on stderr (messages go to the ``jaxintent`` logger).
      classifiers: a finished run's folder (or its ``classifiers`` folder) whose
        classifiers to use instead of training them; refused, naming the differing
        fields, unless they were trained on this run's inputs
        (:func:`jaxintent.pipeline.load_classifiers`).
      cache: where generated world parts are taken from and kept
        (:mod:`jaxintent.world.cache`); ``None``: generate everything.

    Returns:
      The :class:`Results` (also written as ``results.json``). The classifiers are saved
      in ``out/classifiers`` (those of the timeline ablation in
      ``out/classifiers/ablation-<timeline>``), for ``classifiers=`` of later runs.
    """
    from jaxintent.apps import report

    out = Path(out)
    (out / "outputs").mkdir(parents=True, exist_ok=True)
    timings = Timings(announce=progress)
    reuse = None if classifiers is None else classifiers_folder(classifiers)
    with timings.timed("data"):
        dataset = _dataset(config, data, progress, cache)
    models = trained(config, dataset, out / CLASSIFIERS, data=data, reuse=reuse,
                     progress=progress, timings=timings)
    with timings.timed("predict"):
        clean = {split: predict(models, getattr(dataset, split), dataset.scenario, config)
                 for split in SPLITS}
    with timings.timed("fuse_and_evaluate"):
        test = dataset.episodes
        assert test is not None  # _dataset checked
        evaluation = evaluate_all_subsets(clean["episodes"].log_probs, clean["episodes"].mask,
                                          test.labels, models.names)
        claims = paper.check_claims(evaluation.metrics)
    with timings.timed("fusion_methods"):
        fusion_methods = compare_fusion(dataset, models, clean, config, out / "outputs")
    timeline = "recorded" if data is not None else world_timeline(config)
    with timings.timed("early_intention"):
        curves, stream = early.early_curves(models, test, dataset.scenario, config,
                                            final=clean["episodes"], timeline=timeline)
        early.save_stream(stream, test.labels, dataset.scenario.intention_names,
                          out / "outputs" / "stream-episodes.npz")
        _log_early(curves)
    early_intention = {timeline: curves}
    if data is None:  # the simulated world: its other timeline beside it
        with timings.timed("timeline_ablation"):
            other = next(t for t in TIMELINES if t != timeline)
            early_intention[other] = timeline_ablation(
                config, models, other, cache=cache, progress=progress,
                reuse=None if reuse is None else reuse / f"ablation-{other}",
                save=out / CLASSIFIERS / f"ablation-{other}")
            _log_early(early_intention[other])
    results = Results(
        config=config.to_dict(), modalities=models.names,
        intentions=dataset.scenario.intention_names, labels=np.asarray(test.labels),
        subsets=evaluation.metrics, claims=claims, fusion_methods=fusion_methods,
        fusion_comparisons={c: _comparisons(m) for c, m in fusion_methods.items()},
        classifiers=models.summary(), timing_s={}, versions=versions(),
        machine={"platform": platform.platform(), "jax_backend": jax.default_backend()},
        early_intention=early_intention,
        data={"source": "simulated kitchen" if data is None else "recorded",
              "path": None if data is None else str(data),
              "provenance": None if data is None  # the config holds the world's
              else json.loads(json.dumps(dataset.provenance, default=str))},
        classifiers_from=None if reuse is None else str(reuse))
    with timings.timed("report"):
        report.write_report(results._replace(timing_s=timings.rounded()), evaluation,
                            dataset, models, out)
    results = results._replace(timing_s=timings.rounded(total=True))
    (out / "results.json").write_text(json.dumps(results.to_json(), indent=1,
                                                 default=_json_default) + "\n")
    log.info("wrote %s and %s (%.0f s)", out / "results.json", out / "report.md",
             results.timing_s["total"])
    return results


def world_timeline(config: config_dict.ConfigDict) -> str:
    """The simulated world's timeline under ``config`` (``world.timeline``)."""
    from jaxintent.world import timeline_of

    return timeline_of(config.world)


def timeline_ablation(config: config_dict.ConfigDict, classifiers: Classifiers,
                      timeline: str, *, save: Path, reuse: Path | None = None,
                      cache: WorldCache | None = None, progress: bool = False) -> Any:
    """The early-intention curves of the same test episodes on another timeline.

    The world's parts that depend on the timeline (``jaxintent.world.TIMED_PARTS``: the
    gaze training recordings and the episodes) are generated on ``timeline`` from the
    same seed streams, so the sentences, reaches and scenes are the same recordings and
    only the gaze and the clock differ; the modalities that train on a timed part (gaze)
    are refitted on it (or taken from ``reuse``, a classifiers folder of an earlier
    ablation, where it has them: see :func:`trained`) and saved to ``save``, the others
    kept.
    """
    from jaxintent import world

    dataset = world.generate(config, parts=("gaze", "episodes"), timeline=timeline,
                             progress=False, cache=cache)
    refit = tuple(m for m in classifiers.modalities if m.train_field in world.TIMED_PARTS)
    if reuse is not None:
        try:
            reuse = classifiers_folder(reuse)
        except ValueError:  # a run without an ablation (of recorded data): fit it here
            reuse = None
    fitted = trained(config, dataset, save, reuse=reuse, modalities=refit, timeline=timeline,
                     progress=progress)
    both = classifiers._replace(params={**classifiers.params, **fitted.params})
    episodes = dataset.episodes
    assert episodes is not None  # generated: parts=("gaze", "episodes")
    final = predict(both, episodes, dataset.scenario, config)
    curves, _ = early.early_curves(both, episodes, dataset.scenario, config,
                                   final=final, timeline=timeline)
    return curves


def _log_early(curves) -> None:
    fused = curves.by_onset[early.FUSED]["accuracy"]
    log.info("early intention (%s timeline): fused accuracy %s at %s s from the reach's "
             "onset", curves.timeline, ", ".join(f"{a:.2f}" for a in fused[::4]),
             "/".join(f"{t:g}" for t in curves.from_onset_s[::4]))


def _comparisons(methods: dict[str, dict]) -> dict[str, dict[str, Any]]:
    """Each learned method against the IOP; the context-conditioned pool also against the
    static weighted pool (``"context_vs_weighted"``), the comparison it exists for."""
    out = compare_to_reference(methods)
    if "context" in methods:
        out["context_vs_weighted"] = compare_to_reference(methods, "weighted")["context"]
    return out


def _dataset(config: config_dict.ConfigDict, data: str | Path | None, progress: bool,
             cache: WorldCache | None) -> Dataset:
    from jaxintent import data as data_lib
    from jaxintent import world

    if data is None:
        log.info("generating the simulated kitchen dataset")
        dataset = world.generate(config, progress=progress, cache=cache)
    else:
        log.info("loading %s", data)
        dataset = data_lib.load(data)
    for part in SPLITS:
        if getattr(dataset, part) is None:
            raise ValueError(f"dataset has no {part} (multimodal episodes); the main job "
                             "needs test and calibration episodes")
    return dataset


def compare_fusion(dataset: Dataset, classifiers: Classifiers,
                   clean: dict[str, ClassifierOutputs], config: config_dict.ConfigDict,
                   outputs_dir: Path) -> dict[str, dict[str, Any]]:
    """Fixed against learned fusion, clean, under each degraded sensing condition, and
    under mixed degradation (``config.reliability_mixed``).

    Degradations hit the calibration and the test episodes alike (a noisy microphone stays
    noisy), each split with its own seed stream and its own noise recordings, none of
    them the keyword spotter's training noise; only the modalities whose recordings a
    degradation touched are re-classified. In the mixed condition every episode draws a
    level for each modality on its own (:func:`mixed_predictions`).
    Every condition's classifier outputs (with quality signals) are saved to
    ``outputs_dir/<condition>-<split>.npz``.

    Returns:
      condition -> ``reliability.compare_methods`` result.
    """
    from jaxintent import world
    from jaxintent.world.degrade import check_level

    conditions = {"clean": {}, **{name: check_level(c, f"reliability_conditions.{name}")
                                  for name, c in config.reliability_conditions.items()}}
    for name, level in config.get("reliability_mixed", {}).items():
        check_level(level, f"reliability_mixed.{name}")
    noise = {split: world.evaluation_noise(config, NOISE_SPLIT[split]) for split in SPLITS}
    fusion_methods = {}
    for c, (condition, degradation) in enumerate(conditions.items()):
        outputs = {split: _degraded(dataset, classifiers, clean, config, split, degradation,
                                    noise[split],
                                    seeds.rng(config.seed, "reproduce_conditions", c, s))
                   for s, split in enumerate(SPLITS)}
        fusion_methods[condition] = _compare(condition, outputs, config, outputs_dir)
    if config.get("reliability_mixed"):
        outputs, drawn = {}, {}
        for s, split in enumerate(SPLITS):
            predictions, drawn[split] = mixed_predictions(dataset, classifiers, clean, config,
                                                          split, noise[split], s)
            outputs[split] = predictions
            np.savez(outputs_dir / f"mixed-{split}-levels.npz", levels=drawn[split],
                     level_names=np.asarray(list(config.reliability_mixed), str),
                     modalities=np.asarray(classifiers.names, str))
        fusion_methods["mixed"] = _compare("mixed", outputs, config, outputs_dir)
        if "context" in fusion_methods["mixed"]:  # the test episodes' levels, for the figure
            fusion_methods["mixed"]["context"]["levels"] = {
                "names": list(config.reliability_mixed),
                **{m: drawn["episodes"][:, i].tolist()
                   for i, m in enumerate(classifiers.names)}}
    return fusion_methods


def mixed_predictions(dataset: Dataset, classifiers: Classifiers,
                      clean: dict[str, ClassifierOutputs], config: config_dict.ConfigDict,
                      split: str, noise: np.ndarray, index: int
                      ) -> tuple[ClassifierOutputs, np.ndarray]:
    """A split's predictions when each episode's modalities are degraded independently.

    The split is classified once at every level of ``config.reliability_mixed``; each
    episode then takes each modality's prediction (and quality) from the level it drew
    for that modality (:func:`jaxintent.world.degrade.draw_levels`). A modality's output
    depends only on its own recording, so this is the prediction of the episode whose
    recordings were degraded that way.

    Returns:
      ``(predictions, levels [E, M])``.
    """
    from jaxintent.world.degrade import draw_levels

    levels = list(config.reliability_mixed.values())
    per_level = [_degraded(dataset, classifiers, clean, config, split, dict(level), noise,
                           seeds.rng(config.seed, "reproduce_mixed_degradation", i, index))
                 for i, level in enumerate(levels)]
    episodes = getattr(dataset, split)
    drawn = draw_levels(len(episodes.labels), [m.episode_field for m in classifiers.modalities],
                        len(levels), seeds.rng(config.seed, "reproduce_mixed_levels", index))
    rows = np.arange(len(episodes.labels))[:, None]
    cols = np.arange(len(classifiers.modalities))[None]

    def gather(field):
        return np.stack([getattr(p, field) for p in per_level])[drawn, rows, cols]

    return per_level[0].replace(log_probs=gather("log_probs"), mask=gather("mask"),
                                quality=gather("quality")), drawn


def _degraded(dataset: Dataset, classifiers: Classifiers, clean: dict[str, ClassifierOutputs],
              config: config_dict.ConfigDict, split: str, degradation: dict,
              noise: np.ndarray, rng: np.random.Generator) -> ClassifierOutputs:
    """A split's predictions under one degradation (the clean ones where it is empty)."""
    from jaxintent.world.degrade import degrade_episodes

    episodes, predictions = getattr(dataset, split), clean[split]
    if not degradation:
        return predictions
    degraded = degrade_episodes(episodes, noise=noise, rng=rng, **degradation)
    return predict(classifiers, degraded, dataset.scenario, config,
                   reuse=(episodes, predictions))


def _compare(condition: str, outputs: dict[str, ClassifierOutputs],
             config: config_dict.ConfigDict, outputs_dir: Path) -> dict[str, Any]:
    for split, o in outputs.items():
        save_outputs(o, outputs_dir / f"{condition}-{split}.npz")
    result = reliability.compare_methods(outputs["calibration"], outputs["episodes"],
                                         config.reliability)
    log.info("fusion methods, %s: %s", condition, ", ".join(
        f"{m} acc {r['accuracy']:.2f} nll {r['nll']:.2f}" for m, r in result.items()))
    return result


def versions() -> dict[str, str]:
    """Installed versions of the packages results depend on."""
    found = {}
    for name in VERSIONED:
        try:
            found[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            pass
    return found


def _json_default(x):
    if isinstance(x, np.generic | np.ndarray | jax.Array):
        return np.asarray(x).tolist()
    if isinstance(x, tuple):
        return list(x)
    raise TypeError(f"not JSON-serialisable: {type(x).__name__}")
