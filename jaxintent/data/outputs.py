"""Saved classifier outputs: the per-modality distributions of a set of labelled examples.

What ``jaxintent reproduce`` writes for its calibration and test episodes, and what
``jaxintent reliability fit`` reads; you can write the same file from your own
classifiers. One ``.npz`` (``numpy.savez``, no pickled objects) with the fields

====================  =========  =========================================================
field                 dtype      contents
====================  =========  =========================================================
``format``            str        ``"jaxintent-classifier-outputs"``
``format_version``    int        ``1``
``log_probs``         float      [N, M, K] log-probabilities of M modalities over K
                                 intentions (each available row sums to 1 within 1e-3)
``mask``              bool       [N, M] False where a modality was not available; such
                                 rows of ``log_probs`` are never read (NaN is fine)
``labels``            str        [N] the true intention of each example, by name
``modalities``        str        [M] modality names, in the order of the M axis
``intentions``        str        [K] intention names, in the order of the K axis
``quality``           float      optional (version 2): [N, M, Q] each observation's
                                 quality signals (``Modality.quality``), finite; a
                                 modality's columns past its own signals hold 0
``quality_names``     str        with ``quality``: [M, Q] the signal in each column, ``""``
                                 where a modality has fewer than Q
====================  =========  =========================================================

Labels are stored as names, so a file survives a reordering of the scenario's intentions.

>>> import numpy as np
>>> outputs = ClassifierOutputs(
...     log_probs=np.log(np.full((2, 1, 3), 1 / 3)), mask=np.ones((2, 1), bool),
...     labels=np.array([0, 2]), modalities=("speech",), intentions=("a", "b", "c"))
>>> outputs.num_examples, outputs.labels.tolist()
(2, [0, 2])
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from jaxintent.data._npz import read_npz, write_npz
from jaxintent.validation import validate_distribution, validate_labels

FORMAT = "jaxintent-classifier-outputs"
FORMAT_VERSION = 2  # 2 added the optional quality signals
FIELDS = ("format", "format_version", "log_probs", "mask", "labels", "modalities",
          "intentions")
OPTIONAL = ("quality", "quality_names")


@dataclasses.dataclass(frozen=True)
class ClassifierOutputs:
    """Per-modality intention distributions of N labelled examples.

    Validated on construction (``ValueError`` naming the field); rows of ``log_probs``
    where ``mask`` is False are set to 0, since they are never read.

    Attributes:
      log_probs: [N, M, K] float log-probabilities.
      mask: [N, M] bool availability.
      labels: [N] int32 true intention indices into ``intentions``.
      modalities: the M modality names.
      intentions: the K intention names.
      quality: [N, M, Q] float32 quality signals of each observation, or ``None``.
      quality_names: with ``quality``, per modality the names of its signals (at most Q;
        its further columns are padding and hold 0).
    """

    log_probs: np.ndarray
    mask: np.ndarray
    labels: np.ndarray
    modalities: tuple[str, ...]
    intentions: tuple[str, ...]
    quality: np.ndarray | None = None
    quality_names: tuple[tuple[str, ...], ...] = ()

    def __post_init__(self):
        checked = check_arrays(self.log_probs, self.mask, self.labels,
                               num_intentions=len(self.intentions), name="ClassifierOutputs")
        for field, value in zip(("log_probs", "mask", "labels"), checked, strict=True):
            object.__setattr__(self, field, value)
        for field, count in (("modalities", self.log_probs.shape[1]),
                             ("intentions", self.log_probs.shape[2])):
            names = tuple(str(n) for n in getattr(self, field))
            if len(names) != count or len(set(names)) != count:
                raise ValueError(f"ClassifierOutputs: field {field!r} must hold {count} "
                                 f"distinct names (axis of log_probs), got {list(names)}")
            object.__setattr__(self, field, names)
        if self.quality is not None or self.quality_names:
            quality, names = check_quality_signals(self.quality, self.quality_names,
                                                   self.log_probs.shape[:2], self.mask)
            object.__setattr__(self, "quality", quality)
            object.__setattr__(self, "quality_names", names)

    @property
    def num_examples(self) -> int:
        return self.log_probs.shape[0]


def check_arrays(log_probs, mask, labels, *, num_intentions: int | None = None,
                 name: str = "outputs") -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Checks a stack of classifier outputs at the boundary.

    Args:
      log_probs: [N, M, K] log-probabilities; rows where ``mask`` is False are ignored.
      mask: [N, M] bool, or ``None`` for all available.
      labels: [N] integer intention indices in [0, K).
      num_intentions: the expected K, if known.
      name: what is checked (a file, a function), for the error message.

    Returns:
      ``(log_probs, mask, labels)``: floating [N, M, K] (its dtype kept, 0 in unavailable
      rows), bool [N, M] and int32 [N] numpy arrays.

    Raises:
      ValueError: naming ``name``, the field and the problem.
    """
    lp = np.asarray(log_probs)
    if lp.ndim != 3 or lp.dtype.kind != "f":
        raise ValueError(f"{name}: field 'log_probs' must be a float array [N, M, K], got "
                         f"dtype {lp.dtype} and shape {lp.shape}")
    mask = np.ones(lp.shape[:2], bool) if mask is None else np.asarray(mask)
    if mask.dtype != bool or mask.shape != lp.shape[:2]:
        raise ValueError(f"{name}: field 'mask' must be a bool array [N, M] = "
                         f"{list(lp.shape[:2])}, got dtype {mask.dtype} and shape {mask.shape}")
    # Unavailable rows are replaced by a valid distribution only for the check, so that an
    # error's index (n, m, k) points into the caller's array.
    k = lp.shape[2]
    validate_distribution(np.where(mask[..., None], lp, -np.log(k)), log=True,
                          num_classes=num_intentions, name=f"{name}: field 'log_probs'")
    labels = np.asarray(labels)
    if labels.shape != lp.shape[:1]:
        raise ValueError(f"{name}: field 'labels' must have shape [N] = [{lp.shape[0]}], "
                         f"got {labels.shape}")
    labels = validate_labels(labels, k, name=f"{name}: field 'labels'")
    # Zeros rather than NaN: a NaN, even where masked, turns gradients through the pool
    # into NaN (the masked branch's derivative is multiplied by zero, and 0 · NaN = NaN).
    return np.where(mask[..., None], lp, 0).astype(lp.dtype), mask, labels


def check_quality_signals(quality, names, shape: tuple[int, int], mask: np.ndarray,
                          *, name: str = "ClassifierOutputs"
                          ) -> tuple[np.ndarray, tuple[tuple[str, ...], ...]]:
    """Checks quality signals [N, M, Q] and their names (per modality, at most Q each).

    Returns float32 signals (0 in unavailable rows and padding columns) and the names as
    tuples. Raises ``ValueError`` naming the field and the first bad index.
    """
    if quality is None:
        raise ValueError(f"{name}: field 'quality_names' is given without 'quality'")
    q = np.asarray(quality)
    if q.ndim != 3 or q.shape[:2] != tuple(shape) or q.dtype.kind not in "fiu":
        raise ValueError(f"{name}: field 'quality' must be a float array [N, M, Q] with "
                         f"[N, M] = {list(shape)}, got dtype {q.dtype} and shape {q.shape}")
    names = tuple(tuple(str(s) for s in row) for row in names)
    if len(names) != shape[1]:
        raise ValueError(f"{name}: field 'quality_names' must name the signals of each of "
                         f"the {shape[1]} modalities, got {len(names)} entries")
    for m, row in enumerate(names):
        if len(row) > q.shape[2] or len(set(row)) != len(row) or "" in row:
            raise ValueError(f"{name}: field 'quality_names'[{m}] must hold at most "
                             f"{q.shape[2]} distinct non-empty names, got {list(row)}")
    bad = ~np.isfinite(q) & mask[..., None]
    if bad.any():
        n, m, c = (int(i) for i in np.argwhere(bad)[0])
        raise ValueError(f"{name}: field 'quality' must be finite where available; "
                         f"quality[{n}, {m}, {c}] = {q[n, m, c]}")
    used = np.arange(q.shape[2])[None, :] < np.array([len(r) for r in names])[:, None]
    keep = mask[..., None] & used[None]
    return np.where(keep, q, 0.0).astype(np.float32), names


def save_outputs(outputs: ClassifierOutputs, path: str | Path) -> Path:
    """Writes ``outputs`` as an ``.npz`` in the format above (the same outputs give the
    same bytes); returns the path."""
    path = Path(path)
    arrays = {"format": np.asarray(FORMAT), "format_version": np.int64(FORMAT_VERSION),
              "log_probs": outputs.log_probs, "mask": outputs.mask,
              "labels": np.asarray(outputs.intentions, dtype=str)[outputs.labels],
              "modalities": np.asarray(outputs.modalities, dtype=str),
              "intentions": np.asarray(outputs.intentions, dtype=str)}
    if outputs.quality is not None:
        width = outputs.quality.shape[2]
        arrays["quality"] = outputs.quality
        arrays["quality_names"] = np.asarray(
            [list(row) + [""] * (width - len(row)) for row in outputs.quality_names],
            dtype=str).reshape(len(outputs.modalities), width)
    write_npz(path, arrays)
    return path


def load_outputs(path: str | Path) -> ClassifierOutputs:
    """Reads and validates classifier outputs written by ``save_outputs`` (or by you).

    Raises:
      ValueError: naming the file, the key at fault and, for a bad value, its index (a
        missing key, wrong dtype or shape, an unknown intention name, a row that is not a
        distribution); a file that is not an ``.npz`` archive, or holds pickled objects,
        is refused without being unpickled.
    """
    path = Path(path)
    if not path.is_file() and not path.is_dir():
        raise ValueError(f"{path}: no such file")
    arrays = read_npz(path, what="classifier-outputs file")
    fields = {f: arrays[f] for f in FIELDS if f in arrays}
    missing = [f for f in FIELDS if f not in fields]
    if missing:
        raise ValueError(f"{path}: missing key(s) {missing}; a classifier-outputs file "
                         f"holds {list(FIELDS)}")
    if fields["format"].shape != () or str(fields["format"]) != FORMAT:
        raise ValueError(f"{path}: key 'format' must be {FORMAT!r}, got "
                         f"{fields['format']!r}")
    version = fields["format_version"]
    if version.shape != () or version.dtype.kind not in "iu" or not 1 <= version <= FORMAT_VERSION:
        raise ValueError(f"{path}: key 'format_version' must be an integer in [1, "
                         f"{FORMAT_VERSION}], got {version!r} (a newer file needs a newer "
                         "jaxintent)")
    for field in ("labels", "modalities", "intentions"):
        if fields[field].dtype.kind != "U" or fields[field].ndim != 1:
            raise ValueError(f"{path}: key {field!r} must be a 1-D array of names, got "
                             f"dtype {fields[field].dtype} and shape {fields[field].shape}")
    intentions = tuple(fields["intentions"].tolist())
    index = {name: i for i, name in enumerate(intentions)}
    for i, name in enumerate(fields["labels"].tolist()):
        if name not in index:
            raise ValueError(f"{path}: key 'labels': intention {name!r} at {i} is not in key "
                             f"'intentions' {list(intentions)}")
    labels = np.asarray([index[name] for name in fields["labels"].tolist()], np.int32)
    modalities = tuple(fields["modalities"].tolist())
    quality, quality_names = None, ()
    if "quality" in arrays or "quality_names" in arrays:
        quality, quality_names = _quality_fields(path, arrays)
    try:
        return ClassifierOutputs(fields["log_probs"], fields["mask"], labels, modalities,
                                 intentions, quality, quality_names)
    except ValueError as e:
        # The constructor names its fields, which are the file's keys of the same names.
        message = str(e).removeprefix("ClassifierOutputs: ")
        raise ValueError(f"{path}: {message.replace('field ', 'key ', 1)}") from None


def _quality_fields(path: Path, arrays) -> tuple[np.ndarray, tuple[tuple[str, ...], ...]]:
    """The optional keys ``quality`` and ``quality_names`` of a file (both or neither)."""
    missing = [f for f in OPTIONAL if f not in arrays]
    if missing:
        raise ValueError(f"{path}: key {missing[0]!r} is missing; 'quality' and "
                         "'quality_names' come together")
    names = arrays["quality_names"]
    if names.dtype.kind != "U" or names.ndim != 2:
        raise ValueError(f"{path}: key 'quality_names' must be a 2-D array [M, Q] of names, "
                         f"got dtype {names.dtype} and shape {names.shape}")
    if names.shape[1] != np.asarray(arrays["quality"]).shape[-1]:
        raise ValueError(f"{path}: key 'quality_names' has {names.shape[1]} columns, key "
                         f"'quality' {np.asarray(arrays['quality']).shape[-1]}")
    return arrays["quality"], tuple(tuple(n for n in row if n) for row in names.tolist())
