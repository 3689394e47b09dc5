"""The registry of modalities: the one place that lists them.

The pipeline, the stress test, the configs and every result iterate
:func:`modalities` in order; the order is the M axis of every ``[..., M, K]`` array.
The four built-in modalities come first, in the paper's order; :func:`register` appends
one of your own (a ``jaxintent.modality.Modality``), :func:`registered` does so for the
duration of a ``with`` block.

>>> names()
('speech', 'gesture', 'gaze', 'objects')
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator

from jaxintent import gaze, gesture, objects, speech
from jaxintent.modality import Modality

BUILTIN: tuple[Modality, ...] = (speech.MODALITY, gesture.MODALITY, gaze.MODALITY,
                                 objects.MODALITY)
# The built-in modalities' names, in registry order: the paper's four.
MODALITIES: tuple[str, ...] = tuple(m.name for m in BUILTIN)

_registry: list[Modality] = list(BUILTIN)


def modalities() -> tuple[Modality, ...]:
    """The registered modalities, in order."""
    return tuple(_registry)


def names() -> tuple[str, ...]:
    """The registered modalities' names, in order."""
    return tuple(m.name for m in _registry)


def get(name: str) -> Modality:
    """The registered modality called ``name``; ``KeyError`` naming the known ones."""
    for m in _registry:
        if m.name == name:
            return m
    raise KeyError(f"no modality {name!r} is registered; registered: {list(names())}")


def register(modality: Modality) -> Modality:
    """Appends ``modality`` to the registry and returns it.

    Raises:
      TypeError: if it is not a ``Modality``.
      ValueError: if its name is taken or is not a valid config section name.
    """
    if not isinstance(modality, Modality):
        raise TypeError(f"register expects a jaxintent.modality.Modality, got "
                        f"{type(modality).__name__}")
    if not modality.name.isidentifier():
        raise ValueError(f"modality name {modality.name!r} must be a Python identifier (it "
                         "names a config section)")
    if modality.name in names():
        raise ValueError(f"a modality named {modality.name!r} is already registered")
    _registry.append(modality)
    return modality


def unregister(name: str) -> Modality:
    """Removes the modality called ``name`` and returns it (``KeyError`` if absent)."""
    modality = get(name)
    _registry.remove(modality)
    return modality


@contextlib.contextmanager
def registered(modality: Modality) -> Iterator[Modality]:
    """Registers ``modality`` for the duration of a ``with`` block."""
    register(modality)
    try:
        yield modality
    finally:
        unregister(modality.name)
