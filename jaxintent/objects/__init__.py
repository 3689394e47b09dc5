"""Scene-object modality: each object's distance to the working area, linear SVM.

As in Trick et al. (2019): a scene's features are the horizontal distances of the
scenario's objects to the working-area centre; an object outside the working area, or
not detected, takes the fixed value ``outside_distance`` (where exactly a put-away
object stands says nothing about the intention). A probabilistic linear SVM
(``jaxintent.svm``) classifies them. Every scene is available: an empty table is
information too, so no row is ever ``UNAVAILABLE`` (the project's one rule for
unavailable observations, :mod:`jaxintent.modality`). The scene is visible from an
episode's start, so streaming (:func:`predict_prefix`) gives the batch prediction at
every cut.

Quality signals (:func:`quality_signals`, for context-conditioned fusion weights): the
number of detected objects and the number of them in the working area.

:data:`MODALITY` is the scene-object classifier as a :class:`jaxintent.modality.Modality`.
"""

from jaxintent.modality import Modality, quick_fit
from jaxintent.objects._classifier import (
    default_config,
    fit,
    load,
    predict_episodes,
    predict_prefix,
    save,
)
from jaxintent.objects._features import area_distances, features, in_area
from jaxintent.objects._quality import QUALITY_NAMES, quality, quality_signals
from jaxintent.svm import SVMParams, predict_log_proba

__all__ = ["MODALITY", "QUALITY_NAMES", "SVMParams", "area_distances", "default_config",
           "features", "fit", "in_area", "load", "predict_episodes", "predict_log_proba",
           "predict_prefix", "quality", "quality_signals", "save"]


MODALITY = Modality(name="objects", train_field="objects", episode_field="objects",
                    default_config=default_config, fit=quick_fit(fit),
                    predict_episodes=predict_episodes, save=save, load=load,
                    predict_prefix=predict_prefix, quality_names=QUALITY_NAMES,
                    quality=quality)
