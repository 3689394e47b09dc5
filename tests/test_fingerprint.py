"""Inputs and their differences, as the reuse of cached worlds and saved classifiers sees
them."""

import dataclasses

import numpy as np
import pytest

from jaxintent import fingerprint


def test_differences_name_every_changed_added_and_removed_field():
    recorded = {"seed": 0, "speech": {"epochs": 25, "model": "res8-narrow"}, "x": [1, 2]}
    present = {"seed": 0, "speech": {"epochs": 5}, "x": (1, 3), "y": None}
    assert fingerprint.differences(recorded, present) == [
        "speech.epochs: 25 → 5", 'speech.model: "res8-narrow" → (absent)', "x: [1, 2] → [1, 3]",
        "y: (absent) → null"]
    assert fingerprint.differences(recorded, dict(recorded)) == []
    # A tuple and a list of the same items are the same input (configs hold either).
    assert fingerprint.digest({"a": (1, 2)}) == fingerprint.digest({"a": [1, 2]})
    assert fingerprint.digest({"a": 1, "b": 2}) == fingerprint.digest({"b": 2, "a": 1})


def test_digests_are_shortened_and_non_finite_numbers_refused():
    a, b = "a" * 64, "b" * 64
    assert fingerprint.differences({"source": a}, {"source": b}) == \
        ["source: aaaaaaaaaaaa → bbbbbbbbbbbb"]
    with pytest.raises(ValueError):
        fingerprint.canonical({"x": float("nan")})


@dataclasses.dataclass(frozen=True)
class _Part:
    audio: tuple
    labels: np.ndarray


def test_content_tells_dtype_shape_and_values_apart():
    part = _Part((np.arange(3, dtype=np.int16),), np.array([0, 1], np.int32))
    same = _Part((np.arange(3, dtype=np.int16),), np.array([0, 1], np.int32))
    assert fingerprint.content(part) == fingerprint.content(same)
    for other in (_Part((np.arange(3, dtype=np.int32),), part.labels),
                  _Part((np.arange(3, dtype=np.int16).reshape(1, 3),), part.labels),
                  _Part((np.array([0, 1, 3], np.int16),), part.labels),
                  _Part((np.arange(3, dtype=np.int16), np.zeros(0)), part.labels)):
        assert fingerprint.content(other) != fingerprint.content(part)


def test_the_code_names_jaxintent_and_its_libraries():
    code = fingerprint.code()
    assert len(code["source"]) == 64 and set(code) >= {"jaxintent", "jax", "numpy"}
