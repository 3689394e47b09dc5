"""The pipeline: train and apply every registered modality, measure every subset.

Between the modalities and the applications: ``reproduce`` and the stress test train
with :func:`train`, classify episodes with :func:`predict` and measure fused subsets with
:func:`evaluate_all_subsets`; :func:`predict_stream` gives each modality's prediction
from what it had observed by times on each episode's clock, for streaming
(:mod:`jaxintent.online`). :func:`save_classifiers` keeps a run's classifiers with what
they were trained from (:func:`training_inputs`), :func:`load_classifiers` gives them
back only for the same inputs, and :func:`trained` trains or reuses them and saves them.
None of them names a modality: they iterate :mod:`~jaxintent.pipeline.registry`.
"""

from jaxintent.pipeline import registry
from jaxintent.pipeline._evaluate import (
    SubsetEvaluation,
    SubsetMetrics,
    compare_to_reference,
    evaluate_all_subsets,
    subset_metrics,
)
from jaxintent.pipeline._saved import (
    CLASSIFIERS,
    checkpoint_file,
    classifiers_folder,
    load_classifiers,
    save_classifiers,
    trained,
    training_inputs,
)
from jaxintent.pipeline._stream import (
    FRACTIONS,
    Stream,
    cuts_at_fractions,
    cuts_before_end,
    cuts_from_onset,
    predict_stream,
    reach_durations,
)
from jaxintent.pipeline._train import Classifiers, predict, quality_names, train

__all__ = ["CLASSIFIERS", "FRACTIONS", "Classifiers", "Stream", "SubsetEvaluation",
           "SubsetMetrics", "checkpoint_file", "classifiers_folder", "compare_to_reference",
           "cuts_at_fractions", "cuts_before_end", "cuts_from_onset", "evaluate_all_subsets",
           "load_classifiers", "predict", "predict_stream", "quality_names",
           "reach_durations", "registry", "save_classifiers", "subset_metrics", "train",
           "trained", "training_inputs"]
