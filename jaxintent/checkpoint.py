"""Checkpoints of fitted parameters that are NamedTuples of arrays, as one ``.npz``.

One ``numpy.savez`` file (no pickled objects) holding each field under its name and a
``format`` string naming the parameter type and version, so that a file of one modality is
never read as another's. Used by the gesture, gaze and objects modalities; speech keeps
its flax msgpack checkpoints (its variables are nested dicts).
"""

from __future__ import annotations

import os
import tempfile
import zipfile
from pathlib import Path
from typing import Any, NamedTuple, TypeVar

import jax
import jax.numpy as jnp
import numpy as np

P = TypeVar("P", bound=NamedTuple)


def save(params: NamedTuple, path: str | Path, *, format: str) -> Path:
    """Writes a NamedTuple of arrays to ``path`` (atomically: a temporary file, then a
    rename). Returns the path written."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    arrays: dict[str, Any] = {name: np.asarray(jax.device_get(value))
                              for name, value in params._asdict().items()}
    arrays["format"] = np.asarray(format)
    fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".npz.tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            np.savez(f, **arrays)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def load(cls: type[P], path: str | Path, *, format: str) -> P:
    """Reads a checkpoint of ``save`` into ``cls``; ``ValueError`` naming the file and the
    field if it is not a ``format`` checkpoint."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"{path}: no such checkpoint file")
    try:
        with np.load(path, allow_pickle=False) as z:
            fields = {name: z[name] for name in z.files}
    except (OSError, ValueError, zipfile.BadZipFile):
        raise ValueError(f"{path}: not a valid npz checkpoint") from None
    found = str(fields.pop("format", ""))
    if found != format:
        raise ValueError(f"{path}: not a {format!r} checkpoint (format {found!r})")
    missing = [f for f in cls._fields if f not in fields]
    if missing:
        raise ValueError(f"{path}: checkpoint lacks field(s) {missing} of {cls.__name__}")
    return cls._make(jnp.asarray(fields[f]) for f in cls._fields)
