"""The speech modality: MFCC front end, Honk's keyword CNNs in flax, sentence spotting.

As in the original system (Honk, PyTorch), a CNN after Sainath & Parada is trained on
isolated one-second keywords and applied to whole command sentences with a sliding
window; the best window per keyword, renormalised over intentions, is the modality's
distribution::

    model = speech.fit(dataset.keywords, scenario, config.speech, key=jax.random.key(0))
    log_p = speech.predict_log_proba(model, waveform)       # [K]
    speech.save(model, "runs/speech.msgpack"); model = speech.load("runs/speech.msgpack")

For streaming, ``speech.predict_prefix`` scores the same windows as audio arrives: each
intention's keyword maximum over the windows completed so far, renormalised the same way.

Quality signals (``speech.quality``, for context-conditioned fusion weights): a blind SNR
estimate of the sentence (``estimate_snr_db``) and the margin between the two best pooled
keyword scores (``keyword_scores``).

``MODALITY`` bundles ``fit``, ``predict_episodes``, ``predict_prefix``, ``quality``,
``save`` and ``load`` for the pipeline (``jaxintent.modality.Modality``).
"""

from jaxintent.modality import Modality
from jaxintent.speech._checkpoint import load, save
from jaxintent.speech._mfcc import dct_matrix, mel_filterbank, mfcc, num_frames
from jaxintent.speech._models import MODELS, CnnTradPool2, Res8, flops_per_example, make_model
from jaxintent.speech._quality import QUALITY_NAMES, estimate_snr_db, keyword_scores, quality
from jaxintent.speech._spotting import (
    evaluate,
    predict_episodes,
    predict_log_proba,
    predict_prefix,
    prefix_keyword_scores,
    window_log_probs,
)
from jaxintent.speech._train import default_config, fit, split_by_speaker
from jaxintent.speech._types import SILENCE, UNKNOWN, SpeechModel, TrainingRecord

MODALITY = Modality(name="speech", train_field="keywords", episode_field="speech",
                    default_config=default_config, fit=fit, predict_episodes=predict_episodes,
                    save=save, load=load, summary=SpeechModel.summary,
                    predict_prefix=predict_prefix, quality_names=QUALITY_NAMES,
                    quality=quality, checkpoint_suffix=".msgpack")

__all__ = [
    "MODALITY", "MODELS", "QUALITY_NAMES", "SILENCE", "UNKNOWN", "CnnTradPool2", "Res8",
    "SpeechModel", "TrainingRecord", "dct_matrix", "default_config", "estimate_snr_db",
    "evaluate", "fit", "flops_per_example", "keyword_scores", "load", "make_model",
    "mel_filterbank", "mfcc", "num_frames", "predict_episodes", "predict_log_proba",
    "predict_prefix", "prefix_keyword_scores", "quality", "save", "split_by_speaker",
    "window_log_probs",
]
