"""The ``.npz`` conventions of the dataset format: reproducible writes, checked reads.

Ragged trajectories are stored concatenated with a ``<key>_lengths`` array; every read
error names the file and the array.
"""

from __future__ import annotations

import io
import zipfile
from pathlib import Path

import numpy as np


def write_npz(path: Path, arrays: dict[str, np.ndarray]):
    """Like ``np.savez`` but byte-for-byte reproducible (fixed zip timestamps)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(path, "w", zipfile.ZIP_STORED) as z:
        for name in sorted(arrays):
            buf = io.BytesIO()
            np.lib.format.write_array(buf, np.asarray(arrays[name]), allow_pickle=False)
            info = zipfile.ZipInfo(f"{name}.npy", date_time=(1980, 1, 1, 0, 0, 0))
            z.writestr(info, buf.getvalue())


def read_npz(path: Path) -> dict[str, np.ndarray]:
    """All arrays of the ``.npz`` file ``path`` (a file listed in the manifest)."""
    if not path.is_file():
        raise ValueError(f"{path}: file listed in the manifest does not exist")
    try:
        with np.load(path, allow_pickle=False) as z:
            return {k: z[k] for k in z.files}
    except (OSError, ValueError, zipfile.BadZipFile) as e:
        raise ValueError(f"{path}: not a readable .npz file ({e})") from None


def require(arrays: dict, key: str, path: str) -> np.ndarray:
    if key not in arrays:
        raise ValueError(f"{path}: missing array {key!r} (has {sorted(arrays)})")
    return arrays[key]


def split_ragged(arrays, key, path, width) -> tuple[np.ndarray, ...]:
    """The [T_i, width] trajectories stored concatenated in ``key`` with ``key_lengths``."""
    flat = require(arrays, key, path)
    lengths = require(arrays, f"{key}_lengths", path)
    if flat.ndim != 2 or flat.shape[1] != width:
        raise ValueError(f"{path}: field {key!r} must be [sum of lengths, {width}], got "
                         f"{flat.shape}")
    if lengths.ndim != 1 or lengths.sum() != len(flat) or (lengths < 0).any():
        raise ValueError(f"{path}: field {key + '_lengths'!r} must be non-negative "
                         f"lengths summing to {len(flat)} rows of {key!r}")
    return tuple(np.split(flat, np.cumsum(lengths)[:-1]))
