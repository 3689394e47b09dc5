"""Saving and loading trained keyword spotters (one msgpack file, flax serialisation)."""

from __future__ import annotations

from pathlib import Path

import jax
import jax.numpy as jnp
from flax import serialization

from jaxintent.speech._models import MODELS
from jaxintent.speech._types import SpeechModel, TrainingRecord

FORMAT = "jaxintent.speech.SpeechModel/1"


def save(model: SpeechModel, path: str | Path) -> Path:
    """Writes ``model`` (variables, labels, training record) to one file.

    Args:
      model: a trained ``SpeechModel``.
      path: file to write (parent folders are created); ``.msgpack`` by convention.

    Returns:
      The path written.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    record = model.record._asdict()
    record["speakers"] = [list(s) for s in record["speakers"]]
    payload = {
        "format": FORMAT, "name": model.name, "labels": list(model.labels),
        "intentions": list(model.intentions), "window_hop": model.window_hop,
        "pool_temperature": model.pool_temperature,
        "record": {k: list(v) if isinstance(v, tuple) else v for k, v in record.items()},
        "variables": serialization.to_state_dict(jax.device_get(model.variables)),
    }
    path.write_bytes(serialization.msgpack_serialize(payload))
    return path


def load(path: str | Path) -> SpeechModel:
    """Reads a model written by ``save``; ``ValueError`` if the file is not one."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"speech model {path}: no such file")
    try:
        payload = serialization.msgpack_restore(path.read_bytes())
    except Exception as e:  # noqa: BLE001 -- any decoding failure means "not a checkpoint"
        raise ValueError(f"speech model {path}: not a jaxintent speech checkpoint ({e})") \
            from None
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        raise ValueError(f"speech model {path}: not a jaxintent speech checkpoint "
                         f"(expected format {FORMAT!r})")
    if payload["name"] not in MODELS:
        raise ValueError(f"speech model {path}: unknown model {payload['name']!r}; this "
                         f"version knows {sorted(MODELS)}")
    r = payload["record"]
    record = TrainingRecord(
        train_loss=tuple(r["train_loss"]), dev_accuracy=tuple(r["dev_accuracy"]),
        best_epoch=int(r["best_epoch"]), test_accuracy=float(r["test_accuracy"]),
        speakers=tuple(tuple(s) for s in r["speakers"]),
        sentence_window_test_accuracy=_optional(r.get("sentence_window_test_accuracy")))
    return SpeechModel(variables=jax.tree.map(jnp.asarray, payload["variables"]),
                       name=payload["name"], labels=tuple(payload["labels"]),
                       intentions=tuple(payload["intentions"]),
                       window_hop=int(payload["window_hop"]), record=record,
                       pool_temperature=float(payload.get("pool_temperature", 0.0)))


def _optional(value) -> float | None:
    return None if value is None else float(value)
