"""What training and inference share: the label set, the clip length, the trained model."""

from __future__ import annotations

from typing import Any, NamedTuple

import flax.linen as nn
from flax import struct

from jaxintent.data.types import SAMPLE_RATE
from jaxintent.speech._models import make_model

SILENCE, UNKNOWN = "_silence_", "_unknown_"
SPECIAL_LABELS = (SILENCE, UNKNOWN)  # the first outputs; one per keyword follows
CLIP = SAMPLE_RATE  # one-second clips


def samples(ms: float) -> int:
    """The number of samples in ``ms`` milliseconds at 16 kHz, rounded."""
    return int(round(ms * SAMPLE_RATE / 1000))


class TrainingRecord(NamedTuple):
    """What ``fit`` measured (kept in the checkpoint)."""

    train_loss: tuple[float, ...]     # [epochs] mean training loss
    dev_accuracy: tuple[float, ...]   # [epochs] accuracy on dev speakers (all labels)
    best_epoch: int                   # epoch whose parameters were kept (0-based)
    test_accuracy: float              # isolated words of test speakers, best parameters
    speakers: tuple[tuple[str, ...], ...]  # the train, dev and test speakers
    # Windows cut from the test speakers' sentences (keywords amid carrier words and the
    # carrier words alone); None when the clips hold none.
    sentence_window_test_accuracy: float | None = None


@struct.dataclass
class SpeechModel:
    """A trained keyword spotter: everything ``predict_log_proba`` needs.

    Attributes:
      variables: flax variables (``params``, and ``batch_stats`` for res8).
      name: model name, a key of ``MODELS``.
      labels: [L] output labels: ``_silence_``, ``_unknown_``, then one keyword per
        intention, in intention order.
      intentions: [K] intention names the keyword outputs stand for.
      window_hop: samples between sentence-spotting windows.
      record: what training measured.
      pool_temperature: how each keyword's window scores become its sentence score: 0
        takes the best window (the paper's rule), τ > 0 the soft maximum
        ``τ log Σ_w p(keyword | w)^(1/τ)``.
    """

    variables: Any
    name: str = struct.field(pytree_node=False)
    labels: tuple[str, ...] = struct.field(pytree_node=False)
    intentions: tuple[str, ...] = struct.field(pytree_node=False)
    window_hop: int = struct.field(pytree_node=False)
    record: TrainingRecord = struct.field(pytree_node=False)
    pool_temperature: float = struct.field(pytree_node=False, default=0.0)

    @property
    def module(self) -> nn.Module:
        return make_model(self.name, len(self.labels))

    def summary(self) -> dict[str, Any]:
        """What training measured, JSON-ready (the main job's ``results.json`` keeps it)."""
        r = self.record
        return {"model": self.name, "epochs": len(r.dev_accuracy), "best_epoch": r.best_epoch,
                "dev_accuracy": r.dev_accuracy[r.best_epoch],
                "keyword_test_accuracy": r.test_accuracy,
                "sentence_window_test_accuracy": r.sentence_window_test_accuracy,
                "pool_temperature": self.pool_temperature,
                "speakers": dict(zip(("train", "dev", "test"), map(len, r.speakers),
                                     strict=True))}
