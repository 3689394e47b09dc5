"""The main job: the paper's evaluation, end to end, on the simulated kitchen (or your data).

``run(config, out)`` generates (or loads) a dataset, trains every registered modality,
predicts log-probabilities for the multimodal test episodes, fuses all 2^M − 1 modality
subsets in one jitted call, computes the paper's measures (accuracy, entropy, score
difference) and calibration measures per subset, compares fixed and learned fusion under
clean and degraded sensing, measures early-intention curves (:mod:`jaxintent.early`:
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

from jaxintent import early, paper, reliability, seeds
from jaxintent.data.outputs import ClassifierOutputs, save_outputs
from jaxintent.data.types import Dataset
from jaxintent.pipeline import (
    Classifiers,
    Predictions,
    SubsetMetrics,
    compare_to_reference,
    evaluate_all_subsets,
    predict,
    train,
)
from jaxintent.timing import Timings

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
    early_intention: Any = None                # early.EarlyCurves of the test episodes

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
                 else self.early_intention.to_json())
        return d


def run(config: config_dict.ConfigDict, out: str | Path, *, data: str | Path | None = None,
        progress: bool = True) -> Results:
    """Runs the main job and writes its results to ``out``.

    Args:
      config: a full experiment config (see ``configs/default.py``).
      out: output directory (created; existing files in it are replaced).
      data: a dataset directory to load instead of generating the simulated kitchen.
      progress: progress bars on stderr (messages go to the ``jaxintent`` logger).

    Returns:
      The :class:`Results` (also written as ``results.json``).
    """
    from jaxintent import report

    out = Path(out)
    (out / "outputs").mkdir(parents=True, exist_ok=True)
    timings = Timings()
    with timings.timed("data"):
        dataset = _dataset(config, data, progress)
    classifiers = train(dataset, config, key=jax.random.PRNGKey(config.seed),
                        progress=progress, timings=timings)
    with timings.timed("predict"):
        clean = {split: predict(classifiers, getattr(dataset, split), dataset.scenario, config)
                 for split in SPLITS}
    with timings.timed("fuse_and_evaluate"):
        test = dataset.episodes
        evaluation = evaluate_all_subsets(clean["episodes"].log_probs, clean["episodes"].mask,
                                          test.labels, classifiers.names)
        claims = paper.check_claims(evaluation.metrics)
    with timings.timed("fusion_methods"):
        fusion_methods = compare_fusion(dataset, classifiers, clean, config, out / "outputs")
    with timings.timed("early_intention"):
        curves, stream = early.early_curves(classifiers, test, dataset.scenario, config,
                                            final=clean["episodes"])
        early.save_stream(stream, test.labels, dataset.scenario.intention_names,
                          out / "outputs" / "stream-episodes.npz")
        log.info("early intention: fused accuracy %s at %s of the reach", ", ".join(
            f"{a:.2f}" for a in curves.by_fraction[early.FUSED]["accuracy"]),
            "/".join(f"{f:g}" for f in curves.fractions))
    results = Results(
        config=config.to_dict(), modalities=classifiers.names,
        intentions=dataset.scenario.intention_names, labels=np.asarray(test.labels),
        subsets=evaluation.metrics, claims=claims, fusion_methods=fusion_methods,
        fusion_comparisons={c: compare_to_reference(m) for c, m in fusion_methods.items()},
        classifiers=classifiers.summary(), timing_s={}, versions=versions(),
        machine={"platform": platform.platform(), "jax_backend": jax.default_backend()},
        early_intention=curves)
    with timings.timed("report"):
        report.write_report(results._replace(timing_s=timings.rounded()), evaluation,
                            dataset, classifiers, out)
    results = results._replace(timing_s=timings.rounded(total=True))
    (out / "results.json").write_text(json.dumps(results.to_json(), indent=1,
                                                 default=_json_default) + "\n")
    log.info("wrote %s and %s (%.0f s)", out / "results.json", out / "report.md",
             results.timing_s["total"])
    return results


def _dataset(config: config_dict.ConfigDict, data: str | Path | None, progress: bool
             ) -> Dataset:
    from jaxintent import data as data_lib
    from jaxintent import world

    if data is None:
        log.info("generating the simulated kitchen dataset")
        dataset = world.generate(config, progress=progress)
    else:
        log.info("loading %s", data)
        dataset = data_lib.load(data)
    for part in SPLITS:
        if getattr(dataset, part) is None:
            raise ValueError(f"dataset has no {part} (multimodal episodes); the main job "
                             "needs test and calibration episodes")
    return dataset


def compare_fusion(dataset: Dataset, classifiers: Classifiers,
                   clean: dict[str, Predictions], config: config_dict.ConfigDict,
                   outputs_dir: Path) -> dict[str, dict[str, Any]]:
    """Fixed against learned fusion, clean and under each degraded sensing condition.

    Degradations hit the calibration and the test episodes alike (a noisy microphone stays
    noisy), each split with its own seed stream and its own noise recordings, none of
    them the keyword spotter's training noise; only the modalities whose recordings a
    degradation touched are re-classified.
    Every condition's classifier outputs are saved to ``outputs_dir/<condition>-<split>.npz``.

    Returns:
      condition -> ``reliability.compare_methods`` result.
    """
    from jaxintent import world
    from jaxintent.world.degrade import degrade_episodes

    conditions = {"clean": {}, **{name: dict(c) for name, c in
                                  config.reliability_conditions.items()}}
    noise = {split: world.evaluation_noise(config, NOISE_SPLIT[split]) for split in SPLITS}
    scenario = dataset.scenario
    fusion_methods = {}
    for c, (condition, degradation) in enumerate(conditions.items()):
        outputs = {}
        for s, split in enumerate(SPLITS):
            episodes, predictions = getattr(dataset, split), clean[split]
            if degradation:
                rng = seeds.rng(config.seed, "reproduce_conditions", c, s)
                degraded = degrade_episodes(episodes, noise=noise[split], rng=rng,
                                            **degradation)
                predictions = predict(classifiers, degraded, scenario, config,
                                      reuse=(episodes, predictions))
            outputs[split] = ClassifierOutputs(
                log_probs=predictions.log_probs, mask=predictions.mask, labels=episodes.labels,
                modalities=predictions.modalities, intentions=scenario.intention_names)
            save_outputs(outputs[split], outputs_dir / f"{condition}-{split}.npz")
        fusion_methods[condition] = reliability.compare_methods(
            outputs["calibration"], outputs["episodes"], config.reliability)
        log.info("fusion methods, %s: %s", condition, ", ".join(
            f"{m} acc {r['accuracy']:.2f} nll {r['nll']:.2f}"
            for m, r in fusion_methods[condition].items()))
    return fusion_methods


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
