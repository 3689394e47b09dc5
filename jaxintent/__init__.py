"""jaxintent: multimodal intention recognition for human-robot interaction, in JAX.

The public API: ``fuse``, ``fuse_subsets``, ``subset_masks``, ``validate_distribution``,
the ``metrics``, ``reliability`` and ``online`` (streaming fusion) modules, the ``Modality``
interface and the ``Scenario`` of the kitchen world. Modalities live in ``jaxintent.speech``,
``jaxintent.gesture``, ``jaxintent.gaze`` and ``jaxintent.objects`` and are listed by
``jaxintent.pipeline.registry``; data in ``jaxintent.data`` and ``jaxintent.world``.
``MODALITIES`` (the four built-in modalities' names, in registry order) is loaded on first
use, so that ``import jaxintent.fusion`` does not import every modality.
"""

__version__ = "0.1.0"

from jaxintent import metrics, online, reliability
from jaxintent._evaluate_sharded import evaluate_subsets_sharded
from jaxintent._evaluate_subsets import SubsetSummary, evaluate_subsets
from jaxintent.fusion import (
    LOG_PROBABILITY_FLOOR,
    PROBABILITY_FLOOR,
    fuse,
    fuse_subsets,
    subset_masks,
)
from jaxintent.modality import UNAVAILABLE, Modality
from jaxintent.scenario import Intention, Scenario
from jaxintent.validation import validate_distribution, validate_labels, validate_weights

__all__ = [
    "LOG_PROBABILITY_FLOOR", "MODALITIES", "PROBABILITY_FLOOR", "UNAVAILABLE", "Intention",
    "Modality", "Scenario", "SubsetSummary", "evaluate_subsets", "evaluate_subsets_sharded",
    "fuse", "fuse_subsets", "metrics", "online", "reliability", "subset_masks",
    "validate_distribution", "validate_labels", "validate_weights",
]


def __getattr__(name: str):
    if name == "MODALITIES":
        from jaxintent.pipeline.registry import MODALITIES

        return MODALITIES
    raise AttributeError(f"module 'jaxintent' has no attribute {name!r}")
