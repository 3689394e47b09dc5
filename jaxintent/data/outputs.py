"""Classifier outputs: the per-modality distributions of labelled examples, one type.

:class:`ClassifierOutputs` is what every part of jaxintent hands on: what
``pipeline.predict`` returns for a set of episodes, what ``jaxintent reproduce`` writes
for its calibration and test episodes and ``jaxintent reliability fit`` reads, what the
fusion models fit on, and what the stress test's pools and drawn episodes hold (with
leading axes [N, A + 1]: episodes and their observations). It is validated on
construction, and names its axes (modalities, intentions, quality signals).

On disk it is one ``.npz`` (``numpy.savez``, no pickled objects) of [N] examples, which
you can write from your own classifiers (:func:`save_outputs`), with the fields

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

The same outputs may be a ``.csv`` file instead, one row per episode and modality, as a
spreadsheet of your own classifiers' probabilities holds them (``save_outputs`` and
``load_outputs`` choose the form by the suffix; ``docs/own-classifiers.md``)::

    episode,modality,label,board,tomato,potato
    e1,speech,tomato,0.2,0.5,0.3
    e1,gesture,tomato,0.1,0.8,0.1
    e2,speech,board,0.7,0.2,0.1

``episode``, ``modality`` and ``label`` (the episode's true intention) in any order, then
one column per intention holding probabilities; a modality that was not available in an
episode has no row, or a row with empty intention cells. A column ``MODALITY.SIGNAL``
(e.g. ``speech.snr_db``) holds a quality signal, filled on that modality's rows.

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
from typing import NamedTuple

import numpy as np

from jaxintent.data import _outputs_csv
from jaxintent.data._npz import read_npz, write_npz
from jaxintent.validation import validate_distribution, validate_labels

FORMAT = "jaxintent-classifier-outputs"
FORMAT_VERSION = 2  # 2 added the optional quality signals
FIELDS = ("format", "format_version", "log_probs", "mask", "labels", "modalities",
          "intentions")
OPTIONAL = ("quality", "quality_names")


class OutputNames(NamedTuple):
    """The names along the axes of classifier outputs: what a fitted fusion's parameters
    are ordered by."""

    modalities: tuple[str, ...]                 # the M axis
    intentions: tuple[str, ...]                 # the K axis
    quality: tuple[tuple[str, ...], ...] = ()   # per modality, its quality signals (Q axis)


@dataclasses.dataclass(frozen=True)
class ClassifierOutputs:
    """Per-modality intention distributions of labelled examples, with leading axes
    ``[...]`` ([N] examples; the stress test's draws: [N, A + 1] observations of N
    episodes).

    Validated on construction (``ValueError`` naming the field); rows of ``log_probs``
    where ``mask`` is False are set to 0, since they are never read.

    Attributes:
      log_probs: [..., M, K] float log-probabilities.
      mask: [..., M] bool availability.
      labels: [...] int32 true intention indices into ``intentions``.
      modalities: the M modality names.
      intentions: the K intention names.
      quality: [..., M, Q] float32 quality signals of each observation, or ``None``.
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
                               num_intentions=len(self.intentions), name="ClassifierOutputs",
                               leading=None)
        for field, value in zip(("log_probs", "mask", "labels"), checked, strict=True):
            object.__setattr__(self, field, value)
        for field, count in (("modalities", self.log_probs.shape[-2]),
                             ("intentions", self.log_probs.shape[-1])):
            names = tuple(str(n) for n in getattr(self, field))
            if len(names) != count or len(set(names)) != count:
                raise ValueError(f"ClassifierOutputs: field {field!r} must hold {count} "
                                 f"distinct names (axis of log_probs), got {list(names)}")
            object.__setattr__(self, field, names)
        if self.quality is not None or self.quality_names:
            quality, signal_names = check_quality_signals(
                self.quality, self.quality_names, self.log_probs.shape[:-1], self.mask)
            object.__setattr__(self, "quality", quality)
            object.__setattr__(self, "quality_names", signal_names)

    @property
    def shape(self) -> tuple[int, ...]:
        """The leading axes ([N], or [N, A + 1] for drawn episodes)."""
        return self.labels.shape

    @property
    def num_examples(self) -> int:
        """The number of labelled examples (observations), over every leading axis."""
        return self.labels.size

    @property
    def names(self) -> OutputNames:
        """The modality, intention and quality-signal names of the axes."""
        return OutputNames(self.modalities, self.intentions, self.quality_names)

    def replace(self, **changes) -> ClassifierOutputs:
        """A copy with some fields changed, validated again."""
        return dataclasses.replace(self, **changes)

    def reshape(self, *shape: int) -> ClassifierOutputs:
        """The same examples with leading axes ``shape`` (``reshape(-1)``: one flat axis of
        examples, as the fusion models fit on)."""
        lead = np.empty(self.shape, bool).reshape(*shape).shape
        return _trusted(self, log_probs=self.log_probs.reshape(*lead, *self.log_probs.shape[-2:]),
                        mask=self.mask.reshape(*lead, self.mask.shape[-1]),
                        labels=self.labels.reshape(lead),
                        quality=None if self.quality is None
                        else self.quality.reshape(*lead, *self.quality.shape[-2:]))

    def take(self, index, axis: int = 0) -> ClassifierOutputs:
        """The examples ``index`` (an integer array or slice) along leading ``axis``."""
        if not 0 <= axis < len(self.shape):
            raise ValueError(f"take: axis {axis} is not a leading axis of {self.shape}")
        def pick(x):
            return None if x is None else np.take(x, np.arange(x.shape[axis])[index], axis=axis)

        return _trusted(self, log_probs=pick(self.log_probs), mask=pick(self.mask),
                        labels=pick(self.labels), quality=pick(self.quality))


def concatenate(parts: list[ClassifierOutputs]) -> ClassifierOutputs:
    """The examples of ``parts`` (same names and trailing shapes) along the first axis."""
    first = parts[0]
    for other in parts[1:]:
        if other.names != first.names or other.shape[1:] != first.shape[1:]:
            raise ValueError("concatenate: the outputs differ in their names or shapes: "
                             f"{first.names} {first.shape} vs {other.names} {other.shape}")
    quality = (None if any(p.quality is None for p in parts)
               else np.concatenate([p.quality for p in parts]))
    return _trusted(first, **{f: np.concatenate([getattr(p, f) for p in parts])
                              for f in ("log_probs", "mask", "labels")},
                    quality=quality, quality_names=first.quality_names if quality is not None
                    else ())


def _trusted(outputs: ClassifierOutputs, **fields) -> ClassifierOutputs:
    """``outputs`` with fields rearranged from its own, already validated (no checks)."""
    new = object.__new__(ClassifierOutputs)
    for field in dataclasses.fields(ClassifierOutputs):
        object.__setattr__(new, field.name, fields.get(field.name, getattr(outputs, field.name)))
    return new


def check_arrays(log_probs, mask, labels, *, num_intentions: int | None = None,
                 name: str = "outputs", leading: int | None = 1
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Checks a stack of classifier outputs at the boundary.

    Args:
      log_probs: [N, M, K] log-probabilities (``leading`` axes before M, K; ``None``: one
        or more); rows where ``mask`` is False are ignored.
      mask: [N, M] bool, or ``None`` for all available.
      labels: [N] integer intention indices in [0, K).
      num_intentions: the expected K, if known.
      name: what is checked (a file, a function), for the error message.
      leading: how many leading axes there must be.

    Returns:
      ``(log_probs, mask, labels)``: floating [N, M, K] (its dtype kept, 0 in unavailable
      rows), bool [N, M] and int32 [N] numpy arrays.

    Raises:
      ValueError: naming ``name``, the field and the problem.
    """
    lp = np.asarray(log_probs)
    lead = "N" if leading == 1 else "..."
    if ((lp.ndim != 2 + leading) if leading is not None else lp.ndim < 3) \
            or lp.dtype.kind != "f":
        raise ValueError(f"{name}: field 'log_probs' must be a float array [{lead}, M, K], got "
                         f"dtype {lp.dtype} and shape {lp.shape}")
    mask = np.ones(lp.shape[:-1], bool) if mask is None else np.asarray(mask)
    if mask.dtype != bool or mask.shape != lp.shape[:-1]:
        raise ValueError(f"{name}: field 'mask' must be a bool array [{lead}, M] = "
                         f"{list(lp.shape[:-1])}, got dtype {mask.dtype} and shape {mask.shape}")
    # Unavailable rows are replaced by a valid distribution only for the check, so that an
    # error's index (n, m, k) points into the caller's array.
    k = lp.shape[-1]
    validate_distribution(np.where(mask[..., None], lp, -np.log(k)), log=True,
                          num_classes=num_intentions, name=f"{name}: field 'log_probs'")
    labels = np.asarray(labels)
    if labels.shape != lp.shape[:-2]:
        raise ValueError(f"{name}: field 'labels' must have shape [{lead}] = "
                         f"{list(lp.shape[:-2])}, got {labels.shape}")
    labels = validate_labels(labels, k, name=f"{name}: field 'labels'", shape=lp.shape[:-2])
    # Zeros rather than NaN: a NaN, even where masked, turns gradients through the pool
    # into NaN (the masked branch's derivative is multiplied by zero, and 0 · NaN = NaN).
    return np.where(mask[..., None], lp, 0).astype(lp.dtype), mask, labels


def check_quality_signals(quality, names, shape: tuple[int, ...], mask: np.ndarray,
                          *, name: str = "ClassifierOutputs"
                          ) -> tuple[np.ndarray, tuple[tuple[str, ...], ...]]:
    """Checks quality signals [..., M, Q] (``shape``: the log-probabilities' [..., M]) and
    their names (per modality, at most Q each).

    Returns float32 signals (0 in unavailable rows and padding columns) and the names as
    tuples. Raises ``ValueError`` naming the field and the first bad index.
    """
    if quality is None:
        raise ValueError(f"{name}: field 'quality_names' is given without 'quality'")
    q = np.asarray(quality)
    shape = tuple(shape)
    if q.ndim != len(shape) + 1 or q.shape[:-1] != shape or q.dtype.kind not in "fiu":
        raise ValueError(f"{name}: field 'quality' must be a float array [..., M, Q] with "
                         f"[..., M] = {list(shape)}, got dtype {q.dtype} and shape {q.shape}")
    names = tuple(tuple(str(s) for s in row) for row in names)
    if len(names) != shape[-1]:
        raise ValueError(f"{name}: field 'quality_names' must name the signals of each of "
                         f"the {shape[-1]} modalities, got {len(names)} entries")
    for m, row in enumerate(names):
        if len(row) > q.shape[-1] or len(set(row)) != len(row) or "" in row:
            raise ValueError(f"{name}: field 'quality_names'[{m}] must hold at most "
                             f"{q.shape[-1]} distinct non-empty names, got {list(row)}")
    bad = ~np.isfinite(q) & mask[..., None]
    if bad.any():
        index = tuple(int(i) for i in np.argwhere(bad)[0])
        raise ValueError(f"{name}: field 'quality' must be finite where available; "
                         f"quality[{', '.join(map(str, index))}] = {q[index]}")
    used = np.arange(q.shape[-1])[None, :] < np.array([len(r) for r in names])[:, None]
    keep = mask[..., None] & used
    return np.where(keep, q, 0.0).astype(np.float32), names


def save_outputs(outputs: ClassifierOutputs, path: str | Path) -> Path:
    """Writes ``outputs`` in the format above (the same outputs give the same bytes);
    returns the path. Outputs with several leading axes are written flat
    (``outputs.reshape(-1)``).

    A path ending in ``.csv`` gets the CSV form (probabilities with every digit of their
    float, episodes named 0, 1, …; reading it back gives the same float32 outputs), any
    other an ``.npz``.

    >>> import tempfile
    >>> outputs = ClassifierOutputs(np.log([[[0.25, 0.75]]]), np.ones((1, 1), bool), [1],
    ...                             ("speech",), ("cup", "plate"))
    >>> path = save_outputs(outputs, Path(tempfile.mkdtemp()) / "mine.csv")
    >>> print(path.read_text(), end="")
    episode,modality,label,cup,plate
    0,speech,plate,0.25,0.75
    """
    path = Path(path)
    outputs = outputs.reshape(-1)
    if path.suffix.lower() == ".csv":
        _outputs_csv.write(path, log_probs=outputs.log_probs, mask=outputs.mask,
                           labels=outputs.labels, modalities=outputs.modalities,
                           intentions=outputs.intentions, quality=outputs.quality,
                           quality_names=outputs.quality_names)
        return path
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
    """Reads and validates classifier outputs written by ``save_outputs`` (or by you): an
    ``.npz``, or the CSV form when the name ends in ``.csv``.

    Raises:
      ValueError: naming the file, the key at fault and, for a bad value, its index (a
        missing key, wrong dtype or shape, an unknown intention name, a row that is not a
        distribution); in a CSV file the line and column. A file that is not an ``.npz``
        archive, or holds pickled objects, is refused without being unpickled.
    """
    path = Path(path)
    if not path.is_file() and not path.is_dir():
        raise ValueError(f"{path}: no such file")
    if path.suffix.lower() == ".csv" and path.is_file():
        return _from_csv(path)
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
    if fields["log_probs"].ndim != 3:
        raise ValueError(f"{path}: key 'log_probs' must be a float array [N, M, K], got "
                         f"shape {fields['log_probs'].shape}")
    quality: np.ndarray | None = None
    quality_names: tuple[tuple[str, ...], ...] = ()
    if "quality" in arrays or "quality_names" in arrays:
        quality, quality_names = _quality_fields(path, arrays)
    try:
        return ClassifierOutputs(fields["log_probs"], fields["mask"], labels, modalities,
                                 intentions, quality, quality_names)
    except ValueError as e:
        # The constructor names its fields, which are the file's keys of the same names.
        message = str(e).removeprefix("ClassifierOutputs: ")
        raise ValueError(f"{path}: {message.replace('field ', 'key ', 1)}") from None


def _from_csv(path: Path) -> ClassifierOutputs:
    table = _outputs_csv.read(path)
    with np.errstate(divide="ignore"):
        log_probs = np.where(table.mask[..., None], np.log(table.probs), 0.0)
    return ClassifierOutputs(log_probs.astype(np.float32), table.mask, table.labels,
                             table.modalities, table.intentions, table.quality,
                             table.quality_names)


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
