"""Parameters named by modality and intention: nested JSON objects to and from arrays."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


def named(values, *axes: Sequence[str]):
    """``values`` (an array with one axis per entry of ``axes``) as nested objects
    name → … → float."""
    values = np.asarray(values, np.float64)
    if not axes:
        return float(values)
    return {str(n): named(v, *axes[1:]) for n, v in zip(axes[0], values, strict=True)}


def table(value, names: list[list[str]], entry: str) -> np.ndarray:
    """Nested mappings name → … → number, as a float array in the order of ``names`` at
    every level.

    Raises:
      ValueError: naming the entry (e.g. ``"weights"['gaze']``) whose keys or value are
        not as expected.
    """
    if not names:
        try:
            return np.asarray(np.float64(value))
        except (TypeError, ValueError):
            raise ValueError(f"{entry}: expected a number, got {value!r}") from None
    if not isinstance(value, dict) or set(value) != set(names[0]):
        raise ValueError(f"{entry}: expected an object with keys {names[0]}, got "
                         f"{value!r}")
    return np.stack([table(value[n], names[1:], f"{entry}[{n!r}]") for n in names[0]])
