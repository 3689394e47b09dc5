"""The ``.npz`` conventions of the dataset format: reproducible writes, checked reads.

Ragged trajectories are stored concatenated with a ``<key>_lengths`` array; every read
error names the file, the key in it and, where one value is at fault, its index.
"""

from __future__ import annotations

import io
import zipfile
import zlib
from pathlib import Path

import numpy as np

from jaxintent.validation import first_index, index_text


def write_npz(path: Path, arrays: dict[str, np.ndarray]):
    """Like ``np.savez`` but byte-for-byte reproducible (fixed zip timestamps)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(path, "w", zipfile.ZIP_STORED) as z:
        for name in sorted(arrays):
            buf = io.BytesIO()
            np.lib.format.write_array(buf, np.asarray(arrays[name]), allow_pickle=False)
            info = zipfile.ZipInfo(f"{name}.npy", date_time=(1980, 1, 1, 0, 0, 0))
            z.writestr(info, buf.getvalue())


def read_npz(path: Path, *, what: str = "file listed in the manifest"
             ) -> dict[str, np.ndarray]:
    """All arrays of the ``.npz`` file ``path``, by key.

    Each member is read here rather than by ``np.load``: given a file that is not a zip
    archive, ``np.load`` takes it for a pickle and suggests loading it with
    ``allow_pickle=True``, and a file from elsewhere must never be unpickled.

    Args:
      path: the file.
      what: what the file is, for the error when it is missing.

    Raises:
      ValueError: naming the file (and the key) when the file is missing, is not a zip
        archive of ``.npy`` arrays, or holds pickled Python objects.
    """
    if path.is_dir():
        raise ValueError(f"{path}: is a directory, not a .npz file")
    if not path.is_file():
        raise ValueError(f"{path}: {what} does not exist")
    if not zipfile.is_zipfile(path):
        raise ValueError(f"{path}: not a valid .npz archive (not a zip file; write it with "
                         "numpy.savez)")
    arrays = {}
    try:
        with zipfile.ZipFile(path) as z:
            for member in z.namelist():
                if not member.endswith("/"):
                    arrays[member.removesuffix(".npy")] = _read_member(z, member, path)
    except (zipfile.BadZipFile, zlib.error, EOFError, OSError, NotImplementedError) as e:
        raise ValueError(f"{path}: not a valid .npz archive ({e})") from None
    return arrays


def _read_member(z: zipfile.ZipFile, member: str, path: Path) -> np.ndarray:
    key = member.removesuffix(".npy")
    with z.open(member) as f:
        try:
            return np.lib.format.read_array(f, allow_pickle=False)
        # numpy's parser of an .npy header fails on bad bytes with ValueError, but also with
        # tokenize or syntax errors, and on a forged shape with MemoryError: all mean the
        # archive is not valid. Zip-level errors propagate to read_npz.
        except (zipfile.BadZipFile, zlib.error, EOFError, OSError):
            raise
        except Exception as e:
            error = e
    if _holds_objects(z, member):
        raise ValueError(f"{path}: key {key!r}: holds pickled Python objects, which jaxintent "
                         "never loads; store arrays of numbers, bools or strings")
    raise ValueError(f"{path}: not a valid .npz archive: key {key!r} is not a .npy array "
                     f"({error})")


def _holds_objects(z: zipfile.ZipFile, member: str) -> bool:
    with z.open(member) as f:
        try:
            version = np.lib.format.read_magic(f)
            read_header = (np.lib.format.read_array_header_1_0 if version == (1, 0)
                           else np.lib.format.read_array_header_2_0)
            return read_header(f)[2].hasobject
        except Exception:  # an unreadable header holds no objects to refuse
            return False


def require(arrays: dict, key: str, path: str) -> np.ndarray:
    if key not in arrays:
        raise ValueError(f"{path}: missing key {key!r} (the file has keys {sorted(arrays)})")
    return arrays[key]


def scalar(arrays: dict, key: str, path: str) -> float:
    """The number stored as the 0-d (or one-element) array ``key``."""
    a = require(arrays, key, path)
    if a.size != 1 or a.dtype.kind not in "iuf":
        raise ValueError(f"{path}: key {key!r}: expected one number, got dtype {a.dtype} "
                         f"and shape {a.shape}")
    return float(a.reshape(()))


def split_ragged(arrays, key, path, width) -> tuple[np.ndarray, ...]:
    """The [T_i, width] trajectories stored concatenated in ``key`` with ``key_lengths``."""
    flat = require(arrays, key, path)
    lengths_key = f"{key}_lengths"
    lengths = require(arrays, lengths_key, path)
    if flat.ndim != 2 or flat.shape[1] != width:
        raise ValueError(f"{path}: key {key!r}: expected [sum of lengths, {width}], got "
                         f"shape {flat.shape}")
    if lengths.ndim != 1 or lengths.dtype.kind not in "iu":
        raise ValueError(f"{path}: key {lengths_key!r}: expected [N] integer trajectory "
                         f"lengths, got dtype {lengths.dtype} and shape {lengths.shape}")
    if (lengths < 0).any():
        i = first_index(lengths < 0)
        raise ValueError(f"{path}: key {lengths_key!r}: lengths must be ≥ 0; {lengths[i]} at "
                         f"{index_text(i)}")
    if lengths.sum() != len(flat):
        raise ValueError(f"{path}: key {lengths_key!r}: the lengths sum to {lengths.sum()}, "
                         f"key {key!r} has {len(flat)} rows")
    return tuple(np.split(flat, np.cumsum(lengths)[:-1]))
