"""jaxintent: multimodal intention recognition for human-robot interaction, in JAX.

The library's public API, importable from here:

* fusion: ``fuse`` (the Independent Opinion Pool, masked and weighted), ``fuse_subsets``
  and ``subset_masks`` (every modality subset at once), ``evaluate_subsets`` and
  ``evaluate_subsets_sharded`` (every subset's measures without the [S, N, K] tensor, a
  ``SubsetSummary``), ``PROBABILITY_FLOOR`` and ``LOG_PROBABILITY_FLOOR``;
* fusion models: ``FusionModel`` (a fusion method as pure functions) and ``Fusion`` (one
  with its fitted parameters), listed by ``reliability.registry``;
* classifier outputs: ``ClassifierOutputs`` (labelled per-modality distributions, the one
  type every part hands on) and ``OutputNames`` (the names of its axes);
* modalities: the ``Modality`` interface, ``UNAVAILABLE`` (the row of a missing
  observation), ``MODALITIES`` (the built-in modalities' names in registry order, loaded
  on first use so that ``import jaxintent.fusion`` does not import every modality);
* the scenario: ``Scenario`` and its ``Intention``;
* checks at the boundary: ``validate_distribution``, ``validate_labels``,
  ``validate_weights``, and ``checks`` (the checking mode: value checks of the jitted
  API's inputs, e.g. probabilities passed where log-probabilities belong);
* modules: ``metrics`` (accuracy, entropy, calibration), ``reliability`` (the fusion
  models, their fits and files) and ``online`` (streaming fusion).

The rest is imported by module: ``jaxintent.data`` (the dataset format and loaders),
``jaxintent.world`` (the simulated kitchen), ``jaxintent.speech``, ``jaxintent.gesture``,
``jaxintent.gaze`` and ``jaxintent.objects`` (the modalities), ``jaxintent.pipeline``
(train and predict every registered modality), ``jaxintent.robot`` (scene, gate,
simulators), ``jaxintent.plots`` (figures) and ``jaxintent.distributed``; the applications
built on them (the main job, the stress test) are in ``jaxintent.apps``.
"""

__version__ = "0.1.0"

from jaxintent import metrics, online, reliability
from jaxintent._evaluate_sharded import evaluate_subsets_sharded
from jaxintent._evaluate_subsets import SubsetSummary, evaluate_subsets
from jaxintent.data.outputs import ClassifierOutputs, OutputNames
from jaxintent.fusion import (
    LOG_PROBABILITY_FLOOR,
    PROBABILITY_FLOOR,
    fuse,
    fuse_subsets,
    subset_masks,
)
from jaxintent.modality import UNAVAILABLE, Modality
from jaxintent.reliability import Fusion, FusionModel
from jaxintent.scenario import Intention, Scenario
from jaxintent.validation import (
    checks,
    validate_distribution,
    validate_labels,
    validate_weights,
)

__all__ = [
    "LOG_PROBABILITY_FLOOR", "MODALITIES", "PROBABILITY_FLOOR", "UNAVAILABLE",
    "ClassifierOutputs", "Fusion", "FusionModel", "Intention", "Modality", "OutputNames",
    "Scenario", "SubsetSummary", "checks", "evaluate_subsets", "evaluate_subsets_sharded",
    "fuse", "fuse_subsets", "metrics", "online", "reliability", "subset_masks",
    "validate_distribution", "validate_labels", "validate_weights",
]


def __getattr__(name: str):
    if name == "MODALITIES":
        from jaxintent.pipeline.registry import MODALITIES

        return MODALITIES
    raise AttributeError(f"module 'jaxintent' has no attribute {name!r}")
