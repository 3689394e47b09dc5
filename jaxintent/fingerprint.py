"""What a computed result was computed from, so that it is reused only for the same inputs.

A cached world part (:mod:`jaxintent.world.cache`) and a finished run's classifiers
(:mod:`jaxintent.pipeline`'s ``save_classifiers`` / ``load_classifiers``) are reused
only when their *inputs* equal the present ones: the config fields they read, the seed,
and the code that computed them. The code is identified by :func:`code`: the jaxintent
version, a digest of every source file of the installed package (so an edit, a
``git pull`` or a reinstall of another version is a different code, even at the same
version number) and the versions of the libraries whose numerics the results depend on.
Inputs are plain JSON-ready dicts; :func:`differences` names every field in which two of
them differ, for error messages.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import importlib.metadata
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

# The libraries whose numerics (or synthesis) a world part or a trained classifier
# depends on; a different version of any is a different code.
# The package's files that are code: Python and the arm's MJCF (read by the kinematics).
SOURCE_SUFFIXES = (".py", ".xml")
LIBRARIES = ("jax", "jaxlib", "flax", "optax", "numpy", "ml_collections", "espeakng-loader")


@functools.cache
def code() -> dict[str, str]:
    """The running code: ``{"jaxintent": version, "source": sha256 of the package's
    source files (paths and bytes, sorted), <library>: version, ...}``."""
    package = Path(__file__).resolve().parent
    h = hashlib.sha256()
    for path in sorted(p for p in package.rglob("*") if p.suffix in SOURCE_SUFFIXES):
        h.update(path.relative_to(package).as_posix().encode() + b"\0")
        h.update(path.read_bytes() + b"\0")
    found = {"jaxintent": _version("jaxintent"), "source": h.hexdigest()}
    found.update({name: _version(name) for name in LIBRARIES})
    return found


def digest(inputs: Any) -> str:
    """The sha256 hex digest of ``inputs`` as canonical JSON (sorted keys)."""
    return hashlib.sha256(canonical(inputs).encode()).hexdigest()


def content(value: Any) -> str:
    """The sha256 hex digest of data: dataclasses (field by field, with their type's
    name), tuples and lists, dicts, numpy arrays (dtype, shape and bytes) and scalars; for
    recorded data, which have no config to name them by."""
    h = hashlib.sha256()
    _feed(h, value)
    return h.hexdigest()


def _feed(h, value: Any) -> None:
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        h.update(f"<{type(value).__name__}>".encode())
        for field in dataclasses.fields(value):
            h.update(field.name.encode() + b"=")
            _feed(h, getattr(value, field.name))
    elif isinstance(value, tuple | list):
        h.update(f"[{len(value)}]".encode())
        for item in value:
            _feed(h, item)
    elif isinstance(value, dict):
        h.update(f"{{{len(value)}}}".encode())
        for key in sorted(value, key=str):
            h.update(str(key).encode() + b":")
            _feed(h, value[key])
    elif isinstance(value, np.ndarray | np.generic):
        a = np.ascontiguousarray(value)
        h.update(f"{a.dtype.str}{a.shape}".encode())
        h.update(a.tobytes())
    else:
        h.update(repr(value).encode())
    h.update(b";")


def canonical(inputs: Any) -> str:
    """``inputs`` as canonical JSON: sorted keys, tuples as lists, no whitespace; NaN and
    infinities refused (they are not JSON and compare unequal to themselves)."""
    return json.dumps(inputs, sort_keys=True, separators=(",", ":"), allow_nan=False,
                      default=_plain)


def differences(recorded: dict[str, Any], present: dict[str, Any]) -> list[str]:
    """Every dotted field in which two inputs differ, as ``"field: recorded → present"``
    (``(absent)`` for a field only one side has), in sorted order."""
    a, b = flatten(json.loads(canonical(recorded))), flatten(json.loads(canonical(present)))
    out = []
    for field in sorted(set(a) | set(b)):
        x, y = a.get(field, _ABSENT), b.get(field, _ABSENT)
        if x != y:
            out.append(f"{field}: {_show(x)} → {_show(y)}")
    return out


def flatten(tree: Any, prefix: str = "") -> dict[str, Any]:
    """Nested dicts as ``{"a.b.c": leaf}``; lists are leaves."""
    if not isinstance(tree, dict) or not tree:
        return {prefix: tree} if prefix else {}
    out = {}
    for key, value in tree.items():
        out.update(flatten(value, f"{prefix}.{key}" if prefix else str(key)))
    return out


_ABSENT = object()


def _show(value: Any) -> str:
    if value is _ABSENT:
        return "(absent)"
    if isinstance(value, str) and len(value) == 64 and set(value) <= set("0123456789abcdef"):
        return value[:12]  # a sha256 digest: its head tells two apart
    text = json.dumps(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _plain(x: Any) -> Any:
    if isinstance(x, tuple | set | frozenset):
        return list(x)
    if hasattr(x, "to_dict"):  # ml_collections ConfigDict
        return x.to_dict()
    if hasattr(x, "tolist"):  # numpy scalars and arrays
        value = x.tolist()
        if isinstance(value, float) and not math.isfinite(value):
            raise ValueError(f"not a finite number: {value}")
        return value
    raise TypeError(f"not JSON-serialisable: {type(x).__name__}")


def _version(name: str) -> str:
    try:
        return importlib.metadata.version(name)
    except importlib.metadata.PackageNotFoundError:
        return "(not installed)"
