"""A run's trained classifiers on disk, reused only where they were trained on the same inputs.

``jaxintent reproduce`` saves its classifiers in ``<run>/classifiers/``: each modality's
checkpoint (its ``Modality.save``) and ``classifiers.json``, which records what they were
trained from (:func:`training_inputs`): per modality its config section and its training
data (for the simulated world, the inputs of the world part it trains on,
:func:`jaxintent.world.cache.part_inputs`; for recorded data, the path and a digest of
the part's contents), the seed of the training keys, and the code
(:func:`jaxintent.fingerprint.code`). :func:`load_classifiers` compares that record with
the present run's and refuses, naming every differing field, where they differ: a
classifier is never reused for inputs it was not trained on.
"""

from __future__ import annotations

import json
import logging
from pathlib import Path
from typing import Any

import jax
from ml_collections import config_dict

from jaxintent import fingerprint
from jaxintent.data._atomic import replaced_folder
from jaxintent.data.types import Dataset
from jaxintent.modality import Modality
from jaxintent.pipeline import registry
from jaxintent.pipeline._train import Classifiers, train
from jaxintent.timing import Timings

log = logging.getLogger("jaxintent")

FORMAT = "jaxintent.classifiers/1"
INDEX = "classifiers.json"
CLASSIFIERS = "classifiers"  # the folder in a run's output folder
SHOWN = 12  # differing fields listed in a refusal


def training_inputs(config: config_dict.ConfigDict, modalities: tuple[Modality, ...], *,
                    dataset: Dataset | None = None, data: str | Path | None = None,
                    timeline: str | None = None) -> dict[str, Any]:
    """What ``train(dataset, config, key=jax.random.PRNGKey(config.seed), modalities=...)``
    computes its classifiers from: ``{"seed", "code", "data", "modalities": {name:
    {"config", "part", "key", ["sha256"]}}}``.

    Args:
      config: the run's full config.
      modalities: the modalities trained.
      dataset: the training dataset, when it was loaded from ``data``.
      data: the dataset directory of recorded data (each training part is then named by a
        digest of its contents, wherever the folder lies); ``None``: the simulated world
        of ``config``, whose training parts are named by the world inputs they share
        (:func:`jaxintent.world.cache.part_inputs`: seed, scenario, ``world`` section
        without the episode counts, timeline), so they need not be generated to be
        compared.
      timeline: the world's timeline the training parts were generated on (default: the
        config's ``world.timeline``).
    """
    from jaxintent.world.cache import part_inputs
    from jaxintent.world.timeline import timeline_of

    if data is not None and dataset is None:
        raise ValueError("training_inputs: recorded data (data=) needs its dataset")
    shared = {"source": "recorded"}
    if data is None:
        timeline = timeline_of(config.world, timeline)
        parts = []
        for m in modalities:
            part = part_inputs(config, m.train_field, seed=config.seed, timeline=timeline)
            del part["part"], part["code"]  # named per modality; the code once, below
            parts.append(part)
        if any(p != parts[0] for p in parts):
            raise AssertionError("training_inputs: the training parts' world inputs differ")
        shared = {"source": "simulated kitchen", **(parts[0] if parts else {})}
    per_modality = {}
    for i, m in enumerate(modalities):
        per_modality[m.name] = {
            "config": config[m.name].to_dict() if m.name in config else None,
            "part": m.train_field,
            # train() splits the seed's key into one key per modality trained together.
            "key": {"index": i, "of": len(modalities)}}
        if data is not None:
            per_modality[m.name]["sha256"] = fingerprint.content(getattr(dataset,
                                                                         m.train_field))
    return {"seed": int(config.seed), "code": fingerprint.code(), "data": shared,
            "modalities": per_modality}


def save_classifiers(classifiers: Classifiers, folder: str | Path, inputs: dict[str, Any]
                     ) -> Path:
    """Writes every classifier's checkpoint and ``classifiers.json`` (with ``inputs``, from
    :func:`training_inputs`) to ``folder``, replacing what it held (atomically: a temporary
    folder, then a rename). Returns ``folder``."""
    folder = Path(folder)
    with replaced_folder(folder) as tmp:
        files = {}
        for m in classifiers.modalities:
            files[m.name] = f"{m.name}{m.checkpoint_suffix}"
            m.save(classifiers.params[m.name], tmp / files[m.name])
        (tmp / INDEX).write_text(json.dumps({"format": FORMAT, "files": files,
                                             "inputs": inputs}, indent=1) + "\n")
    return folder


def classifiers_folder(path: str | Path) -> Path:
    """The classifiers folder of ``path``: a run's output folder (``<run>/classifiers``) or
    a classifiers folder itself."""
    path = Path(path)
    if (path / CLASSIFIERS / INDEX).is_file():
        return path / CLASSIFIERS
    if (path / INDEX).is_file():
        return path
    if not path.exists():
        raise ValueError(f"{path}: no such run folder")
    raise ValueError(f"{path}: holds no saved classifiers ({CLASSIFIERS}/{INDEX}); a "
                     "finished `jaxintent reproduce` run saves them there")


def checkpoint_file(path: str | Path, modality: str) -> Path:
    """The checkpoint of one modality among the classifiers saved in ``path`` (see
    :func:`classifiers_folder`), e.g. for ``jaxintent speech predict --classifiers``."""
    folder = classifiers_folder(path)
    files = _index(folder)["files"]
    if modality not in files:
        raise ValueError(f"{folder / INDEX}: holds no {modality} classifier (it has "
                         f"{sorted(files)})")
    return folder / files[modality]


def _index(folder: Path) -> dict[str, Any]:
    path = folder / INDEX
    try:
        index = json.loads(path.read_text())
    except (OSError, ValueError) as e:
        raise ValueError(f"{path}: not readable as JSON ({e})") from None
    if not isinstance(index, dict) or index.get("format") != FORMAT \
            or not isinstance(index.get("files"), dict):
        raise ValueError(f"{path}: not a jaxintent classifiers index (expected format "
                         f"{FORMAT!r} and its files)")
    return index


def load_classifiers(path: str | Path, inputs: dict[str, Any],
                     modalities: tuple[Modality, ...] | None = None) -> Classifiers:
    """The classifiers saved in ``path`` (see :func:`classifiers_folder`), if they were
    trained on ``inputs``.

    Args:
      path: a run's output folder or its ``classifiers`` folder.
      inputs: the present run's :func:`training_inputs`.
      modalities: the modalities wanted (default: the registry's).

    Raises:
      ValueError: naming the folder and every field in which the recorded inputs differ
        from ``inputs`` (a config field, the seed, the data, the code), or the file that
        is missing or not a checkpoint.
    """
    folder = classifiers_folder(path)
    modalities = registry.modalities() if modalities is None else tuple(modalities)
    index = _index(folder)
    recorded = index.get("inputs")
    if not isinstance(recorded, dict):
        recorded = {}
    differ = fingerprint.differences(_of(recorded, modalities), _of(inputs, modalities))
    if differ:
        more = f"\n  ... and {len(differ) - SHOWN} more" if len(differ) > SHOWN else ""
        raise ValueError(
            f"{folder}: these classifiers were trained on other inputs than this run's, so "
            f"they are not reused; {len(differ)} field(s) differ (trained with → now):\n  "
            + "\n  ".join(differ[:SHOWN]) + more + "\nLeave out --classifiers to train "
            "anew, or run with the config (and code) they were trained with.")
    params = {m.name: m.load(folder / index["files"][m.name]) for m in modalities}
    return Classifiers(modalities, params)


def _of(inputs: dict[str, Any], modalities: tuple[Modality, ...]) -> dict[str, Any]:
    """The part of training inputs that the classifiers of ``modalities`` depend on."""
    per_modality = inputs.get("modalities") or {}
    return {"seed": inputs.get("seed"), "code": inputs.get("code"), "data": inputs.get("data"),
            "modalities": {m.name: per_modality.get(m.name) for m in modalities}}


def trained(config: config_dict.ConfigDict, dataset: Dataset | None, save: Path | None, *,
            data: str | Path | None = None, reuse: Path | None = None,
            modalities: tuple[Modality, ...] | None = None, timeline: str | None = None,
            progress: bool = False, timings: Timings | None = None) -> Classifiers:
    """A run's classifiers: trained on ``dataset`` (with the key of ``config.seed``) or,
    with ``reuse`` (a classifiers folder), loaded from it if they were trained on this
    run's inputs (else ``ValueError`` names the differing fields); saved to ``save``
    either way (unless ``None``), with the inputs (:func:`training_inputs`).

    ``dataset`` may be ``None`` where ``reuse`` is given and the data are the simulated
    world's (``data`` None): their inputs are the config's, so nothing need be generated.
    """
    modalities = registry.modalities() if modalities is None else tuple(modalities)
    if dataset is None and (reuse is None or data is not None):
        raise ValueError("trained: a dataset is needed to train, or to digest recorded data")
    inputs = training_inputs(config, modalities, data=data, timeline=timeline,
                             dataset=None if data is None else dataset)
    if reuse is None:
        assert dataset is not None  # checked above
        classifiers = train(dataset, config, key=jax.random.PRNGKey(config.seed),
                            modalities=modalities, progress=progress, timings=timings)
    else:
        with (timings or Timings()).timed("load_classifiers"):
            classifiers = load_classifiers(reuse, inputs, modalities)
        log.info("reusing the classifiers of %s (%s): trained on this run's inputs", reuse,
                 ", ".join(classifiers.names))
    if save is not None and (reuse is None
                             or Path(reuse).resolve() != Path(save).resolve()):
        save_classifiers(classifiers, save, inputs)
    return classifiers
